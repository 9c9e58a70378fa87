"""Reports: CSV tables, markdown and figures of a run, written atomically."""

from ._write import check_output_folder, write_report

__all__ = ["check_output_folder", "write_report"]
