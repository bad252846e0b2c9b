"""The input size policy: every size that comes from input is checked before it is allocated.

Input can ask for far more than its own length: a 100-byte world file can ask for a
16384 x 16384 grid (5 GB), a checkpoint for a 10^6-word vocabulary (16 GB of weights), a
command line for a grid with a 5000-digit side. Every such size is checked here, with
:func:`check_size`, before anything of that size is allocated, and refused with the
caller's typed error (a :class:`ValueError` subclass from :mod:`apmdp.errors`) naming the
field, the value and the limit. There are two kinds of limit:

- **Hard limits**, where a representation ends (free cells are numbered with int32) or
  where no honest input goes (a world file nested deeper than a few levels).
- **The memory limit**: what reading one input may allocate, estimated as the size times
  the bytes one unit costs (the ``*_BYTES_EACH`` constants, measured). It is
  :data:`DEFAULT_MEMORY_LIMIT` (8 GiB: a world of about 1.5 x 10^8 cells) unless the
  environment variable ``APMDP_MEMORY_LIMIT`` says otherwise, in bytes or with a unit
  (``APMDP_MEMORY_LIMIT=48G`` lets a 48 GB machine build worlds of 9 x 10^8 cells).

The limits are plain module constants, read when a check runs, so a test or an embedding
program may also change them (``monkeypatch.setattr(limits, "WORLD_FILE_BYTES", 100)``).
"""

from __future__ import annotations

import math
import os
import re

from apmdp.errors import ApmdpError, InvalidArgumentError

__all__ = [
    "CHECKPOINT_FILE_BYTES",
    "DEFAULT_MEMORY_LIMIT",
    "GRID_CELL_BYTES_EACH",
    "INT_DIGITS",
    "MEMORY_LIMIT_ENV",
    "NESTING_DEPTH",
    "VOCAB_WORDS",
    "WORLD_CELLS",
    "WORLD_CELL_BYTES_EACH",
    "WORLD_FILE_BYTES",
    "WORLD_FILE_BYTES_EACH",
    "check_size",
    "format_bytes",
    "format_int",
    "format_value",
    "memory_limit",
]

KiB = 1024
MiB = 1024 * KiB
GiB = 1024 * MiB

#: The environment variable that sets the memory limit (bytes; ``512M``, ``48G``, ...).
MEMORY_LIMIT_ENV = "APMDP_MEMORY_LIMIT"
#: What reading one input may allocate unless :data:`MEMORY_LIMIT_ENV` is set.
DEFAULT_MEMORY_LIMIT = 8 * GiB

# -- worlds --------------------------------------------------------------------------------
#: Cells of a world's grid (X * Y * Z, walls included): free cells are numbered with int32.
WORLD_CELLS = 2**31 - 2
#: Bytes that building a world allocates per grid cell, at its peak: the int32 room grid,
#: then per free cell its linear index, room and floor indices and the temporaries of the
#: partition (measured with tracemalloc: 49 B per cell for a 3000 x 3000 layer of free
#: cells, 23 B per grid cell for ``grid(20, 20, 10, 50)``, half of whose cells are walls).
WORLD_CELL_BYTES_EACH = 56
#: Bytes per *free* cell of a generated grid (:func:`apmdp.worlds.grid`), which never
#: builds the [Z, Y, X] room grid: building it (the cells' linear indices, room and floor
#: indices and the temporaries: 21 B per free cell measured with tracemalloc for
#: ``grid(20, 20, 10, 50)``) and then its successor table (24 B), which every planner
#: needs. The default limit admits ``grid(40, 50, 20, 50)`` (10^8 free cells, 4.5 GiB).
GRID_CELL_BYTES_EACH = 48
#: World files larger than this are refused (a 10^7-cell text map takes about 50 MB).
WORLD_FILE_BYTES = 64 * MiB
#: Bytes of Python objects that parsing one byte of TOML or JSON can allocate (measured:
#: ``[[],[],...]`` makes a 64-byte list of every 3 bytes).
WORLD_FILE_BYTES_EACH = 32
#: Deepest nesting of tables and arrays in a world file (a real one nests 5 deep).
NESTING_DEPTH = 32
#: Most digits of an integer in a world file or a world spec (every int64 fits).
INT_DIGITS = 18

# -- checkpoints ---------------------------------------------------------------------------
#: Checkpoints larger than this are refused (the shipped model is 1.7 MB).
CHECKPOINT_FILE_BYTES = 256 * MiB
#: Most words of a checkpoint's source or target vocabulary (the shipped ones: hundreds).
VOCAB_WORDS = 100_000

_UNITS = {"": 1, "K": KiB, "M": MiB, "G": GiB, "T": 1024 * GiB}
_MEMORY_RE = re.compile(r"^\s*(\d{1,15})\s*([KMGT]?)(?:I?B)?\s*$", re.ASCII | re.IGNORECASE)


def format_int(value: int) -> str:
    """Write an integer for a message, without converting a huge one to decimal.

    Python refuses to write integers of more than 4300 digits (and writing one of a million
    digits takes seconds), so an integer above 10^30 is written by its size.

    Args:
        value: Any integer.

    Returns:
        ``"16384"``, or ``"a 5000-digit number"`` for a huge one.
    """
    if abs(value) < 10**30:
        return str(value)
    digits = int(abs(value).bit_length() * math.log10(2)) + 1
    sign = "negative " if value < 0 else ""
    return f"a {sign}{digits}-digit number"


def format_value(value: object, limit: int = 200) -> str:
    """Write any input value for a message: its ``repr``, bounded, and never failing.

    Args:
        value: The value (a cell, an argument, ...).
        limit: The most characters to show.

    Returns:
        ``repr(value)``, cut to ``limit`` characters with its length added when longer;
        an integer too long to write is written by its size (:func:`format_int`), and a
        value whose ``repr`` fails by its type.
    """
    if isinstance(value, int) and not isinstance(value, bool):
        return format_int(value)
    try:
        text = repr(value)
    except (ValueError, RecursionError):  # a huge int inside, or a deeply nested value
        return f"a {type(value).__name__}"
    if len(text) <= limit:
        return text
    return f"{text[:limit]}... ({len(text)} characters)"


def format_bytes(n: int) -> str:
    """Write a byte count for a message (``"15.0 GiB"``, ``"640 B"``)."""
    if n >= 10**6 * 1024 * GiB:
        return f"{format_int(n // (1024 * GiB))} TiB"
    for unit, size in (("TiB", 1024 * GiB), ("GiB", GiB), ("MiB", MiB), ("KiB", KiB)):
        if n >= size:
            return f"{n / size:.1f} {unit}"
    return f"{n} B"


def memory_limit() -> int:
    """The bytes that reading one input may allocate.

    Returns:
        :data:`DEFAULT_MEMORY_LIMIT`, or the value of the environment variable
        ``APMDP_MEMORY_LIMIT`` (bytes, or a number with a unit K, M, G or T, powers of 1024).

    Raises:
        InvalidArgumentError: The environment variable is not such a size.
    """
    text = os.environ.get(MEMORY_LIMIT_ENV)
    if text is None or not text.strip():
        return DEFAULT_MEMORY_LIMIT
    m = _MEMORY_RE.match(text)
    if m is None or int(m.group(1)) == 0:
        raise InvalidArgumentError(
            f"{MEMORY_LIMIT_ENV}={text[:40]!r} is not a memory size (bytes, or a number with "
            "K, M, G or T: 512M, 48G)"
        )
    return int(m.group(1)) * _UNITS[m.group(2).upper()]


def check_size(
    field: str,
    value: int,
    *,
    limit: int | None = None,
    bytes_each: int = 0,
    unit: str = "",
    error: type[ApmdpError] = InvalidArgumentError,
) -> int:
    """Refuse a size that comes from input before anything of that size is allocated.

    Args:
        field: What the size is, as the input names it (``"grid 16384 x 16384 x 1"``,
            ``"checkpoint 'm.pt': source_vocab"``); the message starts with it.
        value: The requested size (cells, words, bytes, digits, levels), a Python int.
        limit: The hard limit on ``value`` (inclusive), or ``None``.
        bytes_each: Bytes that one unit of ``value`` will allocate; when given,
            ``value * bytes_each`` is checked against :func:`memory_limit`.
        unit: The unit, for the message (``" cells"``, ``" words"``).
        error: The error to raise: the caller's typed error (a ``ValueError`` subclass).

    Returns:
        ``value``, unchanged, when it is within the limits.

    Raises:
        ApmdpError: ``error``, for example ``"grid 16384 x 16384 x 1 is 268435456 cells,
            which needs about 14.0 GiB of memory and exceeds the memory limit of 8.0 GiB
            (set APMDP_MEMORY_LIMIT to raise it)"``.
    """
    if limit is not None and value > limit:
        raise error(
            f"{field} is {format_int(value)}{unit}, which exceeds the limit of "
            f"{format_int(limit)}{unit}"
        )
    if bytes_each:
        need = value * bytes_each
        budget = memory_limit()
        if need > budget:
            raise error(
                f"{field} is {format_int(value)}{unit}, which needs about "
                f"{format_bytes(need)} of memory and exceeds the memory limit of "
                f"{format_bytes(budget)} (set {MEMORY_LIMIT_ENV} to raise it)"
            )
    return value
