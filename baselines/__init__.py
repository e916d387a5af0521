"""Scripted and learned coordination policies, the evaluation harness and the CLI."""
