"""Hostile and careless destinations and inputs for the files apmdp writes and reads.

Every writer goes through :mod:`apmdp._fileio`: a regular file is replaced atomically
(mode kept, umask honoured), a symlink's target is written, a character device or a FIFO
is written through and never replaced, anything else is refused with an
``OutputFileError``; nothing is left behind on a failure. Each case checks that nothing
on disk changed that should not have. FIFOs are only ever opened without blocking.
"""

from __future__ import annotations

import contextlib
import errno
import os
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest

from apmdp import worlds
from apmdp._fileio import atomic_write, atomic_write_bytes, atomic_write_text, read_bytes_limited
from apmdp._messages import one_line, quote
from apmdp.bench.files import (
    ROW_COLUMNS,
    output_folder,
    read_json,
    read_rows,
    read_rows_torn,
    run_lock,
    write_rows,
)
from apmdp.errors import InvalidArgumentError, OutputFileError, WorldFileError

DEV_FULL = Path("/dev/full")
HAVE_DEV_FULL = DEV_FULL.exists() and stat.S_ISCHR(os.stat(DEV_FULL).st_mode)


@contextlib.contextmanager
def umask(mask: int) -> Iterator[None]:
    old = os.umask(mask)
    try:
        yield
    finally:
        os.umask(old)


def snapshot(folder: Path) -> dict[str, tuple[str, int, bytes | str | None]]:
    """Every entry under ``folder``: its kind, its mode and its content (or link target)."""
    out: dict[str, tuple[str, int, bytes | str | None]] = {}
    for p in sorted(folder.rglob("*")):
        st = os.lstat(p)
        if stat.S_ISLNK(st.st_mode):
            out[str(p.relative_to(folder))] = ("link", 0, os.readlink(p))
        elif stat.S_ISREG(st.st_mode):
            out[str(p.relative_to(folder))] = ("file", st.st_mode, p.read_bytes())
        else:
            out[str(p.relative_to(folder))] = ("other", st.st_mode, None)
    return out


# -- regular files, new names, symlinks ------------------------------------------------------
def test_new_file_gets_the_umask_mode(tmp_path: Path) -> None:
    for mask, mode in ((0o022, 0o644), (0o027, 0o640), (0o077, 0o600)):
        path = tmp_path / f"new_{mask:o}.txt"
        with umask(mask):
            atomic_write_text(path, "hello\n")
        assert stat.S_IMODE(path.stat().st_mode) == mode
        assert path.read_text() == "hello\n"
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


def test_overwritten_file_keeps_its_mode(tmp_path: Path) -> None:
    path = tmp_path / "old.txt"
    path.write_text("old")
    for mode in (0o600, 0o755, 0o640):
        path.chmod(mode)
        with umask(0o077):
            atomic_write_text(path, f"new {mode:o}")
        assert stat.S_IMODE(path.stat().st_mode) == mode
        assert path.read_text() == f"new {mode:o}"
    assert [p.name for p in tmp_path.iterdir()] == ["old.txt"]


def test_symlink_is_followed_and_stays_a_link(tmp_path: Path) -> None:
    target = tmp_path / "real.png"
    target.write_bytes(b"old")
    target.chmod(0o640)
    link = tmp_path / "link.png"
    link.symlink_to("real.png")
    atomic_write_bytes(link, b"new")
    assert link.is_symlink() and os.readlink(link) == "real.png"
    assert target.read_bytes() == b"new" and stat.S_IMODE(target.stat().st_mode) == 0o640
    # a link in another folder, through a chain of links
    sub = tmp_path / "sub"
    sub.mkdir()
    chain = sub / "chain"
    chain.symlink_to("../link.png")
    atomic_write_bytes(chain, b"newer")
    assert chain.is_symlink() and link.is_symlink() and target.read_bytes() == b"newer"
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["chain", "link.png", "real.png", "sub"]


def test_dangling_symlink_creates_its_target(tmp_path: Path) -> None:
    link = tmp_path / "link.txt"
    link.symlink_to("made.txt")
    atomic_write_text(link, "made")
    assert link.is_symlink() and (tmp_path / "made.txt").read_text() == "made"


def test_symlink_to_a_missing_folder_names_it(tmp_path: Path) -> None:
    link = tmp_path / "link.txt"
    link.symlink_to(tmp_path / "nowhere" / "x.txt")
    before = snapshot(tmp_path)
    with pytest.raises(OutputFileError, match="does not exist") as info:
        atomic_write_text(link, "x")
    assert "nowhere" in str(info.value) and info.value.kind == "missing folder"
    assert snapshot(tmp_path) == before


def test_symlink_loop_is_refused(tmp_path: Path) -> None:
    loop = tmp_path / "loop"
    loop.symlink_to("loop")
    with pytest.raises(OutputFileError, match="symlink loop"):
        atomic_write_text(loop, "x")
    assert loop.is_symlink() and os.readlink(loop) == "loop"


def test_long_file_name_fits(tmp_path: Path) -> None:
    path = tmp_path / ("n" * 250 + ".txt")  # the temporary name must fit NAME_MAX too
    atomic_write_text(path, "x")
    assert path.read_text() == "x" and len(list(tmp_path.iterdir())) == 1


# -- special files: never replaced ----------------------------------------------------------
def test_fifo_without_reader_is_refused_and_stays_a_fifo(tmp_path: Path) -> None:
    fifo = tmp_path / "plan.png"
    os.mkfifo(fifo)
    with pytest.raises(OutputFileError, match="FIFO") as info:
        atomic_write_bytes(fifo, b"\x89PNG" * 1000)
    assert quote(fifo) in str(info.value) and info.value.kind == "FIFO"
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    assert [p.name for p in tmp_path.iterdir()] == ["plan.png"]


def test_fifo_with_reader_is_written_through(tmp_path: Path) -> None:
    fifo = tmp_path / "out.dot"
    os.mkfifo(fifo)
    reader = os.open(fifo, os.O_RDONLY | os.O_NONBLOCK)  # never blocks
    try:
        atomic_write_text(fifo, "digraph {}\n")  # smaller than a pipe's buffer
        assert os.read(reader, 1000) == b"digraph {}\n"
    finally:
        os.close(reader)
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode) and len(list(tmp_path.iterdir())) == 1


def test_symlink_to_a_fifo_stays_a_link_to_a_fifo(tmp_path: Path) -> None:
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    link = tmp_path / "link.png"
    link.symlink_to("fifo")
    with pytest.raises(OutputFileError, match="FIFO"):
        atomic_write_bytes(link, b"x")
    assert link.is_symlink() and stat.S_ISFIFO(os.lstat(fifo).st_mode)


@pytest.mark.parametrize("via_link", [False, True])
def test_directory_is_refused(tmp_path: Path, via_link: bool) -> None:
    folder = tmp_path / "pictures"
    folder.mkdir()
    (folder / "keep.txt").write_text("keep")
    dest = folder
    if via_link:
        dest = tmp_path / "link"
        dest.symlink_to("pictures")
    before = snapshot(tmp_path)
    with pytest.raises(OutputFileError, match="directory") as info:
        atomic_write_text(dest, "x")
    assert info.value.kind == "directory" and quote(dest) in str(info.value)
    assert snapshot(tmp_path) == before


def test_dev_null_is_written_through() -> None:
    atomic_write_text(os.devnull, "discarded")
    assert stat.S_ISCHR(os.stat(os.devnull).st_mode)


@pytest.mark.skipif(not HAVE_DEV_FULL, reason="no /dev/full")
@pytest.mark.skipif(os.geteuid() != 0, reason="only root could replace /dev/full")
def test_dev_full_stays_a_device() -> None:
    st = os.stat(DEV_FULL)
    with pytest.raises(OSError) as info:
        atomic_write_bytes(DEV_FULL, b"x" * 100_000)
    assert info.value.errno == errno.ENOSPC and info.value.filename == str(DEV_FULL)
    after = os.stat(DEV_FULL)
    assert stat.S_ISCHR(after.st_mode) and after.st_rdev == st.st_rdev
    assert not [p for p in DEV_FULL.parent.iterdir() if p.name.startswith(".full.")]


# -- folders ---------------------------------------------------------------------------------
def test_missing_folder_is_named_and_not_created(tmp_path: Path) -> None:
    dest = tmp_path / "a" / "b" / "plan.png"
    with pytest.raises(OutputFileError, match="does not exist") as info:
        atomic_write_bytes(dest, b"x")
    assert quote(tmp_path / "a" / "b") in str(info.value)
    assert list(tmp_path.iterdir()) == []


def test_parent_that_is_a_file_is_named(tmp_path: Path) -> None:
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    for dest in (blocker / "x.png", blocker / "sub" / "x.png"):
        with pytest.raises(OutputFileError, match="not a folder"):
            atomic_write_bytes(dest, b"x")
    assert snapshot(tmp_path) == {"a_file": ("file", blocker.stat().st_mode, b"not a folder")}


# -- failures leave the old file and no temporary file ---------------------------------------
@pytest.mark.parametrize("error", [RuntimeError("boom"), KeyboardInterrupt()])
def test_failed_write_keeps_the_old_file(tmp_path: Path, error: BaseException) -> None:
    path = tmp_path / "tasks.csv"
    path.write_text("old\n")

    def write(fh: object) -> None:
        fh.write(b"half a ")  # type: ignore[attr-defined]
        raise error

    with pytest.raises(type(error)):
        atomic_write(path, write)
    assert path.read_text() == "old\n" and [p.name for p in tmp_path.iterdir()] == ["tasks.csv"]


def test_failed_rename_names_the_destination(tmp_path: Path, monkeypatch) -> None:
    path = tmp_path / "summary.json"
    path.write_text("{}")

    def replace(src: object, dst: object) -> None:
        raise OSError(errno.EROFS, "Read-only file system", str(src))

    monkeypatch.setattr(os, "replace", replace)
    with pytest.raises(OSError) as info:
        atomic_write_text(path, '{"a": 1}')
    assert info.value.filename == str(path)  # not the temporary name
    assert path.read_text() == "{}" and [p.name for p in tmp_path.iterdir()] == ["summary.json"]


def test_read_only_folder_is_an_os_error(tmp_path: Path, monkeypatch) -> None:
    folder = tmp_path / "ro"
    folder.mkdir()

    # as root (here, and in CI) a mode of 0o555 does not stop a write: make the temporary
    # file's creation fail as a read-only folder makes it fail for anyone else
    def mkstemp(*args: object, **kwargs: object) -> tuple[int, str]:
        raise PermissionError(errno.EACCES, "Permission denied", str(folder))

    monkeypatch.setattr(tempfile, "mkstemp", mkstemp)
    with pytest.raises(PermissionError) as info:
        atomic_write_text(folder / "x.txt", "x")
    assert info.value.filename == str(folder / "x.txt")
    assert list(folder.iterdir()) == []


# -- World.save through the same writer -----------------------------------------------------
def test_world_save_honours_umask_mode_and_symlinks(tmp_path: Path) -> None:
    e1 = worlds.get("e1")
    new = tmp_path / "e1.toml"
    with umask(0o022):
        e1.save(new)
    assert stat.S_IMODE(new.stat().st_mode) == 0o644  # was -rw------- (mkstemp's mode)
    new.chmod(0o664)
    with umask(0o077):
        worlds.get("drone").save(new)
    assert stat.S_IMODE(new.stat().st_mode) == 0o664
    link = tmp_path / "world.toml"
    link.symlink_to("e1.toml")
    e1.save(link)
    assert link.is_symlink() and type(e1).load(new) == e1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["e1.toml", "world.toml"]


def test_world_save_refuses_special_files_and_missing_folders(tmp_path: Path) -> None:
    e1 = worlds.get("e1")
    fifo = tmp_path / "w.toml"
    os.mkfifo(fifo)
    (tmp_path / "d.json").mkdir()
    before = snapshot(tmp_path)
    with pytest.raises(OutputFileError, match="FIFO"):
        e1.save(fifo)
    with pytest.raises(OutputFileError, match="directory"):
        e1.save(tmp_path / "d.json")
    with pytest.raises(OutputFileError, match="does not exist"):
        e1.save(tmp_path / "missing" / "w.toml")
    with pytest.raises(WorldFileError, match="txt"):
        e1.save(tmp_path / "w.txt")
    assert snapshot(tmp_path) == before


# -- size-limited reads ----------------------------------------------------------------------
def test_read_limited(tmp_path: Path) -> None:
    path = tmp_path / "w.toml"
    path.write_bytes(b"x" * 11)
    assert read_bytes_limited(path, 11, what="world file", error=WorldFileError) == b"x" * 11
    with pytest.raises(WorldFileError, match="is 11 bytes; the limit is 10"):
        read_bytes_limited(path, 10, what="world file", error=WorldFileError)
    with pytest.raises(WorldFileError, match=r"cannot read world file .*directory"):
        read_bytes_limited(tmp_path, 10, what="world file", error=WorldFileError)
    with pytest.raises(WorldFileError, match="cannot read world file"):
        read_bytes_limited(tmp_path / "none", 10, what="world file", error=WorldFileError)


@pytest.mark.skipif(not Path("/dev/zero").exists(), reason="no /dev/zero")
def test_read_limited_stops_an_endless_device() -> None:
    with pytest.raises(InvalidArgumentError, match="more than 1000 bytes"):
        read_bytes_limited("/dev/zero", 1000, what="rows file", error=InvalidArgumentError)


# -- the benchmark's run files -------------------------------------------------------------
def _rows_text(n: int) -> str:
    from apmdp.bench.files import _cell  # the writer's own cell format

    lines = [",".join(ROW_COLUMNS)]
    for task in range(n):
        row = dict.fromkeys(ROW_COLUMNS, "")
        row.update(task=task, method="pmdp", status="solved", length=3, seconds=0.5)
        row["note"] = f"note {task}"
        lines.append(",".join(str(_cell(row[c])) for c in ROW_COLUMNS))
    return "\n".join(lines) + "\n"


def test_torn_last_line_is_dropped_only_on_request(tmp_path: Path) -> None:
    path = tmp_path / "tasks.csv"
    text = _rows_text(3)
    path.write_text(text[:-7])  # the last row cut inside its note
    with pytest.raises(InvalidArgumentError, match="torn"):
        read_rows(path)
    rows, torn = read_rows_torn(path)
    assert [r["task"] for r in rows] == [0, 1] and torn == 4
    path.write_text(text[: text.index("\n") - 3])  # even the header is torn
    assert read_rows_torn(path) == ([], 1)
    path.write_text(text)
    assert read_rows_torn(path)[1] is None and len(read_rows(path)) == 3


def test_torn_quoted_field_is_dropped(tmp_path: Path) -> None:
    path = tmp_path / "tasks.csv"
    write_rows(path, [{"task": 0, "method": "pmdp", "note": "a, b"}])
    text = path.read_text()
    path.write_text(text + '1,pmdp,steps,,,,,,,,,,,,,,"half a, no')  # open quote at the end
    rows, torn = read_rows_torn(path)
    assert [r["note"] for r in rows] == ["a, b"] and torn == 3


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda t: t.replace(",3,", ",three,", 1), "line 2: malformed value"),
        (lambda t: t.replace("note 1", '"note 1"x'), "line 3"),
        (lambda t: t.replace("\n", ",extra\n", 2).replace(",extra", "", 1), "line 2 has"),
        (lambda t: "task,method\n", "missing columns"),
        (lambda t: "", "empty"),
        (lambda t: t.replace("note 0", "nul \x00"), "line 2"),
    ],
)
def test_damaged_rows_file_is_one_clear_error(tmp_path: Path, edit, message: str) -> None:
    path = tmp_path / "tasks.csv"
    path.write_text(edit(_rows_text(2)))
    with pytest.raises(InvalidArgumentError, match=message):
        read_rows_torn(path)


def test_rows_file_not_utf8(tmp_path: Path) -> None:
    path = tmp_path / "tasks.csv"
    path.write_bytes(_rows_text(1).encode() + b"\xff\xfe\n")
    with pytest.raises(InvalidArgumentError, match="not UTF-8"):
        read_rows(path)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('{"world": "e1"', "not valid JSON"),
        ("\xff", "not valid JSON"),
        ("[" * 100_000 + "]" * 100_000, "JSON"),
        ('{"seed": ' + "9" * 5000 + "}", "not usable JSON"),
    ],
)
def test_corrupt_json_is_one_clear_error(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "run.json"
    path.write_text(text)
    with pytest.raises(InvalidArgumentError, match=message) as info:
        read_json(path, "run settings")
    assert "\n" not in str(info.value) and len(str(info.value)) < 600


def test_output_folder_refuses_a_file(tmp_path: Path) -> None:
    blocker = tmp_path / "out"
    blocker.write_text("mine")
    for path in (blocker, blocker / "sub"):
        with pytest.raises(OutputFileError, match="not a folder"):
            output_folder(path)
    assert blocker.read_text() == "mine" and len(list(tmp_path.iterdir())) == 1
    made = output_folder(tmp_path / "a" / "b")  # a run's own folder is created
    assert made.is_dir()


def test_run_lock_refuses_a_second_holder(tmp_path: Path) -> None:
    with (
        run_lock(tmp_path),
        pytest.raises(OutputFileError, match="another run holds"),
        run_lock(tmp_path),
    ):
        pass  # pragma: no cover
    with run_lock(tmp_path):  # released: free again
        pass


def test_run_benchmark_refuses_a_locked_folder(tmp_path: Path) -> None:
    from apmdp.bench import run_benchmark

    with run_lock(tmp_path), pytest.raises(OutputFileError, match="another run holds"):
        run_benchmark(worlds.get("e1"), tmp_path, n_tasks=1, progress=False, figures=False)
    assert [p.name for p in tmp_path.iterdir()] == [".apmdp-bench.lock"]


# -- error messages that echo input ----------------------------------------------------------
def test_quote_escapes_and_bounds() -> None:
    assert quote("red_room") == "'red_room'"
    nasty = "\x1b[31mred\x1b[0m\n\r\t\u202e"
    q = quote(nasty)
    assert "\x1b" not in q and "\n" not in q and "\u202e" not in q and "\\x1b[31m" in q
    long = quote("please " * 50_000)
    assert long.endswith("... (350000 characters)") and len(long) < 250
    assert quote([0, 1]) == "[0, 1]" and quote(Path("/a b")) == "'/a b'"
    assert quote(b"\xff") == repr("\\xff")


def test_one_line_caps_any_message() -> None:
    line = one_line("a\nb\x1b[2Jc" + "x" * 10_000 + "the end")
    assert "\n" not in line and "\x1b" not in line and line.endswith("the end")
    assert len(line) < 700 and "characters" in line
    assert one_line("  short  ") == "short"
