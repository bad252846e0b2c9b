"""Every file apmdp writes or reads whole goes through here.

Writing (:func:`atomic_write`, :func:`atomic_write_bytes`, :func:`atomic_write_text`):

- A regular file, or a new name, is written to a temporary file in the same folder,
  fsynced, then renamed over the destination, so an interrupted run leaves the old file
  (or none), never a half-written one, and never a temporary file. A new file gets the
  mode the umask gives (``0o666 & ~umask``); an overwritten file keeps its mode (and its
  owner where the process may keep it). A second hard link to an overwritten file keeps
  the old content, as with any rename-based writer.
- A symlink is followed: its target is written atomically and the link stays a link (a
  dangling link creates its target, as ``open`` would).
- A character device (``/dev/null``, ``/dev/full``, a terminal) or a FIFO is written
  through, as ``cp`` would; it is never replaced. A FIFO nobody reads is refused rather
  than waited on. ``/dev/full`` gives an ``OSError`` ("No space left on device") and
  stays a device.
- Anything else (a directory, a block device, a socket) is refused with an
  :class:`~apmdp.errors.OutputFileError` naming the path and what is there; nothing is
  changed.
- A missing parent folder (or a parent that is a file) is an ``OutputFileError`` naming
  it; the tree is never created (callers that own an output folder create it).

Other failures (a full disk, a read-only file system, a missing permission) raise the
``OSError`` with ``filename`` set to the destination.

Reading (:func:`read_bytes_limited`): a whole input file with a size limit, checked before
reading from the file's size and again while reading (a file that grows, a FIFO, a
device), with the caller's error class and wording.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import stat
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

from apmdp._messages import quote
from apmdp.errors import ApmdpError, OutputFileError

__all__ = [
    "atomic_write",
    "atomic_write_bytes",
    "atomic_write_text",
    "file_kind",
    "read_bytes_limited",
    "umask",
]

PathLike = str | os.PathLike[str]


def umask() -> int:
    """The process' umask, read without changing it where the system allows.

    Returns:
        The umask bits (e.g. ``0o022``).
    """
    try:
        with open("/proc/self/status", encoding="ascii", errors="replace") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)  # no way to read it without setting it: restore at once
    os.umask(mask)
    return mask


def file_kind(mode: int) -> str:
    """A readable name for the type of a file from its ``st_mode``.

    Args:
        mode: An ``os.stat`` mode.

    Returns:
        ``"regular file"``, ``"directory"``, ``"symlink"``, ``"character device"``,
        ``"block device"``, ``"FIFO"``, ``"socket"`` or ``"special file"``.
    """
    for test, name in (
        (stat.S_ISREG, "regular file"),
        (stat.S_ISDIR, "directory"),
        (stat.S_ISLNK, "symlink"),
        (stat.S_ISCHR, "character device"),
        (stat.S_ISBLK, "block device"),
        (stat.S_ISFIFO, "FIFO"),
        (stat.S_ISSOCK, "socket"),
    ):
        if test(mode):
            return name
    return "special file"


def _named(exc: OSError, path: PathLike) -> OSError:
    """``exc`` naming ``path`` (not the temporary file) as its file."""
    if exc.errno is None:
        return exc
    try:
        return type(exc)(exc.errno, exc.strerror, os.fspath(path))
    except TypeError:  # an OSError subclass with another constructor
        return OSError(exc.errno, exc.strerror, os.fspath(path))


def _check_folder(folder: Path, given: PathLike) -> None:
    try:
        st = os.stat(folder)
    except FileNotFoundError:
        raise OutputFileError(
            f"cannot write {quote(given)}: the folder {quote(folder)} does not exist",
            given,
            "missing folder",
        ) from None
    except NotADirectoryError:
        raise OutputFileError(
            f"cannot write {quote(given)}: {quote(folder)} is not a folder (a part of it is "
            "a file)",
            given,
            "not a folder",
        ) from None
    except OSError as exc:
        raise _named(exc, given) from None
    if not stat.S_ISDIR(st.st_mode):
        raise OutputFileError(
            f"cannot write {quote(given)}: {quote(folder)} is a {file_kind(st.st_mode)}, "
            "not a folder",
            given,
            "not a folder",
        )


def _refuse(given: PathLike, kind: str, why: str = "") -> OutputFileError:
    return OutputFileError(
        f"cannot write {quote(given)}: it is a {kind}{why}; apmdp replaces only regular files",
        given,
        kind,
    )


def atomic_write(path: PathLike, write: Callable[[BinaryIO], None]) -> None:
    """Write a file through ``write(fh)``, atomically where the destination is a file.

    See the module's description for what happens to each kind of destination.

    Args:
        path: The destination.
        write: Called once with a binary file to write the content to.

    Raises:
        OutputFileError: The destination is a directory, block device, socket or a FIFO
            without a reader, or its folder is missing or not a folder. Nothing changed.
        OSError: Writing failed (full disk, permissions, ...); ``filename`` is ``path``.
            A regular destination is unchanged and no temporary file is left.
    """
    given = os.fspath(path)
    p = Path(given)
    try:
        st: os.stat_result | None = os.stat(p)
    except (FileNotFoundError, NotADirectoryError):
        st = None
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise OutputFileError(
                f"cannot write {quote(given)}: it is a symlink loop", given, "symlink loop"
            ) from None
        raise _named(exc, given) from None
    if st is not None and (stat.S_ISCHR(st.st_mode) or stat.S_ISFIFO(st.st_mode)):
        _write_through(p, given, write, fifo=stat.S_ISFIFO(st.st_mode))
        return
    if st is not None and not stat.S_ISREG(st.st_mode):
        raise _refuse(given, file_kind(st.st_mode))
    target = Path(os.path.realpath(p)) if p.is_symlink() else p
    _check_folder(target.parent, given)
    if st is None:
        mode, owner = 0o666 & ~umask(), None
    else:
        mode, owner = stat.S_IMODE(st.st_mode), (st.st_uid, st.st_gid)
    _replace(target, given, write, mode, owner)


def _replace(
    target: Path,
    given: PathLike,
    write: Callable[[BinaryIO], None],
    mode: int,
    owner: tuple[int, int] | None,
) -> None:
    # a short prefix: the temporary name must fit NAME_MAX even when the target's name does
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name[:64]}.", suffix=".tmp", dir=target.parent)
    except OSError as exc:
        raise _named(exc, given) from None
    try:
        with os.fdopen(fd, "wb") as fh:
            if owner is not None and owner != (os.geteuid(), os.getegid()):
                with contextlib.suppress(OSError):  # kept only where we may keep it
                    os.fchown(fh.fileno(), *owner)
            os.fchmod(fh.fileno(), mode)  # after fchown, which may clear set-id bits
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        try:
            now = os.lstat(target)
        except FileNotFoundError:
            now = None
        if now is not None and not stat.S_ISREG(now.st_mode):
            raise _refuse(given, file_kind(now.st_mode), " (it changed while apmdp wrote)")
        os.replace(tmp, target)
    except OSError as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise _named(exc, given) from None
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    with contextlib.suppress(OSError):  # make the rename itself durable (best effort)
        dfd = os.open(target.parent, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)


def _write_through(
    p: Path, given: PathLike, write: Callable[[BinaryIO], None], *, fifo: bool
) -> None:
    flags = os.O_WRONLY | os.O_NOCTTY | getattr(os, "O_CLOEXEC", 0)
    if fifo:
        flags |= os.O_NONBLOCK  # without a reader: ENXIO at once instead of waiting forever
    try:
        fd = os.open(p, flags)
    except OSError as exc:
        if fifo and exc.errno == errno.ENXIO:
            raise OutputFileError(
                f"cannot write {quote(given)}: it is a FIFO that nobody reads", given, "FIFO"
            ) from None
        raise _named(exc, given) from None
    try:
        if fifo:
            fcntl.fcntl(fd, fcntl.F_SETFL, fcntl.fcntl(fd, fcntl.F_GETFL) & ~os.O_NONBLOCK)
        with os.fdopen(fd, "wb") as fh:
            fd = -1
            write(fh)
            fh.flush()
    except OSError as exc:
        raise _named(exc, given) from None
    finally:
        if fd >= 0:
            os.close(fd)


def atomic_write_bytes(path: PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` with :func:`atomic_write`.

    Args:
        path: The destination.
        data: The content.

    Raises:
        OutputFileError: See :func:`atomic_write`.
        OSError: See :func:`atomic_write`.
    """

    def write(fh: BinaryIO) -> None:
        fh.write(data)

    atomic_write(path, write)


def atomic_write_text(path: PathLike, text: str) -> None:
    """Write UTF-8 ``text`` to ``path`` with :func:`atomic_write`.

    Args:
        path: The destination.
        text: The content.

    Raises:
        OutputFileError: See :func:`atomic_write`.
        OSError: See :func:`atomic_write`.
    """
    atomic_write_bytes(path, text.encode("utf-8"))


def read_bytes_limited(
    path: PathLike,
    limit: int,
    *,
    what: str = "file",
    error: type[ApmdpError] = OutputFileError,
) -> bytes:
    """Read a whole input file of at most ``limit`` bytes.

    The size is checked from the file's metadata before reading and again while reading,
    so a file that grows, a FIFO or a device (``/dev/zero``) cannot exceed it either.

    Args:
        path: The file.
        limit: The most bytes allowed.
        what: What the file is, for messages (``"world file"``, ``"checkpoint"``, ...).
        error: The error class to raise (it takes the message as its one argument).

    Returns:
        The content.

    Raises:
        ApmdpError: Of class ``error``: ``"cannot read {what} 'path': reason"`` (missing,
            a directory, no permission) or ``"{what} 'path' is N bytes; the limit is L"``.
    """
    p = Path(path)
    try:
        with open(p, "rb") as fh:
            st = os.fstat(fh.fileno())
            if stat.S_ISDIR(st.st_mode):
                raise error(f"cannot read {what} {quote(p)}: it is a directory")
            if stat.S_ISREG(st.st_mode) and st.st_size > limit:
                raise error(f"{what} {quote(p)} is {st.st_size} bytes; the limit is {limit}")
            data = fh.read(limit + 1)
    except OSError as exc:
        raise error(f"cannot read {what} {quote(p)}: {exc.strerror or exc}") from None
    if len(data) > limit:
        raise error(f"{what} {quote(p)} is more than {limit} bytes; the limit is {limit}")
    return data
