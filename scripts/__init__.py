"""The benchmark, calibration and documentation scripts: each runs as a file
(`python scripts/NAME.py`, its usage in its docstring) and imports as `scripts.NAME`, which is
how the tests reach them (pytest puts the repository's root on the path)."""
