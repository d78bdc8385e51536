"""Reading corpora (pyarrow, pandas, torch) and real recordings (CWRU), and checking a corpus is whole.

The shard schema, the atomic writers and the corpus folder's checks are generation's (:mod:`spallsim.gen.schema`,
:mod:`spallsim.gen.writer`, :mod:`spallsim.gen.folder`); the writers are importable from here too.
"""

from spallsim.datasets.cwru import read_cwru, read_cwru_recording
from spallsim.datasets.readers import load, load_arrays, open_dataset, shard_files, signal_matrix
from spallsim.gen.writer import atomic_output, markdown_table, write_table_atomic, write_text_atomic

__all__ = ["TorchWindows", "atomic_output", "load", "load_arrays", "markdown_table", "open_dataset", "read_cwru",
           "read_cwru_recording", "shard_files", "signal_matrix", "write_table_atomic", "write_text_atomic"]


def __getattr__(name):
    # torch is an optional extra: imported only when TorchWindows is asked for
    if name == "TorchWindows":
        from spallsim.datasets.torch_windows import TorchWindows
        return TorchWindows
    raise AttributeError(f"module 'spallsim.datasets' has no attribute {name!r}")
