"""Studies: parameter sweeps over a protocol, stored point by point, and comparison with data.

The data flow::

    study file -> load_study -> Study (points) -> run_study (processes or Dask)
               -> StudyStore (SQLite, one transaction per point) -> results table
               -> write_study_report (markdown, figures)

    protocol + measured CSV -> read_measurements -> fit_measurements -> Fit (parameters, uncertainties, tables)
                            -> write_comparison_report

Quick start::

    from virtlab.studies import load_study, run_study
    sweep = run_study(load_study("studies/chain_omega.yaml"), "reports/chain_omega")
    sweep.results           # pandas DataFrame, one row per point (and omega)
"""

from ._compare import Fit, Measurements, compare_files, fit_measurements, load_protocol_with_units, read_measurements, synthesize_curve
from ._compare_report import write_comparison_report
from ._report import write_study_report
from ._store import PointOutcome, StudyStore
from ._study import Point, Study, expand_values, load_study, point_key
from ._sweep import SweepResult, export_tables, run_point, run_study

__all__ = [
    "Fit",
    "Measurements",
    "compare_files",
    "fit_measurements",
    "load_protocol_with_units",
    "read_measurements",
    "synthesize_curve",
    "write_comparison_report",
    "Point",
    "PointOutcome",
    "Study",
    "StudyStore",
    "SweepResult",
    "expand_values",
    "export_tables",
    "load_study",
    "point_key",
    "run_point",
    "run_study",
    "write_study_report",
]
