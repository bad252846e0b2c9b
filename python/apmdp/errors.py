"""The apmdp exception hierarchy.

Every error apmdp raises on purpose is an :class:`ApmdpError`. Errors caused by bad input
also derive from :class:`ValueError`, so ``except ValueError`` keeps working for callers
that do not know apmdp's classes. Errors raised by the Rust core are mapped onto these
classes once, in the binding layer.
"""

from __future__ import annotations

__all__ = [
    "AlphabetError",
    "ApmdpError",
    "AutomatonTimeLimitError",
    "AutomatonTooLargeError",
    "CellError",
    "CheckpointError",
    "CorpusError",
    "CoverageError",
    "DuplicateNameError",
    "HOAError",
    "InvalidArgumentError",
    "InvalidModelError",
    "MissingDependencyError",
    "OutputFileError",
    "ParseError",
    "PlanCheckError",
    "RoomSplitError",
    "TranslationError",
    "UnknownPlaceError",
    "UnknownPropositionError",
    "UnreachableCellsWarning",
    "UnsupportedTaskError",
    "WorldError",
    "WorldFileError",
]


class ApmdpError(Exception):
    """Base class of every error raised by apmdp."""


class InvalidModelError(ApmdpError, ValueError):
    """An MDP given to the core is malformed (bad row pointers, indices, probabilities)."""


class InvalidArgumentError(ApmdpError, ValueError):
    """An argument to an apmdp function is bad (wrong length, out of range, unknown option)."""


class ParseError(ApmdpError, ValueError):
    """Text that should be an LTL formula (or another apmdp syntax) does not parse.

    Attributes:
        column: 1-based column of the offending character, or ``None`` if unknown.
    """

    def __init__(self, message: str, column: int | None = None) -> None:
        super().__init__(message)
        self.column = column


class HOAError(ParseError):
    """A HOA (Hanoi Omega-Automata) file is malformed or not deterministic."""


class UnknownPropositionError(ApmdpError, ValueError):
    """A task or command names a proposition the world does not define."""


class UnsupportedTaskError(ApmdpError, ValueError):
    """A task the planners refuse (e.g. recurrence such as ``G F a``), with the reason."""


class AlphabetError(ApmdpError, ValueError):
    """A letter, trace or alphabet given to an automaton is malformed or unknown to it."""


class AutomatonTooLargeError(ApmdpError):
    """An automaton translation passed its budget (``apmdp plan``: status ``budget``).

    Attributes:
        limit: which budget: ``"max_states"`` (residual states), ``"dnf_terms"`` (the
            disjuncts of one residual) or ``"time_limit"`` (seconds, see
            :class:`AutomatonTimeLimitError`).
    """

    def __init__(self, message: str, limit: str = "max_states") -> None:
        super().__init__(message)
        self.limit = limit


class AutomatonTimeLimitError(AutomatonTooLargeError):
    """An automaton translation (or other automaton work) passed its time limit."""

    def __init__(self, message: str) -> None:
        super().__init__(message, limit="time_limit")


class WorldError(ApmdpError, ValueError):
    """A world (or world file) is malformed: unknown names, a start in a wall, ..."""


class CellError(WorldError):
    """A cell is out of bounds or a wall where a free cell is needed (e.g. the start)."""


class DuplicateNameError(WorldError):
    """A place name is given twice or clashes with a canonical name (``room_7``, ...)."""


class UnknownPlaceError(WorldError):
    """A place (or an argument) refers to a room, floor or world that does not exist."""


class RoomSplitError(WorldError):
    """A room has cells on more than one floor (the hierarchy must be a chain)."""


class WorldFileError(WorldError):
    """A world file cannot be read: syntax, unknown keys, wrong types, size limits."""


class UnreachableCellsWarning(UserWarning):
    """Some free cells of a world cannot be reached from its start."""


class CorpusError(ApmdpError, ValueError):
    """A corpus file is malformed or misaligned."""


class CheckpointError(ApmdpError, ValueError):
    """A model checkpoint is corrupt, incompatible or tampered with."""


class TranslationError(ApmdpError, ValueError):
    """A command cannot be translated to LTL (e.g. it names none of the world's places)."""


class CoverageError(TranslationError):
    """A command cannot be represented exactly: part of it would be left out of the task.

    Raised instead of translating a command with words that name no place of the world
    ("the kitchen", "landmark 7") or with more places than the model can write. ``apmdp
    plan`` then exits 1 and plans nothing.

    Attributes:
        words: the words (phrases) that could not be placed.
    """

    def __init__(self, message: str, words: tuple[str, ...] = ()) -> None:
        super().__init__(message)
        self.words = words


class OutputFileError(ApmdpError, ValueError):
    """A file apmdp was asked to write cannot be written there, and nothing was changed.

    Raised for a destination that is not a regular file or a new name (a directory, a
    block device, a socket, a FIFO without a reader), a missing or non-folder parent,
    and an output folder that is a file or is held by another run.

    Attributes:
        path: The destination as given.
        kind: What is there (``"directory"``, ``"FIFO"``, ``"missing folder"``, ...).
    """

    def __init__(self, message: str, path: object = None, kind: str | None = None) -> None:
        super().__init__(message)
        self.path = path
        self.kind = kind


class MissingDependencyError(ApmdpError, ImportError):
    """An optional dependency is not installed; the message names the extra to install."""


class PlanCheckError(ApmdpError, AssertionError):
    """A plan failed the independent check: this is a bug in apmdp, please report it."""
