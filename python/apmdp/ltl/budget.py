"""The time budget of automaton work: a deadline, checked often inside long loops.

Every translation runs under a budget of work (``max_states``) and time (``time_limit``
seconds). The time part is a :class:`Deadline`; :func:`running` makes it the *active*
deadline of the calling thread for the duration of a ``with`` block, and :func:`tick`,
called inside every potentially long loop (progression, DNF products and absorption,
minimisation, guard search), raises :class:`~apmdp.errors.AutomatonTimeLimitError` once
it has passed. A check is one thread-local read and one clock read, cheap enough to make
at every DNF product, so the work ends well within a second of the limit.

The deadline is thread-local: concurrent translations in other threads keep their own.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

from apmdp.errors import AutomatonTimeLimitError, InvalidArgumentError

__all__ = [
    "DEFAULT_TIME_LIMIT",
    "Deadline",
    "active_deadline",
    "check_time_limit",
    "running",
    "tick",
]

#: Default time budget (seconds) of one translation (``time_limit=``, ``--time-limit``).
DEFAULT_TIME_LIMIT = 10.0


class Deadline:
    """A point in time (``time.monotonic()``) after which automaton work stops.

    Attributes:
        at: the monotonic time of the deadline.
        seconds: the time limit it was made from (for messages).
    """

    __slots__ = ("at", "seconds")

    at: float
    seconds: float

    def __init__(self, seconds: float, *, start: float | None = None) -> None:
        """A deadline ``seconds`` from ``start`` (default: now).

        Raises:
            InvalidArgumentError: if ``seconds`` is not a finite number >= 0.
        """
        self.seconds = check_time_limit(seconds)
        self.at = (time.monotonic() if start is None else start) + self.seconds

    @classmethod
    def after(cls, seconds: float | None) -> Deadline | None:
        """A deadline ``seconds`` from now, or None for no time limit."""
        return None if seconds is None else cls(seconds)

    def remaining(self) -> float:
        """Seconds left (negative once passed)."""
        return self.at - time.monotonic()

    def expired(self) -> bool:
        """Whether the deadline has passed."""
        return time.monotonic() >= self.at

    def check(self, what: str = "building the automaton") -> None:
        """Raise if the deadline has passed.

        Raises:
            AutomatonTimeLimitError: naming the limit and how to raise it.
        """
        if time.monotonic() >= self.at:
            raise self.error(what)

    def error(self, what: str = "building the automaton") -> AutomatonTimeLimitError:
        """The error to raise when ``what`` ran past this deadline."""
        return AutomatonTimeLimitError(
            f"{what} passed the time limit of {self.seconds:g} s (time_limit={self.seconds:g}); "
            "raise it with --time-limit SECONDS (time_limit= in Python) or simplify the task"
        )

    def __repr__(self) -> str:
        return f"Deadline(seconds={self.seconds:g}, remaining={self.remaining():.3f})"


def check_time_limit(seconds: object) -> float:
    """Validate a time limit in seconds: a finite int or float >= 0.

    Returns:
        The limit as a float.

    Raises:
        InvalidArgumentError: naming the value.
    """
    if isinstance(seconds, bool) or not isinstance(seconds, int | float):
        raise InvalidArgumentError(f"time_limit must be a number of seconds, got {seconds!r}")
    value = float(seconds)
    if not math.isfinite(value) or value < 0:
        raise InvalidArgumentError(
            f"time_limit must be a finite number of seconds >= 0, got {seconds!r}"
        )
    return value


_LOCAL = threading.local()


def active_deadline() -> Deadline | None:
    """The calling thread's active deadline (set by :func:`running`), or None."""
    deadline: Deadline | None = getattr(_LOCAL, "deadline", None)
    return deadline


@contextmanager
def running(deadline: Deadline | None) -> Iterator[None]:
    """Make ``deadline`` the calling thread's active deadline inside the block.

    Nested blocks keep the earlier of the two deadlines (an inner call cannot extend the
    budget of the work it is part of).
    """
    outer = active_deadline()
    inner = deadline
    if outer is not None and (inner is None or outer.at <= inner.at):
        inner = outer
    _LOCAL.deadline = inner
    try:
        yield
    finally:
        _LOCAL.deadline = outer


def tick() -> None:
    """Raise if the calling thread's active deadline has passed (cheap; call often).

    Raises:
        AutomatonTimeLimitError: past the active deadline.
    """
    deadline: Deadline | None = getattr(_LOCAL, "deadline", None)
    if deadline is not None and time.monotonic() >= deadline.at:
        raise deadline.error()
