"""The shard schema, importable here as before: generation writes it, so it lives in :mod:`spallsim.gen.schema`."""

from spallsim.gen.schema import DEFECT_TYPE, EVENT_TYPE, LABEL_COLUMNS, content_checksum, corpus_schema, rows_to_table

__all__ = ["DEFECT_TYPE", "EVENT_TYPE", "LABEL_COLUMNS", "content_checksum", "corpus_schema", "rows_to_table"]
