"""Reports: CSV tables, markdown and figures of a run, written atomically."""

from ._write import write_report

__all__ = ["write_report"]
