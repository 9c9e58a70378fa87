"""Reading a user's files: the one place where bytes from disk become text and YAML mappings.

Every protocol, study and data file goes through :func:`read_text`, and every YAML mapping
(files and ``--set`` values) through :func:`parse_yaml`.  Both are bounded, so a small or a
strange input cannot take unbounded time or memory:

* only regular files are read (a FIFO, a device such as ``/dev/zero``, a folder or a symbolic
  link loop is refused before anything is read), at most :data:`MAX_YAML_BYTES` of YAML and
  :data:`MAX_DATA_BYTES` of CSV data; the text must be UTF-8 without NUL bytes;
* YAML is read by a :class:`yaml.SafeLoader` that refuses anchors and aliases (``&a``, ``*a``:
  the "billion laughs" expansion), a key given twice in one mapping, keys that are not text
  (``on:``, ``yes:`` read as booleans) and nesting deeper than :data:`MAX_NESTING` levels.

Errors are :class:`~virtlab.errors.InputError` naming the file (or ``--set`` field), one line.
"""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path
from typing import Any

import yaml

from .errors import InputError, quote

MAX_YAML_BYTES = 1 << 20
"""Largest protocol or study file read: 1 MiB (the shipped ones are under 2 kB)."""

MAX_DATA_BYTES = 64 << 20
"""Largest measured-data CSV read: 64 MiB (about a million rows)."""

MAX_NESTING = 16
"""Deepest nesting of YAML lists and mappings accepted (a protocol needs three levels)."""


def _limit_text(size: int) -> str:
    return f"{size // (1 << 20)} MiB" if size >= 1 << 20 and size % (1 << 20) == 0 else f"{size} bytes"


def read_text(path: str | Path, what: str, max_bytes: int = MAX_YAML_BYTES) -> str:
    """The text of a regular file of at most ``max_bytes`` bytes, UTF-8 (a leading BOM is dropped).

    Parameters
    ----------
    path : path
    what : str
        The kind of file, for the messages (``protocol``, ``study``, ``data``).
    max_bytes : int

    Raises
    ------
    InputError
        naming the path: missing, not a regular file, a symbolic link loop, unreadable, too
        large, binary (a NUL byte) or not UTF-8.
    """
    path = Path(path)
    field = str(path)
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        # O_NONBLOCK: opening a FIFO without a writer must not wait; a regular file ignores it
        fd = os.open(path, flags)
    except FileNotFoundError:
        raise InputError(field, f"no such {what} file") from None
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise InputError(field, f"is a loop of symbolic links, not a {what} file") from None
        raise InputError(field, f"cannot open the {what} file ({exc.strerror or type(exc).__name__})") from None
    try:
        info = os.fstat(fd)
        if stat.S_ISDIR(info.st_mode):
            raise InputError(field, f"is a folder; give a {what} file")
        if not stat.S_ISREG(info.st_mode):
            kind = ("a named pipe (FIFO)" if stat.S_ISFIFO(info.st_mode) else "a device" if stat.S_ISCHR(info.st_mode)
                    or stat.S_ISBLK(info.st_mode) else "a socket" if stat.S_ISSOCK(info.st_mode) else "not a regular file")
            raise InputError(field, f"is {kind}; give a regular {what} file")
        too_large = f"is larger than {_limit_text(max_bytes)}, the limit for a {what} file"
        if info.st_size > max_bytes:
            raise InputError(field, too_large)
        chunks, total = [], 0
        while total <= max_bytes:  # bounded: stops at max_bytes + 1 bytes even if the file grows
            chunk = os.read(fd, min(1 << 20, max_bytes + 1 - total))
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
        if total > max_bytes:
            raise InputError(field, too_large)
    except OSError as exc:
        raise InputError(field, f"cannot read the {what} file ({exc.strerror or type(exc).__name__})") from None
    finally:
        os.close(fd)
    data = b"".join(chunks)
    if b"\x00" in data:
        raise InputError(field, f"is a binary file (it holds NUL bytes), not a {what} file")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(field, f"is not UTF-8 text (byte {exc.start} is not valid UTF-8); save the {what} file as UTF-8") from None


class _Refused(yaml.MarkedYAMLError):
    """A construct the strict loader does not accept, with where it is."""

    def __init__(self, problem: str, mark):
        super().__init__(problem=problem, problem_mark=mark)


class _StrictLoader(yaml.SafeLoader):
    """``SafeLoader`` without anchors, aliases, duplicate keys, non-text keys or deep nesting."""

    def __init__(self, stream):
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent, index):
        event = self.peek_event()
        if isinstance(event, yaml.AliasEvent):
            raise _Refused(f"aliases (*{event.anchor}) are not allowed; write the value out", event.start_mark)
        if getattr(event, "anchor", None):
            raise _Refused(f"anchors (&{event.anchor}) are not allowed; write each value out", event.start_mark)
        self._depth += 1
        try:
            if self._depth > MAX_NESTING:
                raise _Refused(f"nested deeper than {MAX_NESTING} levels", event.start_mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            if not isinstance(key, str):
                raise _Refused(f"key {quote(key)} is not text (YAML reads on/off/yes/no and numbers as values); "
                               "quote it", key_node.start_mark)
            if key in seen:
                raise _Refused(f"key {quote(key)} is given twice in one mapping", key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep)


def parse_yaml(text: str, source: str) -> Any:
    """Parse YAML with the strict loader; errors are one line naming ``source`` and the line."""
    try:
        return yaml.load(text, Loader=_StrictLoader)  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or "not valid YAML"
        raise InputError(source, f"malformed YAML{where}: {problem}") from None
    except RecursionError:  # unreachable with MAX_NESTING, kept as a last guard
        raise InputError(source, f"nested deeper than {MAX_NESTING} levels") from None


def read_yaml_mapping(path: str | Path, what: str) -> tuple[dict[str, Any], str]:
    """A YAML mapping read from a bounded regular file; returns the mapping and the text."""
    text = read_text(path, what, MAX_YAML_BYTES)
    data = parse_yaml(text, str(path))
    if not isinstance(data, dict):
        raise InputError(str(path), f"a {what} file must be a YAML mapping of keys (name, protocol, ...)")
    return data, text
