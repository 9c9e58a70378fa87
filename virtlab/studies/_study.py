"""Study files: a protocol and the parameters to vary, expanded into points (PyBaMM's ``BatchStudy``).

A study file is YAML (all errors name the key and what is allowed)::

    name: chain_omega                  # store and report folder name
    description: free text             # optional
    protocol: ../protocols/bead_tension.yaml   # a path relative to the study file, or a list
                                       # of paths (a dimension named protocol_file: e.g. lattices)
    set:                               # fixed overrides applied to every point (dotted keys)
      load.points: 20
    vary:                              # each key a dotted protocol field; values one of
      omega: {geomspace: [1.1, 50, 20]}   #   a list, a single value,
      load.start: [-0.1, -0.05]           #   {linspace: [a, b, n]}, {geomspace: [a, b, n]},
                                          #   {arange: [start, stop, step]}
    combine: grid                      # grid (every combination) | zip (lists side by side)
    store_curve: false                 # also keep each point's curve table

A *point* is one protocol run with the overrides of one combination.  Its key hashes the
point's full protocol mapping and the virtlab version, so a changed protocol file or a new
virtlab release gives new keys (and new runs) while an unchanged one is never recomputed.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from .. import __version__
from ..errors import InputError, quote
from ..protocols import _schema
from ._limits import MAX_POINTS, MAX_POINTS_CEILING

Combine = Literal["grid", "zip"]
PROTOCOL_DIMENSION = "protocol_file"

_TOP_KEYS = {"name", "description", "protocol", "set", "vary", "combine", "store_curve"}
_RANGES = {"linspace", "geomspace", "arange"}


@dataclass(frozen=True)
class Point:
    """One run of a study.

    Attributes
    ----------
    index : int
        Position in the study's plan (tables are sorted by it).
    key : str
        Hash of the point's protocol mapping and the virtlab version: the store's primary key.
    params : dict
        The varied values of this point, by dotted key (and ``protocol_file``).
    protocol : dict
        The raw protocol mapping with every override applied (validated when the point runs).
    """

    index: int
    key: str
    params: dict[str, Any]
    protocol: dict[str, Any]


@dataclass(frozen=True)
class Study:
    """A parsed study file: its name, the dimensions varied and every point."""

    name: str
    description: str
    source: str
    dimensions: tuple[str, ...]
    points: tuple[Point, ...]
    store_curve: bool
    text: str

    def __len__(self) -> int:
        return len(self.points)


def point_key(protocol: dict[str, Any]) -> str:
    """The store key of a point: sha256 of its canonical protocol mapping and ``virtlab.__version__``."""
    canonical = json.dumps({"protocol": protocol, "virtlab": __version__}, sort_keys=True, default=str)
    return hashlib.sha256(canonical.encode()).hexdigest()[:32]


def _as_python(value: Any) -> Any:
    """numpy scalars to plain Python numbers (YAML, JSON and hashes see the same value)."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float):
        return float(f"{value:.15g}")  # geomspace/linspace round-off must not change keys
    return value


def _count(field: str, count: int, max_points: int) -> int:
    if count > max_points:
        raise InputError(field, f"gives {count} values; a study has at most {max_points} points "
                         "(raise the limit with `virtlab sweep --max-points N`)")
    return count


def expand_values(field: str, spec: Any, max_points: int = MAX_POINTS) -> list[Any]:
    """A list of values from a list, a single value or a ``{linspace|geomspace|arange: [...]}`` range.

    The number of values is checked against ``max_points`` before any array is built.
    """
    if isinstance(spec, dict):
        if len(spec) != 1 or next(iter(spec)) not in _RANGES:
            raise InputError(field, f"a range is one of {', '.join(sorted(_RANGES))}, e.g. {{geomspace: [1.1, 50, 20]}}; got {quote(spec)}")
        (kind, args), = spec.items()
        numbers = [_schema.finite_float(a) for a in args] if isinstance(args, list) else []
        if len(numbers) != 3 or any(n is None for n in numbers):
            raise InputError(f"{field}.{kind}", f"expected three finite numbers [start, stop, {'step' if kind == 'arange' else 'count'}], got {quote(args)}")
        start, stop, third = numbers
        if kind == "arange":
            if third <= 0:
                raise InputError(f"{field}.arange", f"the step must be > 0; got {quote(args[2])}")
            span = (stop - start) / third
            _count(f"{field}.arange", math.ceil(span) if math.isfinite(span) else max_points + 1, max_points)
            values = np.arange(start, stop, third)
        else:
            if not third.is_integer() or third < 1:
                raise InputError(f"{field}.{kind}", f"the count must be a whole number >= 1, got {quote(args[2])}")
            count = _count(f"{field}.{kind}", int(third), max_points)
            if kind == "geomspace" and (start <= 0 or stop <= 0):
                raise InputError(f"{field}.geomspace", f"both ends must be > 0, got {quote(args[0])} and {quote(args[1])}")
            values = (np.geomspace if kind == "geomspace" else np.linspace)(start, stop, count)
        out = [_as_python(v) for v in values]
    elif isinstance(spec, list):
        _count(field, len(spec), max_points)
        out = [_as_python(v) for v in spec]
    else:
        out = [_as_python(spec)]
    if not out:
        raise InputError(field, "gives no values")
    return out


def _read_mapping(path: Path) -> tuple[dict[str, Any], str]:
    return _schema.read_yaml_file(path, "study")


def load_study(path: str | Path, *, max_points: int = MAX_POINTS) -> Study:
    """Read a study file and expand it into points (at most ``max_points``, checked before building them).

    Raises
    ------
    InputError
        for a malformed study (unknown key, a bad range, a missing protocol file, a base
        protocol that is invalid with the fixed ``set`` overrides).  A single point that is
        invalid (e.g. ``omega <= 1`` in a grid) is not an error here: it fails when run and
        is recorded with its message.
    """
    if isinstance(max_points, bool) or not isinstance(max_points, int) or not 1 <= max_points <= MAX_POINTS_CEILING:
        raise InputError("--max-points", f"got {quote(max_points)}; allowed: a whole number from 1 to {MAX_POINTS_CEILING}")
    path = Path(path)
    data, text = _read_mapping(path)
    extra = sorted(set(data) - _TOP_KEYS)
    if extra:
        raise InputError(extra[0], f"unknown key in a study file; allowed: {', '.join(sorted(_TOP_KEYS))}")
    name = _schema.check_name(data.get("name", path.stem))
    description = data.get("description", "") or ""
    combine = data.get("combine", "grid")
    if combine not in ("grid", "zip"):
        raise InputError("combine", f"got {quote(combine)}; allowed: grid, zip")
    store_curve = data.get("store_curve", False)
    if not isinstance(store_curve, bool):
        raise InputError("store_curve", f"expected true or false, got {quote(store_curve)}")

    fixed = data.get("set", {}) or {}
    if not isinstance(fixed, dict):
        raise InputError("set", "must be a mapping of dotted protocol keys to values, e.g. {load.points: 20}")
    vary = data.get("vary", {}) or {}
    if not isinstance(vary, dict):
        raise InputError("vary", "must be a mapping of dotted protocol keys to values or ranges")

    sources = data.get("protocol")
    if sources is None:
        raise InputError("protocol", "missing; give the protocol file (relative to the study file) or a list of them")
    sources = sources if isinstance(sources, list) else [sources]
    if not sources or not all(isinstance(s, str) and s for s in sources):
        raise InputError("protocol", f"expected a path or a list of paths, got {quote(data.get('protocol'))}")
    _count("protocol", len(sources), max_points)
    bases: dict[str, dict[str, Any]] = {}
    for source in dict.fromkeys(sources):
        protocol_path = path.parent / source
        try:
            raw, _ = _schema.read_yaml_file(protocol_path, "protocol")
        except InputError as exc:
            reason = str(exc).removeprefix(f"{exc.field}: ") if exc.field == str(protocol_path) else str(exc)
            raise InputError("protocol", f"{quote(source)} (in {path.parent}): {reason}") from None
        bases[source] = _with_overrides(raw, fixed, field="set")
        _check_base(bases[source], source, varied=set(vary) | {k.split(".")[0] for k in vary})

    dimensions = {key: expand_values(f"vary.{key}", spec, max_points) for key, spec in vary.items()}
    if len(sources) > 1:
        dimensions = {PROTOCOL_DIMENSION: list(sources), **dimensions}
    if PROTOCOL_DIMENSION in vary:
        raise InputError(f"vary.{PROTOCOL_DIMENSION}", "give several protocol files as a list under protocol:")
    names = list(dimensions)
    if combine == "zip":
        lengths = {len(v) for v in dimensions.values()}
        if len(lengths) > 1:
            raise InputError("combine", f"zip needs every varied list to have the same length; got {sorted(lengths)}")
        combos = list(zip(*dimensions.values()))
    else:
        total = math.prod(len(v) for v in dimensions.values())
        if total > max_points:
            raise InputError("vary", f"the grid has {total} points; a study has at most {max_points} "
                             "(raise the limit with `virtlab sweep --max-points N`)")
        combos = list(itertools.product(*dimensions.values()))

    points, seen = [], {}
    for combo in combos:
        params = dict(zip(names, combo))
        source = params.get(PROTOCOL_DIMENSION, sources[0])
        overrides = {k: v for k, v in params.items() if k != PROTOCOL_DIMENSION}
        protocol = _with_overrides(bases[source], overrides, field="vary")
        key = point_key(protocol)
        if key in seen:
            raise InputError("vary", f"points {seen[key]} and {params} are the same run; remove the duplicate")
        seen[key] = params
        points.append(Point(len(points), key, params, protocol))
    if not points:
        raise InputError("vary", "the study has no points")
    return Study(name, description, str(path), tuple(names), tuple(points), store_curve, text)


def _with_overrides(raw: dict[str, Any], overrides: dict[str, Any], *, field: str) -> dict[str, Any]:
    """Apply ``{dotted.key: value}`` overrides to a raw protocol mapping."""
    items = []
    for key, value in overrides.items():
        if not isinstance(key, str) or not key:
            raise InputError(field, f"keys must be dotted protocol fields, got {quote(key)}")
        _check_key(field, key, raw.get("protocol") if isinstance(raw, dict) else None)
        items.append((key, value))
    out = _schema.apply_overrides(raw, [])  # a deep copy
    for key, value in items:
        _schema.set_dotted(out, key, value, field=f"{field}.{key}")
    return out


def _check_key(field: str, key: str, kind=None) -> None:
    """A varied or fixed key must name a field of the protocol's kind (a typo should not fail every point)."""
    from ..units import _KEYS as UNIT_KEYS

    parts = key.split(".")
    sections = {"load": _schema._LOAD_KEYS, "output": _schema._OUTPUT_KEYS, "units": UNIT_KEYS}
    allowed = _schema.top_fields(kind)
    if parts[0] not in allowed:
        raise InputError(f"{field}.{key}", f"not a protocol field{f' of {kind}' if kind else ''}; allowed: {', '.join(sorted(allowed))}")
    if parts[0] in sections and len(parts) > 1 and parts[1] not in sections[parts[0]]:
        raise InputError(f"{field}.{key}", f"not a field of {parts[0]}; allowed: {', '.join(sorted(sections[parts[0]]))}")


def _check_base(raw: dict[str, Any], source: str, varied: set[str]) -> None:
    """The base protocol must be valid, except in the fields the study varies."""
    from ..protocols import load_protocol
    from ..units import resolve_omega

    try:
        load_protocol(resolve_omega(raw))
    except InputError as exc:
        if exc.field in varied or exc.field.split(".")[0] in varied or (exc.field == "omega" and "units" in varied):
            return
        raise InputError(f"{source}: {exc.field}", str(exc).split(": ", 1)[1]) from None
