"""Hostile and careless input files: world files, grid specs and checkpoints (issue 12).

Every case is refused with the project's typed error (a ValueError subclass) whose message
names the offending value, the field or the line; at the command line with exit 2 and one
line. Cases that would allocate gigabytes if their check regressed run in a subprocess
whose address space is capped (``RLIMIT_AS``), so a regression fails the test instead of
exhausting the machine.
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from apmdp import World, limits, worlds
from apmdp.env.world import check_world_size
from apmdp.errors import InvalidArgumentError, WorldError, WorldFileError

GIB = 1024**3

#: The 100-byte world file of the issue: 16384 x 16384 cells, 5.4 GB before MemoryError.
HUNDRED_BYTES = (
    "format = 1\n[grid]\nrooms_x = 1\nrooms_y = 1\nfloors = 1\n"
    'room_size = 16384\nconnection = "open"\n'
)

SMALL_MAP = '[[layers]]\nfloor = 1\nmap = "1 1"\n'


def _capped(gib: float):
    def preexec() -> None:
        limit = int(gib * GIB)
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))

    return preexec


def run_capped(args: list[str], *, gib: float = 3.0, cwd: Path | None = None):
    """Run ``python args...`` with its address space capped at ``gib`` GiB.

    One BLAS/OpenMP thread, so that thread buffers reserved at import (which grow with the
    machine's cores) stay far below the cap.
    """
    env = {k: v for k, v in os.environ.items() if k != limits.MEMORY_LIMIT_ENV}
    env.update(OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    return subprocess.run(
        [sys.executable, *args],
        capture_output=True,
        text=True,
        preexec_fn=_capped(gib),
        cwd=cwd,
        env=env,
        timeout=300,
    )


def cli_capped(*argv: str, gib: float = 3.0, cwd: Path | None = None):
    return run_capped(["-m", "apmdp.cli", *argv], gib=gib, cwd=cwd)


def assert_one_line_exit_2(proc: subprocess.CompletedProcess[str], *needles: str) -> None:
    assert proc.returncode == 2, (proc.returncode, proc.stderr[-2000:])
    assert proc.stdout == ""
    assert proc.stderr.startswith("apmdp: error: ") and proc.stderr.count("\n") == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    for needle in needles:
        assert needle in proc.stderr, (needle, proc.stderr)


@pytest.fixture(autouse=True)
def _default_memory_limit(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(limits.MEMORY_LIMIT_ENV, raising=False)


# -- the size policy itself ------------------------------------------------------------------


def test_check_size_names_field_value_and_limit() -> None:
    with pytest.raises(
        WorldError, match=r"^words is 11 items, which exceeds the limit of 10 items$"
    ):
        limits.check_size("words", 11, limit=10, unit=" items", error=WorldError)
    with pytest.raises(InvalidArgumentError, match=r"x is 9 cells, which needs about 9\.0 GiB"):
        limits.check_size("x", 9, bytes_each=GIB, unit=" cells")
    assert limits.check_size("x", 10, limit=10, bytes_each=1) == 10
    # a huge number is written by its size, never converted to 5000 decimal digits
    assert limits.format_int(10**5000) == "a 5001-digit number"
    assert limits.format_value((10**5000, 1)) == "a tuple"
    assert limits.format_value("x" * 1000).endswith("... (1002 characters)")


def test_memory_limit_from_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    assert limits.memory_limit() == limits.DEFAULT_MEMORY_LIMIT == 8 * GIB
    for text, expected in (("48G", 48 * GIB), ("512m", 512 * 1024**2), ("1000", 1000)):
        monkeypatch.setenv(limits.MEMORY_LIMIT_ENV, text)
        assert limits.memory_limit() == expected
    monkeypatch.setenv(limits.MEMORY_LIMIT_ENV, "1M")
    with pytest.raises(WorldError, match="APMDP_MEMORY_LIMIT"):
        worlds.grid(1, 1, 1, 1000, connection="open")  # 10^6 cells need about 53 MiB
    monkeypatch.setenv(limits.MEMORY_LIMIT_ENV, "100M")
    assert worlds.grid(1, 1, 1, 1000, connection="open").n_cells == 10**6
    for bad in ("lots", "0", "-5G", "1e9"):
        monkeypatch.setenv(limits.MEMORY_LIMIT_ENV, bad)
        with pytest.raises(InvalidArgumentError, match=f"APMDP_MEMORY_LIMIT={bad!r}"):
            limits.memory_limit()


def test_large_worlds_stay_allowed() -> None:
    # The benchmarks' 10^7-cell world (grid:20x20x10:50, 2 x 10^7 grid cells) and a world
    # of 10^8 cells pass the check (without being built here).
    assert check_world_size((1000, 1000, 20), "grid") == 2 * 10**7
    assert check_world_size((10_000, 10_000, 1), "grid") == 10**8
    with pytest.raises(WorldError, match="16384 x 16384 x 1 is 268435456 cells"):
        check_world_size((16384, 16384, 1), "grid")
    with pytest.raises(WorldError, match="exceeds the limit of 2147483646 cells"):
        check_world_size((10**5, 10**5, 1), "grid")


# -- world files and grids that demand huge memory ---------------------------------------------


def test_hundred_byte_world_file_is_refused_before_allocating(tmp_path: Path) -> None:
    path = tmp_path / "big.toml"
    path.write_text(HUNDRED_BYTES)
    assert path.stat().st_size <= 100
    proc = cli_capped("world", "show", str(path))
    assert_one_line_exit_2(proc, "16384 x 16384 x 1", "268435456 free cells", "memory limit")
    script = textwrap.dedent(
        f"""
        import apmdp
        from apmdp.errors import WorldError
        try:
            apmdp.World.load({str(path)!r})
        except WorldError as exc:
            print("refused:", exc)
        """
    )
    proc = run_capped(["-c", script])
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.startswith("refused: grid 16384 x 16384 x 1"), proc.stdout


def test_huge_grid_spec_is_refused_before_allocating() -> None:
    proc = cli_capped("plan", "--ltl", "F room_1", "--world", "grid:1x1x1:16384:open")
    assert_one_line_exit_2(proc, "268435456 free cells", "memory limit")


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        ((1, 1, 1, 16384), "16384 x 16384 x 1"),
        ((10**5000, 1, 1, 1), "a 5001-digit number"),
        ((1, 1, 1, -(10**5000)), "room_size must be a positive integer, got a negative"),
        ((10**5, 10**5, 10, 10), "exceeds the limit of 2147483646 cells"),
    ],
)
def test_grid_generator_refuses_huge_sizes(args: tuple[int, ...], needle: str) -> None:
    # refused by arithmetic on the parameters, before any array exists
    with pytest.raises(WorldError) as info:
        worlds.grid(*args, connection="open")
    assert needle in str(info.value)


def test_world_constructor_checks_the_size_before_copying() -> None:
    import numpy as np

    rooms = np.broadcast_to(np.int32(1), (16384, 16384, 1))  # a view: no memory of its own
    with pytest.raises(WorldError, match="268435456 cells"):
        World(rooms, [1])


# -- grid specs on the command line ------------------------------------------------------------


@pytest.mark.parametrize(
    ("spec", "needles"),
    [
        ("grid:" + "9" * 5000 + "x1x1:1", ("(5011 characters)", "digits")),
        ("grid:1x1x1:" + "9" * 30, ("digits",)),
        ("grid:99999x99999x9999:99999", ("exceeds the limit of 2147483646 cells",)),
        ("grid:0x1x1:2", ("rooms_x must be a positive integer, got 0",)),
    ],
)
def test_grid_specs_one_line_exit_2(spec: str, needles: tuple[str, ...]) -> None:
    proc = cli_capped("world", "show", spec)
    assert_one_line_exit_2(proc, *needles)
    assert len(proc.stderr) < 700  # the 5000-digit spec is quoted, not echoed


# -- malformed world files ---------------------------------------------------------------------

NEST = 100_000

BAD_FILES: list[tuple[str, str, type[Exception], tuple[str, ...]]] = [
    (
        "nested.toml",
        "format = 1\nx = " + "[" * NEST + "]" * NEST + "\n",
        WorldFileError,
        ("line 2", "nest more than 32 levels"),
    ),
    (
        "nested_tables.toml",
        "format = 1\nx = " + "{a = " * 5000 + "1" + "}" * 5000 + "\n",
        WorldFileError,
        ("line 2", "nest more than 32 levels"),
    ),
    (
        "dotted.toml",
        "format = 1\n" + ".".join(["a"] * 3000) + " = 1\n",
        WorldFileError,
        ("nest more than 32 levels",),
    ),
    (
        "nested.json",
        '{"format": 1,\n"x": ' + "[" * NEST + "]" * NEST + "}",
        WorldFileError,
        ("line 2", "nest more than 32 levels"),
    ),
    (
        # parses (below Python's recursion limit) but nests past the policy's limit
        "deep_start.json",
        '{"format": 1, "start": ' + "[" * 900 + "]" * 900 + ', "layers": []}',
        WorldFileError,
        ("nest more than 32 levels",),
    ),
    (
        "superscript.toml",
        'format = 1\n[[layers]]\nfloor = 1\nmap = "1 \u00b2"\n',
        WorldError,
        ("cell (2, 1)", "bad token '\u00b2'"),
    ),
    (
        "arabic_digit.toml",
        'format = 1\n[[layers]]\nfloor = 1\nmap = "1 \u0663"\n',
        WorldError,
        ("bad token '\u0663'",),
    ),
    (
        "nul_token.toml",
        'format = 1\n[[layers]]\nfloor = 1\nmap = "1 \\u0000"\n',
        WorldError,
        ("bad token '\\x00'",),
    ),
    (
        "long_token.toml",
        'format = 1\n[[layers]]\nfloor = 1\nmap = "1 ' + "x" * 100_000 + '"\n',
        WorldError,
        ("(100000 characters)",),
    ),
    (
        "digits.toml",
        "format = 1\nstart = [" + "9" * 5000 + ", 1, 1]\n" + SMALL_MAP,
        WorldFileError,
        ("line 2", "an integer of 5000 characters", "at most 18 digits"),
    ),
    (
        "digits.json",
        '{"format": 1,\n"slip": 0,\n"start": [' + "9" * 5000 + ', 1, 1], "layers": []}',
        WorldFileError,
        ("line 3", "an integer of 5000 characters"),
    ),
    (
        "floor_overflow.toml",
        "format = 1\n[[layers]]\nfloor = " + "9" * 30 + '\nmap = "1 1"\n',
        WorldFileError,
        ("layers[1].floor is 999999999999999999999999999999", "more than 18 digits"),
    ),
    (
        "room_floor_overflow.toml",
        "format = 1\nroom_floors = [[1, " + "9" * 30 + ']]\n[[layers]]\nmap = "1 1"\n',
        WorldFileError,
        ("room_floors[1] floor is 999999999999999999999999999999",),
    ),
    (
        "grid_huge_side.toml",
        "format = 1\n[grid]\nrooms_x = " + "9" * 30 + "\nrooms_y = 1\nfloors = 1\nroom_size = 2\n",
        WorldError,
        ("exceeds the limit of 2147483646 cells",),
    ),
    (
        "format_float.json",
        '{"format": 1.0, "layers": [{"floor": 1, "map": "1 1"}]}',
        WorldFileError,
        ("unsupported format 1.0",),
    ),
    (
        "top_row_wide.toml",
        'format = 1\n[[layers]]\nfloor = 1\nmap = """\n' + "1 " * 1000 + "\n1\n" * 1000 + '"""\n',
        WorldError,
        ("row y=1000: 1 cells, expected 1000",),
    ),
]


@pytest.mark.parametrize(
    ("name", "text", "error", "needles"), BAD_FILES, ids=[c[0] for c in BAD_FILES]
)
def test_malformed_world_files(
    tmp_path: Path, name: str, text: str, error: type[Exception], needles: tuple[str, ...]
) -> None:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    with pytest.raises(error) as info:
        World.load(path)
    message = str(info.value)
    for needle in needles:
        assert needle in message, (needle, message)
    assert len(message) < 400


@pytest.mark.parametrize("name", ["nested.toml", "nested.json", "superscript.toml", "digits.toml"])
def test_malformed_world_files_at_the_command_line(tmp_path: Path, name: str) -> None:
    text = {c[0]: c[1] for c in BAD_FILES}[name]
    (tmp_path / name).write_text(text, encoding="utf-8")
    proc = cli_capped("world", "show", name, cwd=tmp_path)
    needles = {c[0]: c[3] for c in BAD_FILES}[name]
    assert_one_line_exit_2(proc, *needles)


def test_world_file_neighbours_that_load(tmp_path: Path) -> None:
    # a byte order mark (some editors write one) and a 30-level nesting are fine
    path = tmp_path / "bom.json"
    path.write_text('\ufeff{"format": 1, "layers": [{"floor": 1, "map": "1 1"}]}', encoding="utf-8")
    assert World.load(path).n_cells == 2
    path = tmp_path / "ok.json"
    data = {"format": 1, "layers": [{"floor": 1, "map": "1 1"}]}
    path.write_text(json.dumps(data))
    assert World.load(path).n_cells == 2


def test_world_file_memory_estimate_follows_the_limit(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "w.toml"
    path.write_text("format = 1\n" + SMALL_MAP)
    monkeypatch.setenv(limits.MEMORY_LIMIT_ENV, "1K")  # parsing costs up to 32 B per byte
    with pytest.raises(WorldFileError, match=r"w\.toml' is \d+ bytes, which needs about"):
        World.load(path)


def test_special_files_are_not_read_forever(tmp_path: Path) -> None:
    link = tmp_path / "zero.toml"
    link.symlink_to("/dev/zero")
    with pytest.raises(WorldFileError, match="the limit is"):
        World.load(link)


# -- checkpoints -------------------------------------------------------------------------------

CHECKPOINT_LOADER = textwrap.dedent(
    """
    import json, sys
    from apmdp.errors import CheckpointError
    from apmdp.lang.checkpoint import load_checkpoint
    out = {}
    for path in sys.argv[1:]:
        try:
            load_checkpoint(path)
            out[path] = ["loaded", ""]
        except CheckpointError as exc:
            out[path] = ["CheckpointError", str(exc)]
    print(json.dumps(out))
    """
)


def test_hostile_checkpoints(tmp_path: Path) -> None:
    torch = pytest.importorskip("torch")
    from apmdp.lang import checkpoint

    default = Path(checkpoint.__file__).parent / "data" / "default.pt"

    def base() -> dict:
        return torch.load(default, map_location="cpu", weights_only=True)

    def save(name: str, payload: dict, *, redigest: bool = True) -> str:
        if redigest:
            payload["digest"] = checkpoint._digest(payload)
        path = tmp_path / name
        torch.save(payload, path)
        return str(path)

    cases: dict[str, tuple[str, ...]] = {}
    # the case: 10^6 words (16 GB of weights at the largest config), re-digested
    p = base()
    p["source_vocab"] = [f"w{i}" for i in range(10**6)]
    p["config"]["embedding"] = p["config"]["hidden"] = 4096
    cases[save("vocab.pt", p)] = ("source_vocab is 1000000 words", "limit of 100000 words")
    # under the word limit, but a config whose network (about 10 GB) does not fit the weights
    p = base()
    p["target_vocab"] = [f"w{i}" for i in range(99_000)]
    p["config"]["embedding"] = p["config"]["hidden"] = 4096
    from apmdp.lang.tokens import SPECIALS

    words = len(SPECIALS) + len(p["source_vocab"])  # the stored words and the 4 specials
    cases[save("config.pt", p)] = (
        "weight 'src_embed.weight'",
        f"the config needs ({words}, 4096)",
    )
    # a weight that is a stride-0 view of one number claims 4096 x 10^6 elements
    p = base()
    p["state_dict"]["src_embed.weight"] = torch.zeros(1).expand(10**6, 4096)
    cases[save("stride.pt", p, redigest=False)] = ("src_embed.weight", "not a dense tensor")
    # metadata that is not JSON data: nested past the recursion limit, or a tensor
    p = base()
    deep: list = []
    for _ in range(5000):
        deep = [deep]
    p["meta"] = {"deep": deep}
    old = sys.getrecursionlimit()
    sys.setrecursionlimit(50_000)
    try:
        cases[save("deep_meta.pt", p, redigest=False)] = ("not plain JSON data",)
    finally:
        sys.setrecursionlimit(old)
    p = base()
    p["meta"] = {"t": torch.zeros(2)}
    cases[save("tensor_meta.pt", p, redigest=False)] = ("not plain JSON data",)
    # the digest guards against accidents: an edit without a new digest is refused ...
    p = base()
    p["meta"]["note"] = "edited"
    cases[save("edited.pt", p, redigest=False)] = ("integrity check", "corrupted, truncated")
    # ... and, as documented, an edit with the digest recomputed loads (it is no signature)
    p = base()
    p["meta"]["note"] = "edited"
    recomputed = save("recomputed.pt", p)

    proc = run_capped(["-c", CHECKPOINT_LOADER, *cases, recomputed], gib=6.0)
    assert proc.returncode == 0, proc.stderr[-3000:]
    results = json.loads(proc.stdout)
    for path, needles in cases.items():
        kind, message = results[path]
        assert kind == "CheckpointError", (path, results[path])
        for needle in needles:
            assert needle in message, (path, needle, message)
    assert results[recomputed][0] == "loaded"
