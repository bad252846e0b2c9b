"""The rows file (``tasks.csv``) of a benchmark run, its lock, and atomic writes.

Every file is written through :mod:`apmdp._fileio` (a temporary name, then a rename); the
``write_*_atomic`` names are kept for the benchmark modules.
"""

from __future__ import annotations

import contextlib
import csv
import errno
import fcntl
import io
import json
import os
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, BinaryIO

from apmdp._fileio import atomic_write, atomic_write_bytes, read_bytes_limited
from apmdp._messages import one_line, quote
from apmdp.errors import InvalidArgumentError, OutputFileError

__all__ = [
    "LOCK_NAME",
    "MAX_RUN_FILE_BYTES",
    "ROW_COLUMNS",
    "SLIP_COLUMNS",
    "output_folder",
    "read_json",
    "read_rows",
    "read_rows_torn",
    "run_lock",
    "write_bytes_atomic",
    "write_json_atomic",
    "write_rows",
    "write_text_atomic",
    "write_with_atomic",
]

#: The lock file a run holds in its output folder (``fcntl.flock``) while it writes there.
LOCK_NAME = ".apmdp-bench.lock"
#: The largest ``tasks.csv`` / ``run.json`` a resumed run reads.
MAX_RUN_FILE_BYTES = 256 * 1024 * 1024

#: Columns of ``tasks.csv``: one row per task and method.
ROW_COLUMNS: tuple[str, ...] = (
    "task",
    "method",
    "objective",
    "template",
    "formula",
    "propositions",
    "min_level",
    "optimal_length",
    "status",
    "length",
    "seconds",
    "seconds_total",
    "backups",
    "backups_paper",
    "solves",
    "fallbacks",
    "note",
)
#: Columns a slippery run (``slip > 0``) adds after :data:`ROW_COLUMNS`: the exact
#: ``expected_steps`` and ``success_probability`` of the method's policy
#: (:class:`~apmdp.plan.result.PlanResult`), the ``gap`` of its expected steps to P-MDP's
#: optimum (:func:`apmdp.plan.result.gap`) and ``seconds_evaluate``, the time of the exact
#: evaluation (not in ``seconds``).
SLIP_COLUMNS: tuple[str, ...] = ("expected_steps", "success_probability", "gap", "seconds_evaluate")
_INT = ("task", "min_level", "optimal_length", "length", "backups", "backups_paper", "solves")
_FLOAT = ("seconds", "seconds_total")


def write_with_atomic(path: str | os.PathLike[str], write: Callable[[BinaryIO], None]) -> None:
    """Write a file through ``write(fh)`` with :func:`apmdp._fileio.atomic_write`.

    Args:
        path: the file to write (its folder must exist).
        write: called with the temporary file opened in binary mode.
    """
    atomic_write(path, write)


def write_bytes_atomic(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    atomic_write_bytes(path, data)


def write_text_atomic(path: str | os.PathLike[str], text: str) -> None:
    """Write UTF-8 ``text`` to ``path`` atomically."""
    atomic_write_bytes(path, text.encode("utf-8"))


def write_json_atomic(path: str | os.PathLike[str], data: Any) -> None:
    """Write ``data`` as indented JSON to ``path`` atomically."""
    write_text_atomic(path, json.dumps(data, indent=2, sort_keys=False) + "\n")


def write_rows(
    path: str | os.PathLike[str],
    rows: Iterable[Mapping[str, Any]],
    columns: Sequence[str] = ROW_COLUMNS,
) -> None:
    """Write benchmark rows as CSV atomically.

    Args:
        path: the file.
        rows: the rows.
        columns: the columns, in order (:data:`ROW_COLUMNS`, followed by
            :data:`SLIP_COLUMNS` in a slippery run).
    """
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(columns), lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: _cell(r.get(k)) for k in columns})
    write_text_atomic(path, buf.getvalue())


def _cell(v: Any) -> Any:
    if v is None:
        return ""
    if isinstance(v, dict | list):
        return json.dumps(v, sort_keys=True)
    return v


def read_rows(
    path: str | os.PathLike[str], columns: Sequence[str] = ROW_COLUMNS
) -> list[dict[str, Any]]:
    """Read a ``tasks.csv`` written by :func:`write_rows` (``columns``: those it must have).

    Raises:
        InvalidArgumentError: the file is unreadable, too large, not UTF-8, lacks columns,
            has a malformed line or value (named), or its last line is torn (no end of
            line: :func:`read_rows_torn` drops it instead).
    """
    return read_rows_torn(path, drop_torn=False, columns=columns)[0]


def read_rows_torn(
    path: str | os.PathLike[str],
    *,
    drop_torn: bool = True,
    columns: Sequence[str] = ROW_COLUMNS,
) -> tuple[list[dict[str, Any]], int | None]:
    """Read a ``tasks.csv``, dropping a torn last line (one cut before its end of line).

    :func:`write_rows` always ends the file with a newline and writes it atomically, so
    a last line without one was cut by something else (a copy, a full disk, a hand
    edit): its values cannot be trusted, even where they parse.

    Args:
        path: the file.
        drop_torn: drop a torn last line (else it is an error).
        columns: the columns the file must have (a slippery run's:
            :data:`ROW_COLUMNS` and :data:`SLIP_COLUMNS`); those of :data:`SLIP_COLUMNS`
            it has are read as numbers.

    Returns:
        ``(rows, line number of the dropped torn line or None)``.

    Raises:
        InvalidArgumentError: as :func:`read_rows`, for anything but a torn last line.
    """
    data = read_bytes_limited(
        path, MAX_RUN_FILE_BYTES, what="rows file", error=InvalidArgumentError
    )
    where = quote(path)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InvalidArgumentError(f"{where} is not UTF-8 (byte {exc.start})") from None
    if "\x00" in text:
        line = text.count("\n", 0, text.index("\x00")) + 1
        raise InvalidArgumentError(f"{where}: line {line} has a NUL byte: not a rows file")
    torn = bool(text) and not text.endswith("\n")
    if torn and not drop_torn:
        raise InvalidArgumentError(f"{where}: the last line is torn (it has no end of line)")
    reader = csv.reader(io.StringIO(text, newline=""), strict=True)
    records: list[tuple[int, list[str]]] = []
    start = 1
    try:
        for rec in reader:
            records.append((start, rec))
            start = reader.line_num + 1
    except csv.Error as exc:
        if not (torn and "unexpected end of data" in str(exc)):
            raise InvalidArgumentError(f"{where}: line {reader.line_num}: {exc}") from None
        records.append((start, []))  # the torn record, dropped below
    torn_line: int | None = None
    if torn:
        torn_line = records.pop()[0]
    if not records:
        if torn_line is None:
            raise InvalidArgumentError(f"{where} is empty: it has no header line")
        return [], torn_line
    header = records[0][1]
    missing = [c for c in columns if c not in header]
    if missing:
        raise InvalidArgumentError(f"{where}: missing columns {missing}")
    rows = []
    for line, rec in records[1:]:
        if len(rec) != len(header):
            raise InvalidArgumentError(
                f"{where}: line {line} has {len(rec)} fields, the header {len(header)}"
            )
        rows.append(_parse_row(where, line, dict(zip(header, rec, strict=True))))
    return rows, torn_line


def _parse_row(where: str, line: int, r: Mapping[str, str]) -> dict[str, Any]:
    out: dict[str, Any] = dict(r)
    try:
        for k in _INT:
            out[k] = int(r[k]) if r[k] != "" else None
        for k in _FLOAT:
            out[k] = float(r[k]) if r[k] != "" else None
        for k in SLIP_COLUMNS:
            if k in r:
                out[k] = float(r[k]) if r[k] != "" else None
        out["propositions"] = json.loads(r["propositions"]) if r["propositions"] else {}
        out["fallbacks"] = int(r["fallbacks"]) if r["fallbacks"] != "" else 0
    except (ValueError, RecursionError) as exc:
        raise InvalidArgumentError(
            f"{where}: line {line}: malformed value ({one_line(exc, 200)})"
        ) from None
    if out["task"] is None or out["task"] < 0:
        raise InvalidArgumentError(f"{where}: line {line}: no task number")
    return out


def read_json(path: str | os.PathLike[str], what: str) -> Any:
    """Read a JSON file a run wrote (``run.json``, ``tasks.json``), with a size limit.

    Args:
        path: the file.
        what: what it is, for messages.

    Returns:
        The parsed value.

    Raises:
        InvalidArgumentError: unreadable, too large, not UTF-8 or not valid JSON (the
            message says where).
    """
    data = read_bytes_limited(path, MAX_RUN_FILE_BYTES, what=what, error=InvalidArgumentError)
    where = f"{what} {quote(path)}"
    try:
        return json.loads(data.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise InvalidArgumentError(f"{where} is not UTF-8 (byte {exc.start})") from None
    except json.JSONDecodeError as exc:
        raise InvalidArgumentError(
            f"{where} is not valid JSON ({exc.msg} at line {exc.lineno} column {exc.colno})"
        ) from None
    except (ValueError, RecursionError) as exc:  # 5000-digit numbers, deep nesting
        raise InvalidArgumentError(f"{where} is not usable JSON ({one_line(exc, 200)})") from None


def output_folder(path: str | os.PathLike[str]) -> Path:
    """Create a run's output folder (with its parents) unless it exists; refuse a non-folder.

    Args:
        path: the folder.

    Returns:
        It, as a path.

    Raises:
        OutputFileError: it (or a part of its path) exists and is not a folder.
    """
    out = Path(path)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        raise OutputFileError(
            f"output folder {quote(out)} is not a folder: it (or a part of its path) is a file",
            out,
            "not a folder",
        ) from None
    return out


@contextlib.contextmanager
def run_lock(folder: str | os.PathLike[str]) -> Iterator[None]:
    """Hold the run lock of an output folder (:data:`LOCK_NAME`, ``fcntl.flock``).

    The lock is released when the block ends or the process dies (the file stays).

    Args:
        folder: the output folder (it must exist).

    Raises:
        OutputFileError: another process holds the lock.
    """
    path = Path(folder) / LOCK_NAME
    flags = os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_NOFOLLOW", 0)
    try:
        fd = os.open(path, flags, 0o666)
    except OSError as exc:
        raise OutputFileError(
            f"cannot lock output folder {quote(folder)}: {quote(path)}: {exc.strerror or exc}",
            folder,
            "lock",
        ) from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            if exc.errno not in (errno.EAGAIN, errno.EWOULDBLOCK, errno.EACCES):
                raise
            raise OutputFileError(
                f"another run holds output folder {quote(folder)} (lock {LOCK_NAME}): wait "
                "for it to finish, or choose another folder",
                folder,
                "locked",
            ) from None
        yield
    finally:
        os.close(fd)


def ordered(rows: Iterable[Mapping[str, Any]], methods: Sequence[str]) -> list[dict[str, Any]]:
    """Rows sorted by task, then by the position of their method in ``methods``."""
    pos = {m: i for i, m in enumerate(methods)}
    return sorted((dict(r) for r in rows), key=lambda r: (int(r["task"]), pos.get(r["method"], 99)))
