"""Text maps: one z-layer of a world as text, and back.

A layer is a block of lines, one line per y from the highest y (top line) down to y=1,
tokens separated by spaces, one token per x from x=1: a positive room number, or ``#``
for a wall (``w`` is accepted too, as in the reference's pictures). Blank lines and text
after ``;`` on a line are ignored.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from apmdp._messages import quote
from apmdp.env.world import World, as_int_array, check_world_size
from apmdp.errors import WorldError

__all__ = ["format_layer", "from_layers", "parse_layer"]

_WALLS = frozenset({"#", "w"})


def parse_layer(text: str, z: int) -> np.ndarray:
    """Parse one layer.

    Args:
        text: The layer's text map.
        z: The layer's 1-based z (for error messages).

    Returns:
        int32 [Y, X] indexed ``[y-1, x-1]``: room numbers, 0 on walls.

    Raises:
        WorldError: A bad token or ragged rows, with the layer, row and token.
    """
    if not isinstance(text, str):
        raise WorldError(f"layer z={z}: the map must be a string, got {type(text).__name__}")
    # Rows are converted one at a time, so that a large map never holds more than one row
    # of tokens as Python strings; a first pass counts the rows (the top one is y = Y).
    lines = text.splitlines()
    n_rows = sum(1 for line in lines if line.split(";", 1)[0].strip())
    if not n_rows:
        raise WorldError(f"layer z={z}: the map is empty")
    out: np.ndarray | None = None
    y = n_rows + 1
    for line in lines:
        tokens = line.split(";", 1)[0].split()
        if not tokens:
            continue
        y -= 1
        if out is None:
            check_world_size((len(tokens), n_rows, 1), f"layer z={z}")
            out = np.zeros((n_rows, len(tokens)), dtype=np.int32)
        elif len(tokens) != out.shape[1]:
            raise WorldError(
                f"layer z={z}, row y={y}: {len(tokens)} cells, expected {out.shape[1]} like "
                "the top row"
            )
        row = out[y - 1]
        for c, tok in enumerate(tokens):
            if tok in _WALLS:
                continue
            # isascii: str.isdigit also accepts superscripts and other scripts' digits.
            if not (tok.isascii() and tok.isdigit()) or tok.startswith("0") or len(tok) > 9:
                raise WorldError(
                    f"layer z={z}, cell ({c + 1}, {y}): bad token {quote(tok, 40)} "
                    "(a room number 1..999999999 or # for a wall)"
                )
            row[c] = int(tok)
    assert out is not None
    return out


def format_layer(layer: np.ndarray) -> str:
    """Format a [Y, X] room layer as a text map (top line = highest y), columns aligned."""
    tokens = np.where(layer > 0, layer.astype(str), "#")
    width = max(len(t) for t in tokens.reshape(-1).tolist())
    lines = [" ".join(t.rjust(width) for t in row) for row in tokens[::-1].tolist()]
    return "\n".join(lines) + "\n"


def from_layers(
    layers: Sequence[str],
    floors: Sequence[int],
    *,
    start: Sequence[int] = (1, 1, 1),
    slip: float = 0.0,
    places: Mapping[str, object] | None = None,
    name: str = "world",
    check_reachable: bool = True,
) -> World:
    """Build a world from text maps, one per z-layer from z=1 up.

    Args:
        layers: The text maps.
        floors: The floor number of each layer.
        start: Start cell (x, y, z).
        slip: Slip probability.
        places: Named places, as for :class:`World`.
        name: The world's name.
        check_reachable: Warn about free cells unreachable from the start.

    Returns:
        The world.

    Raises:
        WorldError: Malformed maps, layers of different sizes, or any :class:`World` error.
    """
    if isinstance(layers, str) or not layers:
        raise WorldError("a world needs a non-empty list of layers (text maps)")
    parsed = [parse_layer(text, z) for z, text in enumerate(layers, start=1)]
    for z, layer in enumerate(parsed, start=1):
        if layer.shape != parsed[0].shape:
            raise WorldError(
                f"layer z={z} is {layer.shape[1]}x{layer.shape[0]} cells, layer z=1 is "
                f"{parsed[0].shape[1]}x{parsed[0].shape[0]}"
            )
    room_zyx = np.ascontiguousarray(np.stack(parsed), dtype=np.int32)
    layer_floors = as_int_array(floors, "floors")
    if layer_floors.shape != (len(parsed),):
        raise WorldError(f"{len(parsed)} layers but floors {list(floors)!r}")
    return World._from_zyx(
        room_zyx,
        layer_floors.astype(np.int64),
        start=start,
        slip=slip,
        places=places,
        name=name,
        check_reachable=check_reachable,
    )
