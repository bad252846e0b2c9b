"""World files: TOML (``.toml``) or JSON (``.json``), read and written.

The same structure in both syntaxes (see the README's "World files" section)::

    format = 1                    # required
    name = "two_rooms"            # optional, default: the file's stem
    start = [1, 1, 1]             # optional, default [1, 1, 1]
    slip = 0.0                    # optional, default 0

    [[layers]]                    # one per z-layer, from z = 1 up
    floor = 1                     # the floor of the layer's free cells
    map = \"\"\"
    1 1 # 2 2
    1 1 1 2 2
    \"\"\"                          # top line = highest y; room numbers, # = wall

    [[places]]                    # named places: any of rooms, floors, cells
    name = "red_room"
    rooms = [1]

Instead of ``[[layers]]`` a world may be given by generator parameters, a ``[grid]`` table
with the arguments of :func:`apmdp.env.grid.grid` (``rooms_x``, ``rooms_y``, ``floors``,
``room_size``, ``connection``, ``shaft``, ``internal_walls``). When the rooms of a layer lie
on different floors, a top-level ``room_floors = [[room, floor], ...]`` replaces the
layers' ``floor`` keys.

Files are parsed as data (no code) under the size policy of :mod:`apmdp.limits`: at most
:data:`MAX_FILE_BYTES`, nested at most :data:`~apmdp.limits.NESTING_DEPTH` levels,
integers of at most :data:`~apmdp.limits.INT_DIGITS` digits, and a world whose size is
checked before it is built. Anything else is a :class:`~apmdp.errors.WorldFileError` (or
another :class:`~apmdp.errors.WorldError`) naming the key, the layer or the line.
"""

from __future__ import annotations

import json
import os
import re
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from apmdp import limits
from apmdp._messages import quote
from apmdp.env.grid import grid
from apmdp.env.maps import format_layer, parse_layer
from apmdp.env.world import World
from apmdp.errors import DuplicateNameError, WorldError, WorldFileError

__all__ = ["FORMAT_VERSION", "MAX_FILE_BYTES", "load_world", "save_world", "world_from_dict"]

FORMAT_VERSION = 1
#: World files larger than this are refused (:data:`apmdp.limits.WORLD_FILE_BYTES`).
MAX_FILE_BYTES = limits.WORLD_FILE_BYTES
#: Integers in a world file are below this in magnitude (INT_DIGITS digits).
_INT_BOUND = 10**limits.INT_DIGITS
#: Python refuses to convert integers longer than this from text (sys.int_info).
_PY_INT_DIGITS = 4300

_TOP_KEYS = {"format", "name", "start", "slip", "layers", "grid", "places", "room_floors"}
_GRID_KEYS = {
    "rooms_x",
    "rooms_y",
    "floors",
    "room_size",
    "connection",
    "shaft",
    "internal_walls",
}


def _suffix(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix not in (".toml", ".json"):
        raise WorldFileError(
            f"world file {str(path)!r}: unknown extension {suffix!r}; use .toml or .json"
        )
    return suffix


def _keys(table: Mapping[str, Any], allowed: set[str], where: str) -> None:
    extra = sorted(set(table) - allowed)
    if extra:
        known = ", ".join(sorted(allowed))
        raise WorldFileError(f"{where}: unknown key {extra[0]!r}; known: {known}")


def _int(value: object, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise WorldFileError(f"{where} must be an integer, got {value!r}")
    if not -_INT_BOUND < value < _INT_BOUND:
        raise WorldFileError(
            f"{where} is {limits.format_int(value)}: more than {limits.INT_DIGITS} digits"
        )
    return value


def _list(value: object, where: str) -> list[Any]:
    if not isinstance(value, list):
        raise WorldFileError(f"{where} must be a list, got {value!r}")
    return value


def world_from_dict(data: Mapping[str, Any], *, default_name: str = "world") -> World:
    """Build a world from a parsed world file.

    Args:
        data: The file's top-level table.
        default_name: The name when the file gives none.

    Returns:
        The world.

    Raises:
        WorldFileError: Structure errors (unknown keys, wrong types, missing parts).
        WorldError: Any error of :class:`World` (bad places, start in a wall, ...).
    """
    if not isinstance(data, Mapping):
        raise WorldFileError("a world file must hold a table (mapping) at the top level")
    _keys(data, _TOP_KEYS, "world file")
    if "format" not in data:
        raise WorldFileError("world file: missing key 'format' (use format = 1)")
    if type(data["format"]) is not int or data["format"] != FORMAT_VERSION:
        raise WorldFileError(
            f"world file: unsupported format {data['format']!r}; this reads {FORMAT_VERSION}"
        )
    name = data.get("name", default_name)
    if not isinstance(name, str) or not name:
        raise WorldFileError(f"name must be a non-empty string, got {name!r}")
    start = _list(data.get("start", [1, 1, 1]), "start")
    if len(start) != 3:
        raise WorldFileError(f"start must be [x, y, z], got {start!r}")
    start_cell = tuple(_int(v, "start") for v in start)
    slip = data.get("slip", 0.0)
    if isinstance(slip, bool) or not isinstance(slip, (int, float)):
        raise WorldFileError(f"slip must be a number, got {slip!r}")

    places: dict[str, Any] = {}
    for k, entry in enumerate(_list(data.get("places", []), "places"), start=1):
        if not isinstance(entry, Mapping):
            raise WorldFileError(f"places[{k}] must be a table, got {entry!r}")
        _keys(entry, {"name", "rooms", "floors", "cells"}, f"places[{k}]")
        pname = entry.get("name")
        if not isinstance(pname, str):
            raise WorldFileError(f"places[{k}] needs a name (a string), got {pname!r}")
        if pname in places:
            raise DuplicateNameError(f"place name {pname!r} is given twice")
        places[pname] = {key: entry[key] for key in ("rooms", "floors", "cells") if key in entry}

    has_layers, has_grid = "layers" in data, "grid" in data
    if has_layers == has_grid:
        raise WorldFileError("a world file needs exactly one of [[layers]] and [grid]")
    if has_grid:
        params = data["grid"]
        if not isinstance(params, Mapping):
            raise WorldFileError(f"grid must be a table, got {params!r}")
        _keys(params, _GRID_KEYS, "grid")
        missing = [k for k in ("rooms_x", "rooms_y", "floors", "room_size") if k not in params]
        if missing:
            raise WorldFileError(f"grid: missing key {missing[0]!r}")
        if "room_floors" in data:
            raise WorldFileError("room_floors cannot be combined with [grid]")
        kwargs = {k: params[k] for k in ("connection", "shaft", "internal_walls") if k in params}
        return grid(
            params["rooms_x"],
            params["rooms_y"],
            params["floors"],
            params["room_size"],
            start=start_cell,
            slip=slip,
            places=places,
            name=name,
            **kwargs,
        )

    layers = _list(data["layers"], "layers")
    if not layers:
        raise WorldFileError("layers must not be empty")
    maps, layer_floor = [], []
    for z, entry in enumerate(layers, start=1):
        if not isinstance(entry, Mapping):
            raise WorldFileError(f"layers[{z}] must be a table, got {entry!r}")
        _keys(entry, {"floor", "map"}, f"layers[{z}]")
        if "map" not in entry:
            raise WorldFileError(f"layers[{z}]: missing key 'map'")
        maps.append(parse_layer(entry["map"], z))
        if "room_floors" in data:
            if "floor" in entry:
                raise WorldFileError(f"layers[{z}]: give either room_floors or the layers' floor")
        elif "floor" not in entry:
            raise WorldFileError(f"layers[{z}]: missing key 'floor'")
        else:
            layer_floor.append(_int(entry["floor"], f"layers[{z}].floor"))
    for z, m in enumerate(maps, start=1):
        if m.shape != maps[0].shape:
            raise WorldFileError(
                f"layer z={z} is {m.shape[1]}x{m.shape[0]} cells, layer z=1 is "
                f"{maps[0].shape[1]}x{maps[0].shape[0]}"
            )
    room_zyx = np.ascontiguousarray(np.stack(maps), dtype=np.int32)
    if "room_floors" in data:
        floor_zyx = _floors_from_rooms(room_zyx, _list(data["room_floors"], "room_floors"))
        return World(
            room_zyx.transpose(2, 1, 0),
            floor_zyx.transpose(2, 1, 0),
            start=start_cell,
            slip=slip,
            places=places,
            name=name,
        )
    return World._from_zyx(
        room_zyx,
        np.asarray(layer_floor, dtype=np.int64),
        start=start_cell,
        slip=slip,
        places=places,
        name=name,
        check_reachable=True,
    )


def _floors_from_rooms(room_zyx: np.ndarray, pairs: list[Any]) -> np.ndarray:
    top = int(room_zyx.max())
    table = np.zeros(top + 1, dtype=np.int64)
    seen: set[int] = set()
    for k, pair in enumerate(pairs, start=1):
        if not isinstance(pair, list) or len(pair) != 2:
            raise WorldFileError(f"room_floors[{k}] must be [room, floor], got {pair!r}")
        room = _int(pair[0], f"room_floors[{k}] room")
        floor = _int(pair[1], f"room_floors[{k}] floor")
        if room in seen:
            raise DuplicateNameError(f"room_floors: room {room} is given twice")
        seen.add(room)
        if not 1 <= room <= top or not np.any(room_zyx == room):
            raise WorldFileError(f"room_floors: room {room} is not on any map")
        table[room] = floor
    present = np.unique(room_zyx[room_zyx > 0])
    lacking = [int(r) for r in present if int(r) not in seen]
    if lacking:
        raise WorldFileError(f"room_floors: room {lacking[0]} has no floor")
    return table[room_zyx]


def load_world(path: str | os.PathLike[str]) -> World:
    """Read a world file.

    Args:
        path: A ``.toml`` or ``.json`` file.

    Returns:
        The world (its name defaults to the file's stem).

    Raises:
        WorldFileError: Unreadable, too large, not valid TOML/JSON, or malformed.
        WorldError: Any error of :class:`World`.
    """
    from apmdp._fileio import read_bytes_limited

    p = Path(path)
    suffix = _suffix(p)
    raw = read_bytes_limited(p, MAX_FILE_BYTES, what="world file", error=WorldFileError)
    where = f"world file {quote(p)}"
    limits.check_size(
        where,
        len(raw),
        bytes_each=limits.WORLD_FILE_BYTES_EACH,
        unit=" bytes",
        error=WorldFileError,
    )
    try:
        text = raw.decode("utf-8-sig")  # a byte order mark (some editors write one) is skipped
    except UnicodeDecodeError as exc:
        raise WorldFileError(f"{where} is not UTF-8: {exc}") from None
    del raw
    try:
        if suffix == ".toml":
            data: Any = tomllib.loads(text)
        else:
            data = json.loads(text, object_pairs_hook=_no_duplicate_keys)
    except WorldFileError:
        raise
    except RecursionError:
        raise WorldFileError(f"{where}: {_too_deep(text)}") from None
    except ValueError as exc:  # TOMLDecodeError and JSONDecodeError are ValueErrors
        long_int = re.search(rf"[0-9_]{{{_PY_INT_DIGITS + 1},}}", text)
        if long_int is not None and not isinstance(
            exc, (tomllib.TOMLDecodeError, json.JSONDecodeError)
        ):
            line = text.count("\n", 0, long_int.start()) + 1
            raise WorldFileError(
                f"{where}, line {line}: an integer of {long_int.end() - long_int.start()} "
                f"characters; integers have at most {limits.INT_DIGITS} digits"
            ) from None
        raise WorldFileError(f"{where}: {exc}") from None
    depth = _depth(data)
    if depth > limits.NESTING_DEPTH:
        raise WorldFileError(f"{where}: {_too_deep(text)}")
    return world_from_dict(data, default_name=p.stem)


def _depth(data: Any) -> int:
    """How deep tables and arrays nest in parsed data (iteratively: no recursion)."""
    deepest = 0
    stack: list[tuple[Any, int]] = [(data, 1)]
    while stack:
        value, depth = stack.pop()
        if depth > deepest:
            deepest = depth
            if deepest > limits.NESTING_DEPTH:
                break
        children = value.values() if isinstance(value, dict) else value
        stack.extend((v, depth + 1) for v in children if isinstance(v, (dict, list)))
    return deepest


def _too_deep(text: str) -> str:
    """The message for a file nested too deeply, with the line where it passes the limit."""
    line = _nesting_line(text, limits.NESTING_DEPTH)
    at = f"line {line}: " if line is not None else ""
    return f"{at}tables and arrays nest more than {limits.NESTING_DEPTH} levels deep"


def _nesting_line(text: str, limit: int) -> int | None:
    """The 1-based line where brackets outside strings and comments first nest past ``limit``.

    Only for messages, after a file failed: it reads TOML's and JSON's strings (basic,
    literal, multi-line) and TOML's comments well enough to find the line.
    """
    depth, line, i, n = 0, 1, 0, len(text)
    delim = ""
    while i < n:
        ch = text[i]
        if ch == "\n":
            line += 1
        if delim:
            if ch == "\\" and delim[0] == '"':
                line += text[i + 1 : i + 2] == "\n"
                i += 2
                continue
            if text.startswith(delim, i):
                i += len(delim)
                delim = ""
                continue
        elif ch == "#":
            end = text.find("\n", i)
            i = n if end < 0 else end
            continue
        elif ch in "\"'":
            delim = ch * 3 if text.startswith(ch * 3, i) else ch
            i += len(delim)
            continue
        elif ch in "[{":
            depth += 1
            if depth > limit:
                return line
        elif ch in "]}":
            depth -= 1
        i += 1
    return None


def _no_duplicate_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in pairs:
        if k in out:
            raise WorldFileError(f"duplicate key {k!r} in world file")
        out[k] = v
    return out


def world_to_dict(world: World) -> dict[str, Any]:
    """The world file's structure for a world (generator parameters when it has them)."""
    data: dict[str, Any] = {
        "format": FORMAT_VERSION,
        "name": world.name,
        "start": list(world.start),
        "slip": world.slip,
    }
    recipe = world._recipe
    if recipe is not None:
        data["grid"] = dict(recipe)
    else:
        rz = world.room_grid
        floors = np.asarray(world.floors)[world.room_floor_index]
        room_floor = dict(zip(world.rooms, floors.tolist(), strict=True))
        layers: list[dict[str, Any]] = []
        per_layer = True
        layer_floor: list[int] = []
        for z in range(rz.shape[0]):
            on = {room_floor[int(r)] for r in np.unique(rz[z][rz[z] > 0])}
            if len(on) > 1:
                per_layer = False
            previous = layer_floor[-1] if layer_floor else world.floors[0]
            layer_floor.append(on.pop() if on else previous)
            layers.append({"map": format_layer(rz[z])})
        if per_layer:
            for entry, f in zip(layers, layer_floor, strict=True):
                entry["floor"] = f
        else:
            data["room_floors"] = [[r, f] for r, f in room_floor.items()]
        data["layers"] = layers
    data["places"] = [{"name": k, **p.to_dict()} for k, p in sorted(world.places.items())]
    return data


def _toml_str(s: str) -> str:
    out = []
    for ch in s:
        code = ord(ch)
        if ch in '"\\':
            out.append("\\" + ch)
        elif code < 0x20 or code == 0x7F:
            out.append(f"\\u{code:04x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, str):
        return _toml_str(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise WorldError(f"cannot write {v!r} to a TOML world file")  # pragma: no cover


def to_toml(data: Mapping[str, Any]) -> str:
    """Write a world file structure as TOML (the small subset world files use)."""
    lines = ["# apmdp world file (see the README, section 'World files')"]
    for key in ("format", "name", "start", "slip", "room_floors"):
        if key in data:
            lines.append(f"{key} = {_toml_value(data[key])}")
    if "grid" in data:
        lines += ["", "[grid]"]
        lines += [f"{k} = {_toml_value(v)}" for k, v in data["grid"].items()]
    for z, layer in enumerate(data.get("layers", []), start=1):
        lines += ["", f"[[layers]]  # z = {z}"]
        if "floor" in layer:
            lines.append(f"floor = {layer['floor']}")
        lines.append('map = """\n' + layer["map"] + '"""')
    for place in data.get("places", []):
        lines += ["", "[[places]]"]
        lines += [f"{k} = {_toml_value(v)}" for k, v in place.items()]
    return "\n".join(lines) + "\n"


def save_world(world: World, path: str | os.PathLike[str]) -> None:
    """Write a world file atomically (a temporary file in the same folder, then renamed).

    Args:
        world: The world.
        path: Destination, ``.toml`` or ``.json``.

    A new file gets the mode the umask gives, an overwritten one keeps its mode, and a
    symlink's target is written (see :mod:`apmdp._fileio`).

    Raises:
        WorldFileError: An unknown extension.
        OutputFileError: The destination is a directory, device, FIFO or socket, or its
            folder does not exist.
        OSError: Writing failed (full disk, permissions); the old file is unchanged.
    """
    from apmdp._fileio import atomic_write_text

    p = Path(path)
    suffix = _suffix(p)
    data = world_to_dict(world)
    text = to_toml(data) if suffix == ".toml" else json.dumps(data, indent=2) + "\n"
    atomic_write_text(p, text)
