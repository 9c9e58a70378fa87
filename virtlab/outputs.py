"""Output folders: virtlab writes only into folders it made, and replaces them atomically.

Every command that writes (``run``, ``bench``, ``sweep``, ``study-report``, ``compare``) goes
through this module:

* :func:`check_output_folder` says, before any work, whether a folder may be written: a new
  path, an empty folder, or a folder holding the marker file :data:`MARKER` written by the
  same command (and, for a sweep, the same study).  Anything else is refused with one line
  naming ``--out``: a folder with a user's files, a folder made by another command or study,
  a file, a symbolic link, the current folder (``.``) or one of its parents, a place that
  cannot be written (read-only, immutable), a path whose parent is a file.  A replaced
  folder must hold nothing but the files its marker lists: a file a user put there later
  is never deleted (the command is refused and names it).
* :func:`building` is the one way a whole output folder is written: the files go into a
  fresh temporary sibling (``tempfile.mkdtemp``, so it never collides with a user's file),
  the marker is added, and the sibling is swapped in for the old folder (moved aside into
  another fresh temporary sibling, then deleted).  An error or Ctrl-C at any point leaves
  the old folder as it was and removes everything made on the way, parents included.
* :func:`claim_folder` makes (or reuses) a folder that is written piece by piece: a sweep's
  resumable store.  :func:`replace_file` writes one file inside such a folder atomically.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Iterator

from .errors import InputError, quote

MARKER = ".virtlab-output.json"
"""The file that says a folder was made by virtlab: command, study, virtlab version, date, files."""

_MARKER_LIMIT = 1 << 20  # a marker is a few hundred bytes; anything larger is not virtlab's
_FIELD = "--out"


def _reason(exc: OSError) -> str:
    return exc.strerror or type(exc).__name__


def read_marker(folder: str | Path) -> dict | None:
    """The marker of ``folder`` as a mapping, or None if it has none (or an unreadable one)."""
    path = Path(folder) / MARKER
    try:
        if not path.is_file() or path.is_symlink() or path.stat().st_size > _MARKER_LIMIT:
            return None
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or not isinstance(data.get("command"), str):
        return None
    return data


def _marker_text(command: str, study: str | None, files: list[str] | None) -> str:
    from . import __version__

    return json.dumps({
        "made_by": "virtlab", "command": command, "study": study, "virtlab": __version__,
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "files": files,
    }, indent=1) + "\n"


def _listing(folder: Path) -> list[str]:
    """Every file and folder under ``folder``, relative, folders with a trailing ``/`` (not following links)."""
    out = []
    for root, dirs, files in os.walk(folder):
        rel = Path(root).relative_to(folder)
        out += [f"{(rel / d).as_posix()}/" for d in dirs]
        out += [(rel / f).as_posix() for f in files]
    return sorted(p for p in out if p != MARKER)


def _nearest_existing(path: Path) -> Path:
    for candidate in (path, *path.parents):
        if os.path.lexists(candidate):
            return candidate
    return Path(".")


def check_output_folder(out: str | Path, command: str, *, study: str | None = None, field: str = _FIELD) -> Path:
    """Refuse, before any work, an output folder that virtlab may not write; return it as a Path.

    Parameters
    ----------
    out : path
    command : str
        The writing command (``run``, ``bench``, ``sweep``, ``study-report``, ``compare``).
    study : str, optional
        For a sweep: the study name its folder must hold (a rerun of the same study reuses it).
    field : str
        The name errors give (``--out``).

    Raises
    ------
    InputError
        one line saying why and what to give instead.  Nothing is created or changed.
    """
    out = Path(out)
    if out.name in ("", ".", ".."):
        raise InputError(field, f"{out} is the current folder or a parent of it; give a new folder, e.g. reports/mine")
    try:
        resolved = out.resolve()
        here = Path.cwd().resolve()
    except (OSError, RuntimeError) as exc:  # a symbolic link loop on the way
        raise InputError(field, f"cannot follow the path {out} ({exc.__class__.__name__}); give another folder") from None
    if resolved == here or resolved in here.parents:
        raise InputError(field, f"{out} holds the current folder; give a folder inside it, e.g. reports/mine")
    if out.is_symlink():
        raise InputError(field, f"{out} is a symbolic link; give a real folder (virtlab does not write through links)")
    try:
        exists = out.exists()
        is_dir = out.is_dir()
    except OSError as exc:
        raise InputError(field, f"cannot look at {out} ({_reason(exc)})") from None
    if exists and not is_dir:
        raise InputError(field, f"{out} is a file; give a folder")
    if exists:
        try:
            entries = os.listdir(out)
        except OSError as exc:
            raise InputError(field, f"cannot read the folder {out} ({_reason(exc)})") from None
        if entries:
            marker = read_marker(out)
            if marker is None:
                raise InputError(field, f"{out} holds files that virtlab did not write (it has no {MARKER}); "
                                 "give a new or empty folder")
            if marker["command"] != command:
                raise InputError(field, f"{out} was made by `virtlab {quote(marker['command'], 20)[1:-1]}`, not "
                                 f"`virtlab {command}`; give another folder")
            if study is not None and marker.get("study") != study:
                raise InputError(field, f"{out} holds the study {quote(marker.get('study'), 40)}, not {quote(study)}; "
                                 "give another folder")
            listed = marker.get("files")
            if isinstance(listed, list):
                extra = sorted((p for p in _listing(out) if p not in listed), key=lambda p: p.endswith("/"))
                if extra:
                    raise InputError(field, f"{out} holds {quote(extra[0])}, which virtlab did not write; move it "
                                     "out of the folder or give another folder")
        if not os.access(out, os.W_OK | os.X_OK):
            raise InputError(field, f"{out} cannot be written or replaced (read-only or immutable)")
    anchor = _nearest_existing(out.parent)
    if not anchor.is_dir():
        raise InputError(field, f"{anchor} is a file, so {out} cannot be made; give another folder")
    try:  # os.access does not see every refusal (a read-only mount, /sys): make and remove an empty folder
        os.rmdir(tempfile.mkdtemp(prefix=".virtlab-probe-", dir=anchor))
    except OSError as exc:
        raise InputError(field, f"cannot write in {anchor} ({_reason(exc)}); give another folder") from None
    return out


def _make_parents(folder: Path) -> list[Path]:
    """Create ``folder`` and its missing parents; return those created (deepest last)."""
    missing = [p for p in (folder, *folder.parents) if not os.path.lexists(p)]
    created = []
    try:
        for path in reversed(missing):
            path.mkdir()
            created.append(path)
    except OSError as exc:
        _remove_created(created)
        raise InputError(_FIELD, f"cannot create {folder} ({_reason(exc)})") from None
    return created


def _remove_created(created: list[Path]) -> None:
    for path in reversed(created):
        with contextlib.suppress(OSError):
            path.rmdir()  # only if still empty: never deletes what someone else put there


def _fresh_sibling(out: Path, kind: str) -> Path:
    try:
        path = Path(tempfile.mkdtemp(prefix=f".{out.name}.virtlab-{kind}-", dir=out.parent))
        os.chmod(path, 0o777 & ~_umask())  # mkdtemp makes it private; the output folder gets the usual mode
        return path
    except OSError as exc:
        raise InputError(_FIELD, f"cannot write in {out.parent} ({_reason(exc)})") from None


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _swap_in(built: Path, out: Path) -> None:
    """Move ``built`` to ``out``; an existing ``out`` is moved aside first and deleted after."""
    if not os.path.lexists(out):
        os.rename(built, out)
        return
    aside = _fresh_sibling(out, "old")
    try:
        os.rename(out, aside / out.name)
    except OSError as exc:
        aside.rmdir()
        raise InputError(_FIELD, f"cannot replace {out} ({_reason(exc)})") from None
    try:
        os.rename(built, out)
    except BaseException:
        os.rename(aside / out.name, out)
        aside.rmdir()
        raise
    shutil.rmtree(aside, ignore_errors=True)


@contextlib.contextmanager
def building(out: str | Path, command: str, *, study: str | None = None, list_files: bool = True) -> Iterator[Path]:
    """Build an output folder in a temporary sibling and swap it in for ``out`` on success.

    Yields the temporary folder to write into.  On leaving without an error the marker is
    written (listing every file), ``out`` is checked again (it may have changed during the
    work) and replaced.  ``list_files=False`` (a folder written piece by piece later, never
    replaced whole) writes no listing, so later files do not make it foreign.  On any error (or Ctrl-C) the temporary folder and every parent
    folder made for it are removed and ``out`` is left as it was.
    """
    out = check_output_folder(out, command, study=study)
    created = _make_parents(out.parent)
    try:
        built = _fresh_sibling(out, "tmp")
    except BaseException:
        _remove_created(created)
        raise
    try:
        yield built
        listing = _listing(built) if list_files else None
        (built / MARKER).write_text(_marker_text(command, study, listing), encoding="utf-8")
        check_output_folder(out, command, study=study)
        _swap_in(built, out)
    except BaseException:
        shutil.rmtree(built, ignore_errors=True)
        _remove_created(created)
        raise


def claim_folder(out: str | Path, command: str, *, study: str | None = None) -> Path:
    """A folder that ``command`` writes piece by piece (a sweep's store): made with its marker, or reused.

    A folder with the same command's (and study's) marker is reused as it is; a new or empty
    one is made atomically with the marker (so a folder without a marker never holds a store).
    """
    out = check_output_folder(out, command, study=study)
    if read_marker(out) is not None:
        return out
    with building(out, command, study=study, list_files=False):
        pass
    return out


@contextlib.contextmanager
def replace_file(path: str | Path) -> Iterator[Path]:
    """Write one file atomically: yields a temporary path beside ``path``, moved over it on success."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.virtlab-tmp-", dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
