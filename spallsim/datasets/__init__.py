"""Writing simulated data to disk: Parquet tables and other outputs, always atomically."""

from spallsim.datasets.writer import atomic_output, write_table_atomic

__all__ = ["atomic_output", "write_table_atomic"]
