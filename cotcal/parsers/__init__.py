"""Pure parsers of LIGGGHTS output: logs, dumps, `fix print` column files."""

from cotcal.parsers.columns import parse_columns, read_columns
from cotcal.parsers.dump import Snapshot, iter_dump, parse_dump, read_last_frame, require_columns
from cotcal.parsers.log import LogData, parse_log, read_log

__all__ = [
    "LogData", "Snapshot", "iter_dump", "parse_columns", "parse_dump", "parse_log",
    "read_columns", "read_last_frame", "read_log", "require_columns",
]
