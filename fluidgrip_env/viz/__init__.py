"""Headless drawings (matplotlib, no display needed): scenes and Fig. 3-style traces."""
