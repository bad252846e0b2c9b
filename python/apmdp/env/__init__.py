"""Gridworlds: the :class:`World`, its hierarchy and labels, built-in worlds, world files.

See :mod:`apmdp.env.world` (the world and its cell order), :mod:`apmdp.env.actions` (the
actions and the slip model), :mod:`apmdp.env.hierarchy` (block graphs, levels),
:mod:`apmdp.env.grid` (the generator), :mod:`apmdp.env.builtin` (E1, E2, the drone arena),
:mod:`apmdp.env.files` (world files) and :mod:`apmdp.env.prism` (PRISM export).
"""

from __future__ import annotations

from apmdp.env.actions import ACTIONS, DELTAS
from apmdp.env.grid import grid
from apmdp.env.hierarchy import BlockGraph, Hierarchy
from apmdp.env.maps import from_layers
from apmdp.env.places import Place
from apmdp.env.world import Cell, World

__all__ = [
    "ACTIONS",
    "DELTAS",
    "BlockGraph",
    "Cell",
    "Hierarchy",
    "Place",
    "World",
    "from_layers",
    "grid",
]
