r"""Error messages that echo input: quoted, escaped and bounded.

Every message that repeats what a user gave (a formula, a path, a command, a file's
content) quotes it with :func:`quote`: at most :data:`QUOTE_LIMIT` characters, control
characters and terminal escapes written as ``\x1b``, ``\n``, ... so that an error line
is one line and cannot recolour or rewrite the user's terminal. The command line's error
boundary passes every message through :func:`one_line`, which enforces the same for
messages that did not quote their input.
"""

from __future__ import annotations

import os

__all__ = ["LINE_LIMIT", "QUOTE_LIMIT", "escape", "one_line", "quote"]

#: The most characters of an input value an error message repeats.
QUOTE_LIMIT = 200
#: The most characters of one error line (the boundary cuts the middle of longer ones).
LINE_LIMIT = 600


def escape(text: str) -> str:
    r"""Write every non-printable character of ``text`` as a Python escape.

    Printable characters, backslashes included, are kept as they are; control characters,
    ANSI escapes, bidirectional overrides and other invisible characters become ``\x1b``,
    ``\n``, ``\u202e``, ... (the way :func:`repr` writes them).

    Args:
        text: Any text.

    Returns:
        The text with no control or invisible characters left.
    """
    if text.isprintable():
        return text
    return "".join(ch if ch.isprintable() else repr(ch)[1:-1] for ch in text)


def quote(value: object, limit: int = QUOTE_LIMIT) -> str:
    """Quote a value for an error message, like ``repr`` but bounded.

    Args:
        value: The value: a string or a path is quoted as text (``'red_room'``), anything
            else is written as its ``repr`` (``[0, 1]``).
        limit: The most characters of the value to show.

    Returns:
        The quoted value with non-printable characters escaped; a longer value shows its
        first ``limit`` characters and how long it is: ``'aaaa'... (353000 characters)``.
    """
    if isinstance(value, os.PathLike):
        value = os.fspath(value)
    if isinstance(value, bytes):
        value = value.decode("utf-8", "backslashreplace")
    if not isinstance(value, str):
        text = repr(value)
        if len(text) > limit:
            text = f"{text[:limit]}... ({len(text)} characters)"
        return escape(text)
    if len(value) <= limit:
        return repr(value)
    return f"{value[:limit]!r}... ({len(value)} characters)"


def one_line(message: object, limit: int = LINE_LIMIT) -> str:
    """Make a message one bounded, escaped line (the command line's error boundary).

    Args:
        message: The message (an exception or text).
        limit: The most characters to keep; a longer line keeps its start and its end.

    Returns:
        The line: no control characters, at most about ``limit`` characters.
    """
    text = escape(str(message).strip())
    if len(text) <= limit:
        return text
    head = limit * 2 // 3
    tail = limit - head
    return f"{text[:head]} [... {len(text) - head - tail} characters ...] {text[-tail:]}"
