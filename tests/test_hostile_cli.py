"""The `apmdp` command against hostile and careless use: one line, the right status.

Every error of apmdp's hierarchy and every OS error is one line ``apmdp: error: ...`` on
stderr with status 2 (1 stays for "no plan"); Ctrl-C is status 130 without a traceback;
usage errors are one line; echoed input is escaped and bounded; a picture that cannot be
written loses nothing that was printed; ``bench --resume`` survives torn and corrupt files
and refuses a folder another run holds. Each case runs the real command in a subprocess
and checks that nothing on disk changed that should not have.

Interrupt tests do not race the clock: the signal is sent only once the child is known
to be blocked (it said so on a pipe, or it opened a FIFO that the test holds).
"""

from __future__ import annotations

import contextlib
import csv
import json
import os
import shutil
import signal
import stat
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any

import pytest

from apmdp import worlds
from apmdp.bench import run_benchmark
from apmdp.bench.files import read_rows, run_lock

DEV_FULL = Path("/dev/full")
HAVE_DEV_FULL = DEV_FULL.exists() and stat.S_ISCHR(os.stat(DEV_FULL).st_mode)
LTL = ["--ltl", "F red_room"]
#: A hang guard only: every case ends in seconds; no result depends on it.
GUARD_S = 600


def apmdp(*args: str, stdout: Any = subprocess.PIPE) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "apmdp.cli", *args],
        stdin=subprocess.DEVNULL,
        stdout=stdout,
        stderr=subprocess.PIPE,
        text=True,
        timeout=GUARD_S,
    )


def error_line(err: str, *needles: str) -> str:
    """The one line of stderr: ``apmdp: error: ...``, escaped, bounded, no traceback."""
    assert "Traceback" not in err, err
    lines = err.splitlines()
    assert len(lines) == 1, err
    line = lines[0]
    assert line.startswith("apmdp: error: "), line
    assert "\x1b" not in line and len(line) < 800, line
    for needle in needles:
        assert needle in line, (needle, line)
    return line


def snapshot(folder: Path) -> dict[str, tuple[str, int, bytes | str | None]]:
    """Every entry under ``folder``: its kind, its mode and its content (or link target)."""
    out: dict[str, tuple[str, int, bytes | str | None]] = {}
    for p in sorted(folder.rglob("*")):
        st = os.lstat(p)
        key = str(p.relative_to(folder))
        if stat.S_ISLNK(st.st_mode):
            out[key] = ("link", 0, os.readlink(p))
        elif stat.S_ISREG(st.st_mode):
            out[key] = ("file", st.st_mode, p.read_bytes())
        else:
            out[key] = ("other", st.st_mode, None)
    return out


def _default_sigint() -> None:  # the child must not inherit an ignored SIGINT (nohup, &)
    signal.signal(signal.SIGINT, signal.SIG_DFL)


# -- standard output on a full device --------------------------------------------------------
@pytest.mark.skipif(not HAVE_DEV_FULL, reason="no /dev/full")
@pytest.mark.parametrize(
    "argv",
    [
        ["plan", *LTL],
        ["plan", *LTL, "--json"],
        ["world", "show", "e1"],
        ["world", "show", "e2", "--json"],  # more than a pipe buffer: fails inside print
        ["automaton", "F red_room"],
    ],
)
def test_stdout_on_dev_full_is_one_line(argv: list[str]) -> None:
    with DEV_FULL.open("w") as full:
        proc = apmdp(*argv, stdout=full)
    assert proc.returncode == 2
    error_line(proc.stderr, "cannot write to standard output", "No space left on device")
    assert stat.S_ISCHR(os.stat(DEV_FULL).st_mode)


# -- pictures: special files are never replaced, the plan is kept ---------------------------
def test_picture_to_a_fifo_keeps_the_plan(tmp_path: Path) -> None:
    fifo = tmp_path / "plan.html"
    os.mkfifo(fifo)
    proc = apmdp("plan", *LTL, "--html", str(fifo))
    assert proc.returncode == 2
    assert proc.stdout.startswith("formula     F red_room") and "check       passed" in proc.stdout
    error_line(proc.stderr, f"cannot write {str(fifo)!r}", "FIFO")
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode) and [p.name for p in tmp_path.iterdir()] == [
        "plan.html"
    ]


def test_picture_failure_keeps_the_json(tmp_path: Path) -> None:
    fifo = tmp_path / "plan.html"
    os.mkfifo(fifo)
    proc = apmdp("plan", *LTL, "--json", "--html", str(fifo))
    assert proc.returncode == 2
    doc = json.loads(proc.stdout)
    assert doc["status"] == "solved" and doc["formula"] == "F red_room"
    error_line(proc.stderr, "FIFO")


def test_picture_into_a_directory_or_missing_folder(tmp_path: Path) -> None:
    folder = tmp_path / "plan.html"
    folder.mkdir()
    (folder / "keep").write_text("keep")
    before = snapshot(tmp_path)
    proc = apmdp("plan", *LTL, "--html", str(folder))
    assert proc.returncode == 2 and "plan        " in proc.stdout
    error_line(proc.stderr, "directory")
    missing = tmp_path / "no" / "such" / "plan.html"
    proc = apmdp("plan", *LTL, "--html", str(missing))
    assert proc.returncode == 2 and "plan        " in proc.stdout
    error_line(proc.stderr, f"the folder {str(missing.parent)!r} does not exist")
    assert snapshot(tmp_path) == before  # nothing replaced, no folder created


def test_picture_through_a_symlink_writes_its_target(tmp_path: Path) -> None:
    target = tmp_path / "real.html"
    target.write_text("old")
    target.chmod(0o640)
    link = tmp_path / "plan.html"
    link.symlink_to("real.html")
    proc = apmdp("plan", *LTL, "--html", str(link))
    assert proc.returncode == 0, proc.stderr
    assert link.is_symlink() and os.readlink(link) == "real.html"
    assert "<canvas" in target.read_text() and stat.S_IMODE(target.stat().st_mode) == 0o640
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plan.html", "real.html"]


@pytest.mark.skipif(not HAVE_DEV_FULL, reason="no /dev/full")
@pytest.mark.skipif(os.geteuid() != 0, reason="only root could replace /dev/full")
def test_png_to_dev_full_stays_a_device() -> None:
    pytest.importorskip("matplotlib")
    before = os.stat(DEV_FULL)
    proc = apmdp("plan", *LTL, "--png", str(DEV_FULL))
    assert proc.returncode == 2 and "formula     F red_room" in proc.stdout
    error_line(proc.stderr, "cannot write '/dev/full'", "No space left on device")
    after = os.stat(DEV_FULL)
    assert stat.S_ISCHR(after.st_mode) and after.st_rdev == before.st_rdev


def test_failed_picture_of_a_task_without_plan(tmp_path: Path) -> None:
    fifo = tmp_path / "plan.html"
    os.mkfifo(fifo)
    proc = apmdp("plan", "--ltl", "G F red_room", "--html", str(fifo))
    assert proc.returncode == 2 and "unsupported" in proc.stdout
    lines = proc.stderr.splitlines()
    assert len(lines) == 2 and "Traceback" not in proc.stderr
    assert lines[0].startswith("apmdp: error: ") and "FIFO" in lines[0]
    assert lines[1].startswith("apmdp: unsupported: ")


@pytest.mark.parametrize(
    ("argv", "printed"),
    [
        (["world", "show", "e1", "--html"], "world e1: 6x4x6 grid"),
        (["automaton", "F red_room", "--dot"], "formula   F red_room"),
        (["fly", *LTL, "--html"], "outcome   done"),
    ],
)
def test_other_commands_keep_their_output(tmp_path: Path, argv: list[str], printed: str) -> None:
    fifo = tmp_path / "out.file"
    os.mkfifo(fifo)
    proc = apmdp(*argv, str(fifo))
    assert proc.returncode == 2 and printed in proc.stdout
    error_line(proc.stderr, "FIFO")
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode) and len(list(tmp_path.iterdir())) == 1


# -- usage errors and echoed input -----------------------------------------------------------
@pytest.mark.parametrize(
    ("argv", "needles"),
    [
        (["plan", *LTL, "--method", "nope"], ["invalid choice: 'nope'", "'apmdp plan --help'"]),
        ([], ["required"]),
        (["frobnicate"], ["invalid choice"]),
        (["plan", *LTL, "--bogus"], ["unrecognized arguments: --bogus"]),
        (["bench", "--tasks", "0"], ["not a positive integer", "'apmdp bench --help'"]),
        (["bench", "--tasks", "\x1b[31mred"], ["'\\x1b[31mred'"]),
        (["world", "show"], ["required: world"]),
        (["lang", "train", "--out", "x.pt"], ["one of the arguments"]),
    ],
)
def test_usage_error_is_one_line(argv: list[str], needles: list[str]) -> None:
    proc = apmdp(*argv)
    assert proc.returncode == 2 and proc.stdout == ""
    error_line(proc.stderr, *needles)


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["plan", "--ltl", "F " + "a" * 50_000], "unknown proposition"),
        (["plan", *LTL, "--world", "\x1b[2J\x1b[31m" + "w" * 100_000], "\\x1b[2J"),
        (["plan", *LTL, "--start", "1,\x1b[31m2,3\n"], "'1,\\x1b[31m2,3\\n'"),
        (["plan", "--ltl", "F red_room\x1b]0;pwned\x07"], "\\x1b"),
        (["plan", *LTL, "--world", "grid:" + "9" * 5000 + "x1x1:1"], "too large a number"),
        (["world", "show", "grid:1x1x1:" + "9" * 5000], "too large a number"),
        (["bench", "--world", "e1", "--reference", "nowhere.csv", "--rows", "\x1b" * 5000], ""),
    ],
)
def test_echoed_input_is_escaped_and_bounded(argv: list[str], needle: str) -> None:
    proc = apmdp(*argv)
    assert proc.returncode == 2 and proc.stdout == ""
    error_line(proc.stderr, needle)


# -- bench: torn and corrupt files, a file as --out, a held lock -----------------------------
BENCH = ["--world", "e1", "--tasks", "2", "--seed", "3", "--methods", "apmdp,pmdp"]


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("bench") / "run"
    run_benchmark(
        worlds.get("e1"),
        out,
        n_tasks=2,
        seed=3,
        methods=("apmdp", "pmdp"),
        world_spec="e1",
        progress=False,
        figures=False,
    )
    return out


@pytest.fixture
def run_copy(finished_run: Path, tmp_path: Path) -> Path:
    out = tmp_path / "run"
    shutil.copytree(finished_run, out, symlinks=True)
    return out


def bench(out: Path, *extra: str) -> subprocess.CompletedProcess[str]:
    return apmdp("bench", *BENCH, "--no-figures", "--quiet", "--out", str(out), *extra)


def test_bench_out_is_a_file(tmp_path: Path) -> None:
    out = tmp_path / "results"
    out.write_text("my notes")
    before = snapshot(tmp_path)
    for target in (out, out / "sub"):
        proc = bench(target)
        assert proc.returncode == 2
        error_line(proc.stderr, "not a folder")
    assert snapshot(tmp_path) == before


def test_bench_resume_with_a_torn_last_line_redoes_that_task(run_copy: Path) -> None:
    csv_path = run_copy / "tasks.csv"
    before = read_rows(csv_path)
    text = csv_path.read_text()
    csv_path.write_text(text[: len(text) - 15])  # the last row, cut in its middle
    proc = bench(run_copy, "--resume")
    assert proc.returncode == 0, proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and "torn" in lines[0] and "line 5" in lines[0], proc.stderr
    after = read_rows(csv_path)
    assert [(r["task"], r["method"]) for r in after] == [(r["task"], r["method"]) for r in before]
    assert after[:2] == before[:2]  # task 0 was kept, not run again
    with csv_path.open(newline="") as fh:
        assert len(list(csv.DictReader(fh))) == 4


@pytest.mark.parametrize(
    ("damage", "needle"),
    [
        (lambda out: (out / "run.json").write_text('{"world": "e1", "n_tasks'), "not valid JSON"),
        (lambda out: (out / "run.json").write_text("[1, 2]"), "holds a list"),
        (lambda out: (out / "run.json").write_bytes(b"\xff\xfe{}"), "not UTF-8"),
        (lambda out: (out / "run.json").write_text("[" * 50_000), "JSON"),
        (
            lambda out: (out / "tasks.csv").write_text(
                (out / "tasks.csv").read_text().replace(",solved,", ",solved,x", 1)
            ),
            "line 2",
        ),
        (lambda out: (out / "tasks.csv").write_text("task,method\n0,pmdp\n"), "missing columns"),
    ],
)
def test_bench_resume_with_corrupt_files_is_one_line(run_copy: Path, damage, needle: str) -> None:
    damage(run_copy)
    before = snapshot(run_copy)
    proc = bench(run_copy, "--resume")
    assert proc.returncode == 2
    error_line(proc.stderr, needle)
    assert snapshot(run_copy) == before


def test_bench_without_resume_refuses_a_finished_run(run_copy: Path) -> None:
    before = snapshot(run_copy)
    proc = bench(run_copy)
    assert proc.returncode == 2
    error_line(proc.stderr, "already holds a run", "--resume")
    assert snapshot(run_copy) == before


def test_bench_resume_refuses_a_folder_another_run_holds(run_copy: Path) -> None:
    before = snapshot(run_copy)
    with run_lock(run_copy):  # as a running `apmdp bench --resume` holds it
        proc = bench(run_copy, "--resume")
    assert proc.returncode == 2
    error_line(proc.stderr, "another run holds", str(run_copy))
    assert snapshot(run_copy) == before
    proc = bench(run_copy, "--resume")  # released: the resume runs (nothing left to do)
    assert proc.returncode == 0, proc.stderr


# -- Ctrl-C ---------------------------------------------------------------------------------
BLOCKING_PLAN = r"""
import signal, sys
signal.signal(signal.SIGINT, signal.default_int_handler)
import apmdp.cli_plan as cli_plan
from apmdp.cli import main

real = cli_plan.resolve_world

def blocking(spec):
    print("waiting", file=sys.stderr, flush=True)
    sys.stdin.readline()  # the test never writes: this blocks until the signal
    return real(spec)

cli_plan.resolve_world = blocking
raise SystemExit(main(["plan", "--ltl", "F red_room"]))
"""


def test_ctrl_c_in_plan_is_quiet_130() -> None:
    proc = subprocess.Popen(
        [sys.executable, "-c", BLOCKING_PLAN],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert proc.stderr is not None and proc.stdout is not None
    first = proc.stderr.readline()
    assert first == "waiting\n", first + proc.stderr.read()
    proc.send_signal(signal.SIGINT)  # the child is in main(), blocked on its stdin
    err = proc.stderr.read()
    out = proc.stdout.read()
    assert proc.wait(timeout=GUARD_S) == 130
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert len(err.splitlines()) <= 1 and len(err) < 100, err
    assert out == ""
    assert proc.stdin is not None
    proc.stdin.close()


def _open_when_read(fifo: Path, proc: subprocess.Popen[str]) -> tuple[int, dict[str, int]]:
    """Open ``fifo`` for writing once the child opened it for reading (or it exited).

    A blocking open for writing returns when a reader has the FIFO open; if the child
    exits without opening it, a watcher opens it for reading itself, so this never hangs.
    """
    fds: dict[str, int] = {}

    def watch() -> None:
        proc.wait()
        with contextlib.suppress(OSError):
            fds["watcher"] = os.open(fifo, os.O_RDONLY | os.O_NONBLOCK)

    watcher = threading.Thread(target=watch, daemon=True)
    watcher.start()
    fd = os.open(fifo, os.O_WRONLY)
    return fd, fds


def test_ctrl_c_in_bench_is_quiet_130(tmp_path: Path) -> None:
    out = tmp_path / "run"
    out.mkdir()
    fifo = out / "run.json"
    os.mkfifo(fifo)  # the resumed run blocks reading its settings, inside the command
    proc = subprocess.Popen(
        [
            *(sys.executable, "-m", "apmdp.cli", "bench", "--world", "e1", "--tasks", "1"),
            *("--methods", "pmdp", "--no-figures", "--quiet", "--resume", "--out", str(out)),
        ],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_default_sigint,
    )
    fd, fds = _open_when_read(fifo, proc)
    try:
        assert proc.poll() is None, proc.communicate()
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=GUARD_S)
    finally:
        os.close(fd)
    assert proc.returncode == 130
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert len(err.splitlines()) == 1 and "interrupted" in err, err
    assert sorted(p.name for p in out.iterdir()) == [".apmdp-bench.lock", "run.json"]
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    for extra in fds.values():
        os.close(extra)
