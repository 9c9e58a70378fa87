"""Sweeps: every point of a study run in parallel, each committed to the store as it finishes.

Points run on local processes (``concurrent.futures.ProcessPoolExecutor``) by default, or
on a Dask cluster (``dask.distributed.Client(address)``).  The driver process alone writes
the store, one transaction per point, so:

* a rerun skips every stored point (failed ones too, unless ``retry_failed``);
* Ctrl-C or a killed driver loses nothing already committed; the rerun resumes;
* a failed point (``InputError``, ``SolverError``, anything else) is stored with its message
  and the sweep goes on;
* a local worker process that dies breaks the pool: the unfinished points are resubmitted
  to a fresh pool (a few times), a Dask cluster reschedules them itself; a point whose Dask
  worker died too often (``KilledWorker``) is stored as failed and the sweep goes on;
* the folder is claimed (:func:`virtlab.outputs.claim_folder`: made by ``sweep`` for this
  study, or new) and locked (:class:`StoreLock`) before the store is opened; a second sweep
  on it is refused with the holder's pid, host and start time (or waits, ``wait``);
* local workers die with the driver: they ignore Ctrl-C (the driver stops them) and are
  killed when the driver dies, even by ``kill -9`` (``PR_SET_PDEATHSIG`` on Linux, and a
  watcher thread that polls the parent pid elsewhere).
"""

from __future__ import annotations

import concurrent.futures as cf
import os
import re
import signal
import socket
import sys
import threading
import time
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import InputError, SolverError, quote
from ..outputs import check_output_folder, claim_folder, replace_file
from ._limits import MAX_WORKERS
from ._store import PointOutcome, StoreLock, StudyStore, _records
from ._study import Point, Study

_POOL_RESTARTS = 3
_PARENT_POLL_SECONDS = 0.5
_CONNECT_SECONDS = 10.0
_DASK_POLL_SECONDS = 5.0
_DASK_IDLE_LIMIT_SECONDS = 600.0  # a cluster without a worker this long stops the sweep (its points are kept)
_ADDRESS = re.compile(r"^(?:(?:tcp|tls|ucx|ws|wss)://)?(?:\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9._-]+):(\d{1,5})/?$|^inproc://\S+$")


def run_point(point: Point, store_curve: bool = False) -> PointOutcome:
    """Run one point (in a worker): validate its protocol, run it, return its tables or its error."""
    from .. import run
    from ..protocols import load_protocol
    from ..units import resolve_omega

    started_at, started = time.time(), time.perf_counter()
    worker = _worker_name()
    try:
        protocol = load_protocol(resolve_omega(point.protocol))
        summary, curve = point_tables(run(protocol))
    except (InputError, SolverError) as exc:
        return PointOutcome(point.key, "failed", f"{type(exc).__name__}: {exc}", None, None, started_at,
                            time.perf_counter() - started, worker)
    except Exception as exc:  # a bug at one point must not stop a sweep of thousands; the message is kept
        return PointOutcome(point.key, "failed", f"{type(exc).__name__}: {exc}", None, None, started_at,
                            time.perf_counter() - started, worker)
    return PointOutcome(point.key, "done", None, _records(summary), _records(curve) if store_curve else None, started_at,
                        time.perf_counter() - started, worker)


def point_tables(result) -> tuple[pd.DataFrame, pd.DataFrame]:
    """A point's summary (one row per summarised state) and curve, whatever kind of protocol it ran.

    A load test gives its summary and curve tables; an experiment, cluster scan or phase study gives one
    summary row of its named scalar values (numbers, flags, text) and its first table as the curve
    (an experiment's ``states``).
    """
    if hasattr(result, "summary") and hasattr(result, "curve"):
        return result.summary, result.curve
    row = {k: v for k, v in result.values.items() if isinstance(v, (bool, int, float, str, np.generic)) or v is None}
    tables = result.tables
    curve = tables.get("states", next(iter(tables.values()), pd.DataFrame())) if tables else pd.DataFrame()
    return pd.DataFrame([row]), curve


def _worker_name() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def _failed_outcome(point: Point, message: str) -> PointOutcome:
    """A point that never returned (its worker died): stored as failed with the reason."""
    return PointOutcome(point.key, "failed", message, None, None, time.time(), 0.0, "?")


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
    wait: float = 0.0,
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
    wait : float
        Seconds to wait for another process using the folder (default: refuse at once).

    Returns
    -------
    SweepResult
        Counts, whether it was interrupted (Ctrl-C) and the results table.

    Raises
    ------
    InputError
        before anything is made: a folder that is not this study's sweep folder, a bad
        ``workers`` or scheduler address, an unreachable scheduler; a folder in use by
        another process.
    """
    started = time.perf_counter()
    check_workers(workers)
    out_dir = check_output_folder(out_dir, "sweep", study=study.name)  # before anything is made
    client, own_client = _connect(scheduler) if scheduler is not None else (None, False)
    try:
        out_dir = claim_folder(out_dir, "sweep", study=study.name)
        with StoreLock(out_dir, "sweep", wait=wait):
            return _sweep(study, out_dir, started, workers, client, progress, retry_failed, export)
    finally:
        if own_client:
            client.close()


def _sweep(study: Study, out_dir: Path, started: float, workers, client, progress: bool, retry_failed: bool,
           export: bool) -> SweepResult:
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
                if client is not None:
                    _run_on_dask(todo, study.store_curve, client, commit, bar)
                else:
                    _run_on_processes(todo, study.store_curve, workers, commit, bar)
        except KeyboardInterrupt:
            interrupted = True
        finally:
            bar.close()
        results = store.results()
        if export and not interrupted:  # after Ctrl-C, exit quickly: the store has every finished point
            from ._report import export_study  # matplotlib only now

            export_study(store, out_dir)
    finally:
        store.close()
    return SweepResult(out_dir, len(study.points), skipped, counts["computed"], counts["failed"], interrupted,
                       time.perf_counter() - started, results)


def check_workers(workers: int | None) -> None:
    """``workers`` is None or a whole number from 1 to :data:`MAX_WORKERS`."""
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= MAX_WORKERS):
        raise InputError("--workers", f"got {quote(workers)}; allowed: a whole number from 1 to {MAX_WORKERS}")


def check_scheduler_address(address: str) -> str:
    """A Dask scheduler address: ``tcp://host:port`` (also tls, ucx, ws, wss, or ``host:port``), or ``inproc://...``."""
    if not isinstance(address, str) or len(address) > 300 or not _ADDRESS.match(address.strip()):
        raise InputError("--scheduler", f"{quote(address)} is not a scheduler address; give e.g. tcp://127.0.0.1:8786")
    match = _ADDRESS.match(address.strip())
    if match.group(1) is not None and not 1 <= int(match.group(1)) <= 65535:
        raise InputError("--scheduler", f"port {match.group(1)} is not in 1..65535")
    return address.strip()


def _connect(scheduler):
    """A connected Dask client (and whether it is ours to close); refusals are InputErrors, nothing is made."""
    if hasattr(scheduler, "submit"):
        return scheduler, False
    address = check_scheduler_address(scheduler)
    bare = address.split("://", 1)[-1].rstrip("/")
    if address.startswith("tcp://") or "://" not in address:
        host, port = bare.rsplit(":", 1)
        try:  # a refused or unroutable address answers at once here; Client would retry for the whole timeout
            socket.create_connection((host.strip("[]"), int(port)), timeout=_CONNECT_SECONDS).close()
        except OSError as exc:
            raise InputError("--scheduler", f"cannot reach the Dask scheduler at {address} ({exc.strerror or exc}); is it running?") from None
    try:
        from dask.distributed import Client
    except ImportError:
        raise InputError("--scheduler", "needs dask.distributed (pip install 'dask[distributed]')") from None
    try:
        return Client(address, timeout=f"{_CONNECT_SECONDS:g}s"), True
    except (OSError, TimeoutError, ValueError) as exc:
        raise InputError("--scheduler", f"cannot connect to the Dask scheduler at {address}: {quote(str(exc), 200)[1:-1]}") from None


def export_tables(store: StudyStore, out_dir: str | Path) -> None:
    """Write ``results.parquet``/``results.csv`` (and ``curves.parquet``) and ``points.csv`` from the store."""
    out_dir = Path(out_dir)
    results = _uniform_param_columns(store.results())
    with replace_file(out_dir / "results.parquet") as tmp:
        results.to_parquet(tmp, index=False)
    with replace_file(out_dir / "results.csv") as tmp:
        results.to_csv(tmp, index=False)
    with replace_file(out_dir / "points.csv") as tmp:
        store.points().to_csv(tmp, index=False)
    curves = store.curves()
    if len(curves):
        with replace_file(out_dir / "curves.parquet") as tmp:
            curves.to_parquet(tmp, index=False)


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


def _worker_init(parent: int) -> None:
    """In each local worker: leave Ctrl-C to the driver, and die when the driver dies (even by kill -9)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG = 1
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:  # the driver died before the signal was set
        os._exit(1)

    def watch() -> None:  # elsewhere (and as a second guard): poll the parent; ends with the process
        while os.getppid() == parent:
            time.sleep(_PARENT_POLL_SECONDS)
        os._exit(1)

    threading.Thread(target=watch, name="virtlab-parent-watch", daemon=True).start()


def _stop_pool(pool: cf.ProcessPoolExecutor) -> None:
    """Stop at once: cancel what has not started and terminate the workers running points."""
    for process in list((getattr(pool, "_processes", None) or {}).values()):  # no public handle on them
        try:
            process.terminate()
        except (OSError, AttributeError, ValueError):
            pass
    pool.shutdown(wait=False, cancel_futures=True)


def _run_on_processes(todo: list[Point], store_curve: bool, workers: int | None, commit, bar) -> None:
    workers = min(workers or os.cpu_count() or 1, len(todo), MAX_WORKERS)
    remaining = {p.key: p for p in todo}
    for _ in range(_POOL_RESTARTS + 1):
        pool = cf.ProcessPoolExecutor(max_workers=workers, initializer=_worker_init, initargs=(os.getpid(),))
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
        except BaseException:
            _stop_pool(pool)
            raise
        pool.shutdown(wait=True, cancel_futures=True)
        if not remaining:
            return
    raise SolverError(f"the local worker pool broke {_POOL_RESTARTS + 1} times; {len(remaining)} points are not run "
                      "(rerun the sweep to resume; a point that kills its worker may exhaust memory)")


def _run_on_dask(todo: list[Point], store_curve: bool, client, commit, bar) -> None:
    from dask.distributed import wait
    from distributed.scheduler import KilledWorker

    keys = [f"virtlab-point-{p.key}" for p in todo]
    by_key = dict(zip(keys, todo))
    futures = client.map(run_point, todo, store_curve=store_curve, key=keys, pure=False)
    pending, idle = set(futures), 0.0
    try:
        while pending:  # each pass commits at least one point, or counts towards the no-worker limit
            try:
                done, pending = wait(pending, timeout=_DASK_POLL_SECONDS, return_when="FIRST_COMPLETED")
            except TimeoutError:
                done = set()
            if not done:
                idle = idle + _DASK_POLL_SECONDS if not client.scheduler_info().get("workers") else 0.0
                if idle >= _DASK_IDLE_LIMIT_SECONDS:
                    raise SolverError(f"the Dask cluster has had no workers for {_DASK_IDLE_LIMIT_SECONDS:g} s; "
                                      f"{len(pending)} points are not run (rerun the sweep to resume)")
                continue
            for future in done:
                point = by_key[future.key]
                try:
                    outcome = future.result()
                except KilledWorker as exc:
                    outcome = _failed_outcome(point, f"KilledWorker: the Dask workers running this point died ({exc}); "
                                              "rerun with --retry-failed to try again")
                commit(point, outcome)
                bar.update(1)
    except KeyboardInterrupt:
        client.cancel(futures)
        raise
    except (OSError, TimeoutError) as exc:
        client.cancel(futures)
        raise SolverError(f"lost the Dask scheduler ({type(exc).__name__}: {exc}); finished points are stored, "
                          "rerun the sweep to resume") from None
    except SolverError:
        client.cancel(futures)
        raise
