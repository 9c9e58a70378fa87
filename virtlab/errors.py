"""The two kinds of failure a user can meet, each with a message that says what to change."""

from __future__ import annotations


class InputError(ValueError):
    """Bad user input: names the field and what is allowed.  The CLI prints it as one line, exit 2."""

    def __init__(self, field: str, message: str):
        self.field = field
        super().__init__(f"{field}: {message}")


class SolverError(RuntimeError):
    """A relaxation that did not reach a valid state.

    Carries the residual and the last state reached so that the caller can say why,
    instead of receiving a wrong state.
    """

    def __init__(self, message: str, *, residual: float | None = None, state: object | None = None):
        self.residual = residual
        self.state = state
        super().__init__(message if residual is None else f"{message} (residual {residual:.3e})")
