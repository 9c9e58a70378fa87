"""The kinds of failure a user can meet, each with a message that says what to change."""

from __future__ import annotations

from typing import Any

QUOTE_LIMIT = 60
"""Characters of a user's value shown in an error message (the rest is elided, its size stated)."""


def quote(value: Any, limit: int = QUOTE_LIMIT) -> str:
    """A short, printable rendering of a user's value for an error message.

    ``repr`` of the value cut to ``limit`` characters, with the length of what was cut, so a
    megabyte string or a deeply nested list never ends up whole on one line of stderr (and is
    never rendered whole: containers are cut before ``repr`` walks them).  Newlines are escaped.
    """
    text = _bounded_repr(value, limit + 1)
    if len(text) <= limit:
        return text
    size = _size(value)
    return f"{text[:limit]}... ({size})"


def _bounded_repr(value: Any, limit: int, depth: int = 0) -> str:
    """``repr`` of at most about ``limit`` characters, without rendering large containers whole."""
    if depth > 8:
        return "..."
    if type(value).__module__ == "numpy" and hasattr(value, "item") and getattr(value, "ndim", 1) == 0:
        value = value.item()  # a numpy scalar reads as the number it is
    if isinstance(value, (list, tuple)):
        opening, closing = ("[", "]") if isinstance(value, list) else ("(", ")")
        parts, used = [], 1
        for item in value:
            if used > limit:
                break
            part = _bounded_repr(item, limit - used, depth + 1)
            parts.append(part)
            used += len(part) + 2
        return opening + ", ".join(parts) + closing
    if isinstance(value, dict):
        parts, used = [], 1
        for key, item in value.items():
            if used > limit:
                break
            part = f"{_bounded_repr(key, limit - used, depth + 1)}: {_bounded_repr(item, limit - used, depth + 1)}"
            parts.append(part)
            used += len(part) + 2
        return "{" + ", ".join(parts) + "}"
    if isinstance(value, str) and len(value) > limit:
        value = value[: limit + 1]
    if isinstance(value, (bytes, bytearray)) and len(value) > limit:
        value = bytes(value[: limit + 1])
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 4 * limit:
        return f"<an integer of {value.bit_length()} bits>"
    return repr(value)


def _size(value: Any) -> str:
    if isinstance(value, (str, bytes, bytearray)):
        return f"{len(value)} characters"
    if isinstance(value, (list, tuple, dict)):
        return f"{len(value)} items"
    return "cut"


class InputError(ValueError):
    """Bad user input: names the field and what is allowed.  The CLI prints it as one line, exit 2."""

    def __init__(self, field: str, message: str):
        self.field = field
        shown = field if len(field) <= 2 * QUOTE_LIMIT and field.isprintable() else quote(field, 2 * QUOTE_LIMIT)
        super().__init__(f"{shown}: {message}")


class SolverError(RuntimeError):
    """A relaxation that did not reach a valid state.

    Carries the residual and the last state reached so that the caller can say why,
    instead of receiving a wrong state.
    """

    def __init__(self, message: str, *, residual: float | None = None, state: object | None = None):
        self.residual = residual
        self.state = state
        said = "" if residual is None else f"(residual {residual:.3e})"
        super().__init__(message if said in message else f"{message} {said}")  # a re-raised error says it once


class FitError(RuntimeError):
    """A fit to measured data whose result is degenerate or not physical (exit status 1).

    Raised instead of reporting a number that the data do not determine: all-zero data, a
    parameter at its bound (a non-positive rigidity), an uncertainty larger than the value,
    a singular covariance.  The message names the sample and the reason.
    """
