"""The core's option models (``_core.option_models``) against a dense numpy computation.

For every room of E1 toward each neighbouring room, on the slippery world: the option's
local model (the room's cells and its rim, the rim absorbing) is built here from the dense
transition array, solved with :func:`apmdp.solve` (lexicographic ``steps``), and its exit
distribution from the uniform distribution over the room's entry cells is the absorbing
chain's, by a dense linear solve. The core builds the same quantities in one call, with
its own local numbering and a forward propagation instead of a linear solve.
"""

from __future__ import annotations

import numpy as np
import pytest

import apmdp
from apmdp import _core, worlds
from apmdp.errors import InvalidArgumentError

SLIP = 0.2


def dense(world: apmdp.World, slip: float) -> np.ndarray:
    """``P[s, a, t]`` of the world's slippery MDP."""
    sp, rp, col, prob = (np.asarray(a) for a in world.to_mdp(slip).to_csr())
    n = sp.shape[0] - 1
    k = int(sp[1] - sp[0])
    p = np.zeros((n, k, n))
    rows = np.repeat(np.arange(rp.shape[0] - 1), np.diff(rp))
    np.add.at(p, (rows // k, rows % k, col), prob)
    return p


def dense_option(p: np.ndarray, block_of: np.ndarray, block: int, toward: int) -> dict:
    """The option's model, computed densely (see the module docstring)."""
    inside = block_of == block
    reached = p[inside].sum(axis=(0, 1)) > 0
    rim = reached & ~inside
    states = np.flatnonzero(inside | rim)  # one local numbering: ascending world ids
    m_in = inside[states]
    local = p[np.ix_(states, np.arange(p.shape[1]), states)]
    local[~m_in] = 0.0
    for i in np.flatnonzero(~m_in):
        local[i, :, i] = 1.0  # rim states absorb
    target = ~m_in & (block_of[states] == toward)
    avoid = ~m_in & ~target
    res = apmdp.solve(apmdp.MDP.from_dense(local), objective="steps", target=target, avoid=avoid)
    assert res.probability is not None and res.steps_to_end is not None
    acts = m_in & (res.probability > 0)
    q = np.zeros((states.shape[0], states.shape[0]))
    q[acts] = local[acts, res.policy[acts]]
    entry = inside & (p[~inside].sum(axis=(0, 1)) > 0)
    start = entry[states] if entry.any() else m_in
    x0 = start / start.sum()
    # Expected visits of the acting states, then where the flow out of them goes.
    a = np.flatnonzero(acts)
    visits = np.zeros(states.shape[0])
    visits[a] = np.linalg.solve((np.eye(a.shape[0]) - q[np.ix_(a, a)]).T, x0[a])
    flow = visits @ q
    stuck = m_in & ~acts
    return {
        "cells": states[m_in],
        "p_target": res.probability[m_in],
        "steps": np.where(acts, res.steps_to_end, np.inf)[m_in],
        "entry": np.flatnonzero(entry),
        "exits": dict(zip(states[rim[states]].tolist(), flow[~m_in].tolist(), strict=True)),
        "p_stuck": float(x0[stuck].sum() + flow[stuck].sum()),
        "mean_steps": float(visits.sum()),
        "policy_q": local,
        "states": states,
        "probability": res.probability,
    }


@pytest.mark.parametrize("slip", [0.0, SLIP])
def test_room_options_match_a_dense_computation(slip: float) -> None:
    world = worlds.get("e1")
    graph = world.hierarchy.graph(1)
    block_of = np.ascontiguousarray(graph.block_of_cell, dtype=np.int32)
    options = np.ascontiguousarray(graph.edges, dtype=np.int64)
    models = _core.option_models(world.to_mdp(slip)._core, block_of, options)
    assert len(models) == options.shape[0] > 40
    p = dense(world, slip)
    middle = 0
    for (block, toward), got in zip(options.tolist(), models, strict=True):
        want = dense_option(p, block_of, block, toward)
        np.testing.assert_array_equal(got.cells, want["cells"])
        np.testing.assert_array_equal(got.entry, want["entry"])
        np.testing.assert_allclose(got.p_target, want["p_target"], rtol=0, atol=1e-9)
        np.testing.assert_allclose(got.steps, want["steps"], rtol=1e-8)
        middle += int(((got.p_target > 0) & (got.p_target < 1)).sum())
        # The core's action attains the state's probability (ties may pick another row).
        states, prob = want["states"], want["probability"]
        pos = np.searchsorted(states, got.cells)
        acts = got.action >= 0
        chosen = want["policy_q"][pos[acts], got.action[acts]] @ prob
        np.testing.assert_allclose(chosen, got.p_target[acts], rtol=0, atol=1e-9)
        exits = {c: v for c, v in want["exits"].items() if v > 1e-15}
        assert got.exit_cells.tolist() == sorted(exits), (block, toward)
        np.testing.assert_allclose(got.exit_probs, [exits[c] for c in sorted(exits)], atol=1e-9)
        assert got.p_stuck == pytest.approx(want["p_stuck"], abs=1e-9)
        assert got.mean_steps == pytest.approx(want["mean_steps"], rel=1e-8)
        assert got.p_unfinished < 1e-11
        total = got.exit_probs.sum() + got.p_stuck + got.p_unfinished
        assert total == pytest.approx(1.0, abs=1e-12)
    # The slippery rooms have cells that may slip into the wrong neighbour.
    assert (middle > 0) == (slip > 0)


def test_bad_arguments_name_the_value() -> None:
    world = worlds.get("e1")
    mdp = world.to_mdp(SLIP)._core
    block_of = np.ascontiguousarray(world.hierarchy.graph(1).block_of_cell, dtype=np.int32)
    with pytest.raises(InvalidArgumentError, match="option 1: toward is 99, a block with no"):
        _core.option_models(mdp, block_of, np.array([[0, 1], [0, 99]], dtype=np.int64))
    with pytest.raises(InvalidArgumentError, match="option 0: no row of block 0 reaches block 17"):
        _core.option_models(mdp, block_of, np.array([[0, 17]], dtype=np.int64))
    with pytest.raises(InvalidArgumentError, match="block_of has length 3, expected 104"):
        _core.option_models(mdp, block_of[:3], np.zeros((0, 2), dtype=np.int64))
    with pytest.raises(InvalidArgumentError, match=r"options has shape \[1, 3\]"):
        _core.option_models(mdp, block_of, np.zeros((1, 3), dtype=np.int64))
    assert _core.option_models(mdp, block_of, np.zeros((0, 2), dtype=np.int64)) == []


@pytest.mark.parametrize("rooms", [(2, 2), (24, 24)])
def test_ctrl_c_ends_the_call_at_a_poll(rooms: tuple[int, int]) -> None:
    """A SIGINT raised at a poll ends the call: 2 x 2 rooms run one option after another,
    polling inside their solves; the 2208 options of 24 x 24 rooms of 6 x 6 cells run in
    two parallel batches, with a poll before each."""
    import signal

    world = worlds.grid(*rooms, 1, 6, start=(1, 1, 1))
    graph = world.hierarchy.graph(1)
    block_of = np.ascontiguousarray(graph.block_of_cell, dtype=np.int32)
    options = np.ascontiguousarray(graph.edges, dtype=np.int64)
    mdp = world.to_mdp(SLIP)._core
    first = _core.option_models(mdp, block_of, options)
    polls: list[int] = []
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        _core._set_poll_hook(polls.append)
        _core.option_models(mdp, block_of, options)
        assert polls and polls[0] == 1
        for k in sorted({1, len(polls) // 2 + 1, len(polls)}):
            seen: list[int] = []

            def hook(n: int, k: int = k, seen: list[int] = seen) -> None:
                seen.append(n)
                if n == k:
                    signal.raise_signal(signal.SIGINT)

            _core._set_poll_hook(hook)
            with pytest.raises(KeyboardInterrupt):
                _core.option_models(mdp, block_of, options)
            assert seen[-1] == k  # no poll after the one that raised
    finally:
        _core._set_poll_hook(None)
        signal.signal(signal.SIGINT, old)
    again = _core.option_models(mdp, block_of, options)
    assert [m.mean_steps for m in again] == [m.mean_steps for m in first]
