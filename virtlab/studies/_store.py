"""The study store: one SQLite file (stdlib ``sqlite3``, WAL journal), one transaction per point.

Only the process that drives a sweep writes to the store; workers return their outcome and
the driver commits it at once, so a sweep killed at any moment keeps every point it had
committed, and a rerun skips them.  Each commit increments the point's ``run_count``: a
point that was never recomputed has ``run_count == 1`` (the resume test relies on it).

Tables
------
``points``: one row per point ever run (key, params, status, error, summary, curve, run
count, timings).  ``plan``: the keys and order of the latest sweep of the study, so that the
results and report can be regenerated from the store alone.  ``meta``: the study file text.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import errno
import json
import math
import os
import socket
import sqlite3
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .. import __version__
from ..errors import InputError
from ..measure import SUMMARY_COLUMNS

STORE_NAME = "study.sqlite"
LOCK_NAME = ".virtlab-lock"
"""The lock file beside the store: ``fcntl.flock`` by the process using the store, with its pid, host and start."""
_SQLITE_HEADER = b"SQLite format 3\x00"
_TABLES = {"points", "plan", "meta"}
_TEXT_COLUMNS = {"lattice", "failure_point", "stable", "modulus_note"}
POINT_COLUMNS = ("point", "key", "status", "error", "run_count", "wall_time", "finished_at", "worker")
_SCHEMA = """
CREATE TABLE IF NOT EXISTS points (
    key TEXT PRIMARY KEY,
    params TEXT NOT NULL,
    protocol TEXT NOT NULL,
    virtlab_version TEXT NOT NULL,
    status TEXT NOT NULL CHECK (status IN ('done', 'failed')),
    error TEXT,
    summary TEXT,
    curve TEXT,
    run_count INTEGER NOT NULL DEFAULT 1,
    started_at REAL,
    finished_at REAL,
    wall_time REAL,
    worker TEXT
);
CREATE TABLE IF NOT EXISTS plan (position INTEGER PRIMARY KEY, key TEXT NOT NULL, params TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS meta (name TEXT PRIMARY KEY, value TEXT NOT NULL);
"""


@dataclass(frozen=True)
class PointOutcome:
    """What a worker returns for one point: its summary rows, or the error that stopped it."""

    key: str
    status: str
    error: str | None
    summary: list[dict[str, Any]] | None
    curve: list[dict[str, Any]] | None
    started_at: float
    wall_time: float
    worker: str


def _records(frame: pd.DataFrame) -> list[dict[str, Any]]:
    """DataFrame rows as JSON-safe dicts (missing values as None)."""
    out = []
    for row in frame.to_dict(orient="records"):
        clean = {}
        for name, value in row.items():
            if isinstance(value, np.generic):
                value = value.item()
            if value is pd.NA or (isinstance(value, float) and math.isnan(value)):
                value = None
            clean[name] = value
        out.append(clean)
    return out


def param_column(name: str) -> str:
    """Column name of a varied parameter in the results table: ``param_`` + key with dots as ``_``."""
    return "param_" + name.replace(".", "_")


def store_path(store_or_dir: str | Path) -> Path:
    """The ``study.sqlite`` of a study folder (or the path itself if it names a ``.sqlite`` file)."""
    path = Path(store_or_dir)
    return path if path.suffix == ".sqlite" else path / STORE_NAME


def _read_only(path: Path, timeout: float) -> sqlite3.Connection:
    """A connection that writes nothing, not even the WAL index files.

    Without a ``-wal`` file no connection is writing (a WAL writer keeps one while open), so
    the file is opened ``immutable``; with one, ``mode=ro`` shares the writer's index.
    """
    wal = path.with_name(path.name + "-wal")
    query = "mode=ro" if wal.exists() else "mode=ro&immutable=1"
    return sqlite3.connect(f"{path.resolve().as_uri()}?{query}", uri=True, timeout=timeout, isolation_level=None)


def check_store(store_or_dir: str | Path, field: str) -> Path:
    """A store that exists, is a study store and has points; read only (nothing is created or changed).

    Raises
    ------
    InputError
        one line: no store here, not an SQLite file (corrupt, empty, another file), not a
        study store (missing tables), or a store without points.
    """
    path = store_path(store_or_dir)
    hint = "run `virtlab sweep STUDY.yaml` first"
    if not path.exists():
        raise InputError(field, f"no study store ({STORE_NAME}) here; {hint}")
    if not path.is_file():
        raise InputError(field, f"{path} is not a file; a study store is an SQLite file made by `virtlab sweep`")
    try:
        with open(path, "rb") as handle:
            header = handle.read(len(_SQLITE_HEADER))
    except OSError as exc:
        raise InputError(field, f"cannot read {path} ({exc.strerror})") from None
    if header != _SQLITE_HEADER:
        what = "is empty" if not header else "is not an SQLite database (corrupt, or another kind of file)"
        raise InputError(field, f"{path} {what}; a study store is made by `virtlab sweep`")
    try:
        db = _read_only(path, timeout=5.0)
        try:
            tables = {name for (name,) in db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
            if not _TABLES <= tables:
                raise InputError(field, f"{path} is an SQLite file but not a study store (no {', '.join(sorted(_TABLES - tables))} table)")
            planned = db.execute("SELECT count(*) FROM plan").fetchone()[0]
            db.execute("SELECT key, params, status, summary FROM points LIMIT 1").fetchall()
        finally:
            db.close()
    except sqlite3.DatabaseError as exc:
        raise InputError(field, f"{path} is a damaged study store ({exc}); rerun the sweep into a new folder") from None
    if planned == 0:
        raise InputError(field, f"{path} holds no points; {hint}")
    return path


class StoreLock:
    """Exclusive use of a study folder by one process: ``fcntl.flock`` on its :data:`LOCK_NAME`.

    The holder writes its pid, host, command and start time into the lock file; a second
    process that cannot take the lock within ``wait`` seconds gets an :class:`InputError`
    naming the holder (exit 2).  The lock goes with the process (a ``kill -9`` frees it).
    """

    def __init__(self, folder: str | Path, command: str, *, wait: float = 0.0, field: str = "--out"):
        self.path = Path(folder) / LOCK_NAME
        self.command = command
        self.wait = wait
        self.field = field
        self._fd: int | None = None

    def holder(self) -> str:
        """Who holds the lock, from the lock file (as much as it says)."""
        try:
            with open(self.path, "rb") as handle:
                info = json.loads(handle.read(4096).decode("utf-8", "replace") or "{}")
        except (OSError, ValueError):
            info = {}
        if not isinstance(info, dict) or "pid" not in info:
            return "another virtlab process"
        return (f"`virtlab {info.get('command', '?')}` (pid {info.get('pid')} on {info.get('host', '?')}, "
                f"started {info.get('started', '?')})")

    def __enter__(self) -> "StoreLock":
        import fcntl

        fd = os.open(self.path, os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0), 0o644)
        deadline = time.monotonic() + max(self.wait, 0.0)
        while True:  # bounded by the deadline
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except OSError as exc:
                if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                    os.close(fd)
                    raise InputError(self.field, f"cannot lock {self.path} ({exc.strerror})") from None
                left = deadline - time.monotonic()
                if left <= 0:
                    os.close(fd)
                    waited = f" after waiting {self.wait:g} s" if self.wait > 0 else ""
                    raise InputError(self.field, f"{self.path.parent} is in use by {self.holder()}{waited}; let it finish, "
                                     "or pass --wait SECONDS to wait for it") from None
                time.sleep(min(0.2, left))
        info = {"command": self.command, "pid": os.getpid(), "host": socket.gethostname(),
                "started": _dt.datetime.now().astimezone().isoformat(timespec="seconds")}
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps(info).encode(), 0)
        self._fd = fd
        return self

    def __exit__(self, *exc) -> None:
        import fcntl

        if self._fd is not None:
            os.ftruncate(self._fd, 0)
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None


class StudyStore:
    """A study's SQLite store.  Open with a file path or the study's output folder."""

    def __init__(self, path: str | Path, *, readonly: bool = False):
        self.path = store_path(path)
        if readonly:  # an existing store (see check_store), read without writing anything
            self._db = _read_only(self.path, timeout=30.0)
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._db = sqlite3.connect(self.path, timeout=30.0, isolation_level=None)
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute("PRAGMA synchronous=NORMAL")  # WAL + NORMAL: a committed point survives a crash of the process
        self._db.executescript(_SCHEMA)

    def close(self) -> None:
        self._db.close()

    def __enter__(self) -> "StudyStore":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- writing --------------------------------------------------------------------------
    def set_plan(self, study) -> None:
        """Record the study's points in order (replacing an older plan) and its file text."""
        with self._transaction():
            self._db.execute("DELETE FROM plan")
            self._db.executemany(
                "INSERT INTO plan (position, key, params) VALUES (?, ?, ?)",
                [(p.index, p.key, json.dumps(p.params)) for p in study.points],
            )
            for name, value in (("name", study.name), ("description", study.description), ("study_file", study.text),
                                ("dimensions", json.dumps(list(study.dimensions)))):
                self._db.execute("INSERT OR REPLACE INTO meta (name, value) VALUES (?, ?)", (name, value))

    def commit(self, point, outcome: PointOutcome) -> None:
        """Store one finished point in its own transaction; a rerun of a stored point counts up."""
        with self._transaction():
            self._db.execute(
                """
                INSERT INTO points (key, params, protocol, virtlab_version, status, error, summary, curve,
                                    run_count, started_at, finished_at, wall_time, worker)
                VALUES (?, ?, ?, ?, ?, ?, ?, ?, 1, ?, ?, ?, ?)
                ON CONFLICT (key) DO UPDATE SET
                    status = excluded.status, error = excluded.error, summary = excluded.summary,
                    curve = excluded.curve, run_count = points.run_count + 1,
                    started_at = excluded.started_at, finished_at = excluded.finished_at,
                    wall_time = excluded.wall_time, worker = excluded.worker
                """,
                (
                    outcome.key,
                    json.dumps(point.params),
                    json.dumps(point.protocol, default=str),
                    __version__,
                    outcome.status,
                    outcome.error,
                    None if outcome.summary is None else json.dumps(outcome.summary),
                    None if outcome.curve is None else json.dumps(outcome.curve),
                    outcome.started_at,
                    time.time(),
                    outcome.wall_time,
                    outcome.worker,
                ),
            )

    @contextlib.contextmanager
    def _transaction(self):
        """One write transaction (``BEGIN IMMEDIATE``: the write lock is taken at once)."""
        self._db.execute("BEGIN IMMEDIATE")
        try:
            yield
        except BaseException:
            self._db.execute("ROLLBACK")
            raise
        self._db.execute("COMMIT")

    # -- reading --------------------------------------------------------------------------
    def finished_keys(self, *, include_failed: bool = True) -> set[str]:
        statuses = ("done", "failed") if include_failed else ("done",)
        rows = self._db.execute(
            f"SELECT key FROM points WHERE status IN ({', '.join('?' * len(statuses))})", statuses
        ).fetchall()
        return {key for (key,) in rows}

    def meta(self, name: str, default: str | None = None) -> str | None:
        row = self._db.execute("SELECT value FROM meta WHERE name = ?", (name,)).fetchone()
        return default if row is None else row[0]

    def dimensions(self) -> list[str]:
        return json.loads(self.meta("dimensions", "[]"))

    def points(self) -> pd.DataFrame:
        """One row per planned point: parameters, status, error, run count, timings."""
        rows = self._db.execute(
            """
            SELECT plan.position, plan.key, plan.params, points.status, points.error, points.run_count,
                   points.wall_time, points.finished_at, points.worker
            FROM plan LEFT JOIN points ON points.key = plan.key ORDER BY plan.position
            """
        ).fetchall()
        dims = self.dimensions()
        records = []
        for position, key, params, status, error, run_count, wall_time, finished_at, worker in rows:
            values = json.loads(params)
            record = {param_column(d): values.get(d) for d in dims}
            record.update(point=position, key=key, status=status or "pending", error=error, run_count=run_count or 0,
                          wall_time=wall_time, finished_at=finished_at, worker=worker)
            records.append(record)
        columns = [param_column(d) for d in dims] + list(POINT_COLUMNS)
        return pd.DataFrame(records, columns=columns)

    def results(self) -> pd.DataFrame:
        """The results table: one row per summary row of each planned point (failed points: one row, no values).

        Columns: ``point``, the ``param_*`` columns, ``status``, ``error``, then the summary
        columns (:data:`virtlab.measure.SUMMARY_COLUMNS`, plus SI columns when the protocol has units).
        Pending points are left out.
        """
        return self._expand("summary", SUMMARY_COLUMNS)

    def curves(self) -> pd.DataFrame:
        """The stored curve tables (``store_curve: true``), one row per relaxation, with the parameters."""
        from ..run import CURVE_COLUMNS

        return self._expand("curve", CURVE_COLUMNS, keep_empty=False)

    def _expand(self, column: str, base_columns, *, keep_empty: bool = True) -> pd.DataFrame:
        rows = self._db.execute(
            f"""
            SELECT plan.position, plan.params, points.status, points.error, points.{column}
            FROM plan JOIN points ON points.key = plan.key ORDER BY plan.position
            """
        ).fetchall()
        dims = self.dimensions()
        records = []
        for position, params, status, error, payload in rows:
            values = json.loads(params)
            head = {"point": position, **{param_column(d): values.get(d) for d in dims}, "status": status, "error": error}
            table = json.loads(payload) if payload else []
            if not table and keep_empty:
                records.append(head)
            for row in table:
                records.append({**head, **row})
        extra = []
        for record in records:
            for name in record:
                if name not in extra:
                    extra.append(name)
        head_columns = ["point", *(param_column(d) for d in dims), "status", "error"]
        # a load test's columns come in their fixed order; other kinds (experiments, cluster scans) have their own
        named, base = set(head_columns), set(base_columns)
        loads = not any(r.keys() - named for r in records) or any(base & r.keys() for r in records)
        columns = head_columns + ([c for c in base_columns if c not in head_columns] if loads else [])
        columns += [c for c in extra if c not in columns]
        frame = pd.DataFrame(records, columns=columns)
        for name in columns[len(head_columns):]:
            if name in _TEXT_COLUMNS:
                continue
            given = [v for v in frame[name] if v is not None and not (isinstance(v, float) and math.isnan(v))]
            if any(isinstance(v, str) or not isinstance(v, (int, float)) for v in given):
                continue  # a text value (e.g. which contact failed first): kept as it is
            values = [None if v is None else float(v) for v in frame[name]]
            frame[name] = pd.array(values, dtype="Float64")  # missing stays missing (empty in CSV), never NaN
        return frame
