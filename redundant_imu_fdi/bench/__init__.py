"""Benchmarks and long offline runs behind `make bench` (report.py is the entry point)."""
