"""Atomic output files, importable here as before: generation writes with them, so they live in
:mod:`spallsim.gen.writer`."""

from spallsim.gen.writer import atomic_output, markdown_table, write_table_atomic, write_text_atomic

__all__ = ["atomic_output", "markdown_table", "write_table_atomic", "write_text_atomic"]
