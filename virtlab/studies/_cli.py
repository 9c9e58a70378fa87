"""Subcommands of the studies layer: ``sweep``, ``study-report`` and ``compare``.

Wired into ``virtlab.cli`` by :func:`add_subcommands`; each handler returns an exit code and
raises :class:`~virtlab.errors.InputError` for bad input (one line, exit 2).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ._limits import DEFAULT_WAIT, MAX_POINTS, MAX_POINTS_CEILING, MAX_WAIT, MAX_WORKERS


def add_subcommands(subparsers) -> None:
    """Add ``sweep``, ``study-report`` and ``compare`` to the ``virtlab`` parser."""

    sweep = subparsers.add_parser("sweep", help="run every point of a study file (parallel, resumable)")
    sweep.add_argument("study", type=Path, help="study YAML file (see studies/)")
    sweep.add_argument("--out", type=Path, default=None, help="output folder (default: reports/<study name>)")
    sweep.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="run on a Dask cluster, e.g. tcp://127.0.0.1:8786 (default: local processes)")
    sweep.add_argument("--workers", type=int, default=None, metavar="N",
                       help=f"local worker processes, 1 to {MAX_WORKERS} (default: CPU count)")
    sweep.add_argument("--retry-failed", action="store_true", help="recompute points stored as failed")
    sweep.add_argument("--max-points", type=int, default=MAX_POINTS, metavar="N",
                       help=f"refuse a study of more than N points (default {MAX_POINTS}, at most {MAX_POINTS_CEILING})")
    sweep.add_argument("--wait", type=float, nargs="?", const=DEFAULT_WAIT, default=0.0, metavar="SECONDS",
                       help="if another sweep uses the folder, wait for it (default without a value: "
                            f"{DEFAULT_WAIT:g} s) instead of exiting with status 2")
    sweep.add_argument("--quiet", action="store_true", help="no progress bar, print nothing but errors")
    sweep.set_defaults(handler=_sweep)

    report = subparsers.add_parser("study-report", help="regenerate a study's report from its store (no rerun)")
    report.add_argument("store", type=Path, metavar="STORE_OR_DIR", help="a study folder or its study.sqlite")
    report.add_argument("--out", type=Path, default=None, help="output folder (default: beside the store)")
    report.set_defaults(handler=_study_report)

    compare = subparsers.add_parser("compare", help="fit a protocol's model to measured data (CSV in physical units)")
    compare.add_argument("protocol", type=Path, help="protocol YAML with a units: block")
    compare.add_argument("data", type=Path, help="measured data CSV (format in docs/studies.md)")
    compare.add_argument("--out", type=Path, default=None, help="output folder (default: reports/compare_<data name>)")
    compare.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                         help="override a protocol field")
    compare.add_argument("--quiet", action="store_true")
    compare.set_defaults(handler=_compare)


def _sweep(args: argparse.Namespace) -> int:
    import math

    from ..errors import InputError
    from ..outputs import check_output_folder
    from ._study import load_study
    from ._sweep import check_scheduler_address, check_workers, run_study

    check_workers(args.workers)
    if not (math.isfinite(args.wait) and 0 <= args.wait <= MAX_WAIT):
        raise InputError("--wait", f"got {args.wait:g}; allowed: 0 to {MAX_WAIT:g} seconds")
    if args.scheduler is not None:
        check_scheduler_address(args.scheduler)
    study = load_study(args.study, max_points=args.max_points)
    out = check_output_folder(args.out or Path("reports") / study.name, "sweep", study=study.name)
    sweep = run_study(study, out, workers=args.workers, scheduler=args.scheduler, progress=not args.quiet,
                      retry_failed=args.retry_failed, wait=args.wait)
    if sweep.interrupted:
        print(f"virtlab: interrupted: {sweep.skipped + sweep.computed} of {sweep.planned} points are stored in "
              f"{out}/study.sqlite; rerun the same command to resume", file=sys.stderr)
        return 130
    if not args.quiet:
        print(f"{sweep.planned} points: {sweep.skipped} already stored, {sweep.computed} run "
              f"({sweep.failed} failed) in {sweep.wall_time:.2f} s")
        print(f"wrote {out}/ (study.sqlite, results.parquet, results.csv, points.csv, report.md)")
    return 0


def _study_report(args: argparse.Namespace) -> int:
    from ._report import write_study_report

    report = write_study_report(args.store, args.out)
    print(f"wrote {report}")
    return 0


def _compare(args: argparse.Namespace) -> int:
    from ._compare import compare_files

    out = args.out or Path("reports") / f"compare_{args.data.stem}"
    fit = compare_files(args.protocol, args.data, out, overrides=args.overrides)
    if not args.quiet:
        print(fit.parameters.to_string(index=False, float_format=lambda v: f"{v:.6g}"))
        print(f"wrote {out}/ (report.md, fit_parameters.csv, comparison.csv, overlay.png, residuals.png)")
    return 0
