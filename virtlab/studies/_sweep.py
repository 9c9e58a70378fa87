"""Sweeps: every point of a study run in parallel, each committed to the store as it finishes.

Points run on local processes (``concurrent.futures.ProcessPoolExecutor``) by default, or
on a Dask cluster (``dask.distributed.Client(address)``).  The driver process alone writes
the store, one transaction per point, so:

* a rerun skips every stored point (failed ones too, unless ``retry_failed``);
* Ctrl-C or a killed driver loses nothing already committed; the rerun resumes;
* a failed point (``InputError``, ``SolverError``, anything else) is stored with its message
  and the sweep goes on;
* a local worker process that dies breaks the pool: the unfinished points are resubmitted
  to a fresh pool (a few times), a Dask cluster reschedules them itself.
"""

from __future__ import annotations

import concurrent.futures as cf
import os
import socket
import time
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from ..errors import InputError, SolverError
from ._store import PointOutcome, StudyStore, _records
from ._study import Point, Study

_POOL_RESTARTS = 3


def run_point(point: Point, store_curve: bool = False) -> PointOutcome:
    """Run one point (in a worker): validate its protocol, run it, return its tables or its error."""
    from .. import run
    from ..protocols import Protocol
    from ..units import resolve_omega

    started_at, started = time.time(), time.perf_counter()
    worker = f"{socket.gethostname()}:{os.getpid()}"
    try:
        protocol = Protocol.from_dict(resolve_omega(point.protocol))
        result = run(protocol)
    except (InputError, SolverError) as exc:
        return PointOutcome(point.key, "failed", f"{type(exc).__name__}: {exc}", None, None, started_at,
                            time.perf_counter() - started, worker)
    except Exception as exc:  # a bug at one point must not stop a sweep of thousands; the message is kept
        return PointOutcome(point.key, "failed", f"{type(exc).__name__}: {exc}", None, None, started_at,
                            time.perf_counter() - started, worker)
    curve = _records(result.curve) if store_curve else None
    return PointOutcome(point.key, "done", None, _records(result.summary), curve, started_at,
                        time.perf_counter() - started, worker)


@dataclass(frozen=True)
class SweepResult:
    """A finished (or interrupted) sweep."""

    out_dir: Path
    planned: int
    skipped: int
    computed: int
    failed: int
    interrupted: bool
    wall_time: float
    results: pd.DataFrame

    @property
    def remaining(self) -> int:
        return self.planned - self.skipped - self.computed


def run_study(
    study: Study,
    out_dir: str | Path,
    *,
    workers: int | None = None,
    scheduler: str | object | None = None,
    progress: bool = True,
    retry_failed: bool = False,
    export: bool = True,
) -> SweepResult:
    """Run the unfinished points of a study and export its tables.

    Parameters
    ----------
    study : Study
        From :func:`load_study`.
    out_dir : path
        Folder of the store (``study.sqlite``), tables (``results.parquet``, ``results.csv``,
        ``points.csv``) and report.
    workers : int, optional
        Local worker processes (default: the CPU count); ignored with a scheduler.
    scheduler : str or dask.distributed.Client, optional
        Address of a Dask scheduler (``tcp://host:8786``) or a connected client.
    progress : bool
        Show a tqdm progress bar (on stderr).
    retry_failed : bool
        Recompute points stored as failed.
    export : bool
        Write the tables and the study report at the end (not after Ctrl-C: the store keeps
        every finished point, and ``virtlab study-report`` or a rerun writes them).

    Returns
    -------
    SweepResult
        Counts, whether it was interrupted (Ctrl-C) and the results table.
    """
    started = time.perf_counter()
    out_dir = Path(out_dir)
    store = StudyStore(out_dir)
    try:
        store.set_plan(study)
        finished = store.finished_keys(include_failed=not retry_failed)
        todo = [p for p in study.points if p.key not in finished]
        skipped = len(study.points) - len(todo)
        counts = {"computed": 0, "failed": 0}

        def commit(point: Point, outcome: PointOutcome) -> None:
            store.commit(point, outcome)
            counts["computed"] += 1
            counts["failed"] += outcome.status == "failed"

        bar = _progress(len(study.points), skipped, study.name, progress)
        interrupted = False
        try:
            if todo:
                if scheduler is not None:
                    _run_on_dask(todo, study.store_curve, scheduler, commit, bar)
                else:
                    _run_on_processes(todo, study.store_curve, workers, commit, bar)
        except KeyboardInterrupt:
            interrupted = True
        finally:
            bar.close()
        results = store.results()
        if export and not interrupted:  # after Ctrl-C, exit quickly: the store has every finished point
            export_tables(store, out_dir)
            from ._report import write_study_report

            write_study_report(out_dir)
    finally:
        store.close()
    return SweepResult(out_dir, len(study.points), skipped, counts["computed"], counts["failed"], interrupted,
                       time.perf_counter() - started, results)


def export_tables(store: StudyStore, out_dir: str | Path) -> None:
    """Write ``results.parquet``/``results.csv`` (and ``curves.parquet``) and ``points.csv`` from the store."""
    out_dir = Path(out_dir)
    results = _uniform_param_columns(store.results())
    results.to_parquet(out_dir / "results.parquet", index=False)
    results.to_csv(out_dir / "results.csv", index=False)
    store.points().to_csv(out_dir / "points.csv", index=False)
    curves = store.curves()
    if len(curves):
        curves.to_parquet(out_dir / "curves.parquet", index=False)


def _uniform_param_columns(results):
    """Parquet needs one type per column: a parameter varied over mixed types is written as text."""
    for col in [c for c in results.columns if c.startswith("param_")]:
        kinds = {type(v) for v in results[col] if v is not None}
        if len(kinds) > 1 and not kinds <= {int, float}:
            results[col] = results[col].map(lambda v: None if v is None else str(v))
    return results


class _NoBar:
    def update(self, n: int = 1) -> None:
        pass

    def close(self) -> None:
        pass


def _progress(total: int, done: int, name: str, show: bool):
    if not show:
        return _NoBar()
    from tqdm import tqdm

    return tqdm(total=total, initial=done, desc=name, unit="point", dynamic_ncols=True)


def _run_on_processes(todo: list[Point], store_curve: bool, workers: int | None, commit, bar) -> None:
    workers = workers or os.cpu_count() or 1
    remaining = {p.key: p for p in todo}
    for _ in range(_POOL_RESTARTS + 1):
        pool = cf.ProcessPoolExecutor(max_workers=workers)
        futures = {pool.submit(run_point, p, store_curve): p for p in remaining.values()}
        try:
            for future in cf.as_completed(futures):
                point = futures[future]
                try:
                    outcome = future.result()
                except BrokenProcessPool:
                    continue  # a worker died; the point stays in `remaining` and is resubmitted
                commit(point, outcome)
                remaining.pop(point.key)
                bar.update(1)
        except KeyboardInterrupt:
            pool.shutdown(wait=False, cancel_futures=True)
            raise
        pool.shutdown(wait=True, cancel_futures=True)
        if not remaining:
            return
    raise SolverError(f"the local worker pool broke {_POOL_RESTARTS + 1} times; {len(remaining)} points are not run "
                      "(rerun the sweep to resume; a point that kills its worker may exhaust memory)")


def _run_on_dask(todo: list[Point], store_curve: bool, scheduler, commit, bar) -> None:
    try:
        from dask.distributed import Client, as_completed
    except ImportError:
        raise InputError("--scheduler", "needs dask.distributed (pip install 'dask[distributed]')") from None
    own = not hasattr(scheduler, "submit")
    try:
        client = Client(scheduler, timeout="10s") if own else scheduler
    except (OSError, TimeoutError) as exc:
        raise InputError("--scheduler", f"cannot connect to the Dask scheduler at {scheduler!r}: {exc}") from None
    try:
        by_key = {p.key: p for p in todo}
        futures = client.map(run_point, todo, store_curve=store_curve, key=[f"virtlab-point-{p.key}" for p in todo], pure=False)
        try:
            for future in as_completed(futures):
                outcome = future.result()
                commit(by_key[outcome.key], outcome)
                bar.update(1)
        except KeyboardInterrupt:
            client.cancel(futures)
            raise
    finally:
        if own:
            client.close()
