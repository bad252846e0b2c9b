"""The core's option models (``_core.option_models``) against a numpy oracle.

For every block (room, and one level up floor) toward each neighbouring block, on the
slippery world: the option's local model (the block's cells and its rim, the rim
absorbing) is built here, solved with :func:`apmdp.solve` (lexicographic ``steps``), and
its exit distribution from the uniform distribution over the block's entry cells is the
absorbing chain's, by a dense linear solve. The core builds the same quantities in one
call, with its own local numbering and a forward propagation instead of a linear solve.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pytest
from numpy.typing import NDArray

import apmdp
from apmdp import _core, worlds
from apmdp.errors import InvalidArgumentError
from apmdp.mdp import MDP

SLIP = 0.1


# ---------------------------------------------------------------------- the oracle
# The option models of contract 2 built in numpy (the local model, the core's lexicographic
# solve, a dense linear solve of the absorbing chain for the exits): what the core's
# option_models is checked against.


class OptionModel(NamedTuple):
    """One option's model: the fields of the core's ``option_models``, computed in numpy.

    Attributes:
        cells: int64[m], the block's states (sorted).
        action: int32[m], row index within the state, -1 where Pmax(exit into
            ``toward``) = 0 (or, without the lexicographic objective, where it is below 1).
        steps: f64[m], expected steps until the option ends (+inf where ``action`` is -1).
        p_target: f64[m], the maximal probability of leaving into ``toward``.
        entry: int64[e], cells of the block that a row of a state outside it reaches.
        exit_cells: int64[r], states outside the block where the option ends.
        exit_probs: f64[r], their probabilities from the uniform distribution over
            ``entry`` (over ``cells`` when ``entry`` is empty).
        mean_steps: expected steps from that same distribution.
        p_stuck: the probability, from that distribution, of reaching a state without
            action.
    """

    cells: NDArray[np.int64]
    action: NDArray[np.int32]
    steps: NDArray[np.float64]
    p_target: NDArray[np.float64]
    entry: NDArray[np.int64]
    exit_cells: NDArray[np.int64]
    exit_probs: NDArray[np.float64]
    mean_steps: float
    p_stuck: float


def _rows_of(
    state_ptr: NDArray[np.int64], row_ptr: NDArray[np.int64], states: NDArray[np.int64]
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """The rows of ``states`` and their entries: ``(row owner, entry index, row ptr)``.

    ``owner[i]`` is the index (into the states' concatenated rows) of entry ``i``'s row,
    ``entry[i]`` its index into the CSR's ``col``/``prob``, ``ptr`` the rows' entry ranges
    (relative); rows of state ``states[j]`` are consecutive, in the state's order.
    """
    r0, r1 = state_ptr[states], state_ptr[states + 1]
    n_rows = r1 - r0
    rows = np.repeat(r0 - np.cumsum(n_rows) + n_rows, n_rows) + np.arange(int(n_rows.sum()))
    lo, hi = row_ptr[rows], row_ptr[rows + 1]
    length = hi - lo
    ptr = np.zeros(rows.shape[0] + 1, dtype=np.int64)
    np.cumsum(length, out=ptr[1:])
    owner = np.repeat(np.arange(rows.shape[0], dtype=np.int64), length)
    entry = lo[owner] + np.arange(int(ptr[-1]), dtype=np.int64) - ptr[owner]
    return owner, entry, ptr


def option_models_numpy(
    mdp: MDP, block_of: NDArray[np.integer], options: NDArray[np.int64]
) -> list[OptionModel]:
    """The option models of ``options`` (rows ``(block, toward)``), in numpy.

    The option's local model is the block's states and its rim (the states outside it
    reached in one row) as terminals; its target is the rim states in block ``toward``,
    its avoid the other rim states. It is solved with the ``steps`` objective over all its
    states; the exit distribution and the mean steps from the uniform distribution over
    the entry states are the absorbing chain's (a dense linear solve: small blocks only).
    """
    state_ptr, row_ptr, col, prob = mdp.to_csr()
    block_of = np.asarray(block_of)
    out: list[OptionModel] = []
    by_block: dict[int, tuple[NDArray[np.int64], ...]] = {}
    for b, t in np.asarray(options, dtype=np.int64).tolist():
        local = by_block.get(b)
        if local is None:
            local = by_block[b] = _local_block(state_ptr, row_ptr, col, prob, block_of, b)
        out.append(_option_of(local, block_of, t))
    return out


def _local_block(
    state_ptr: NDArray[np.int64],
    row_ptr: NDArray[np.int64],
    col: NDArray[np.int64],
    prob: NDArray[np.float64],
    block_of: NDArray[np.integer],
    block: int,
) -> tuple[NDArray[np.int64], ...]:
    """A block's local model: ``(cells, rim, local state_ptr, row_ptr, col, prob, entry)``."""
    cells = np.flatnonzero(block_of == block).astype(np.int64)
    _, entry, ptr = _rows_of(state_ptr, row_ptr, cells)
    succ = col[entry]
    m = cells.shape[0]
    pos = np.searchsorted(cells, succ)
    inside = cells[np.minimum(pos, m - 1)] == succ
    rim = np.unique(succ[~inside]).astype(np.int64)
    local = np.where(inside, pos, m + np.searchsorted(rim, succ))
    n_rows = state_ptr[cells + 1] - state_ptr[cells]
    k = m + rim.shape[0]
    # the rim states: one self-loop row each
    loops = np.arange(1, rim.shape[0] + 1)
    sp = np.concatenate([[0], np.cumsum(n_rows), int(n_rows.sum()) + loops])
    rp = np.concatenate([ptr, ptr[-1] + np.arange(1, rim.shape[0] + 1)])
    lc = np.concatenate([local, np.arange(m, k)])
    lp = np.concatenate([prob[entry], np.ones(rim.shape[0])])
    # entry: cells of the block that a row of a rim state reaches
    _, r_entry, _ = _rows_of(state_ptr, row_ptr, rim)
    r_succ = col[r_entry]
    r_pos = np.searchsorted(cells, r_succ)
    r_in = cells[np.minimum(r_pos, m - 1)] == r_succ
    ent = np.unique(r_pos[r_in]).astype(np.int64)
    return cells, rim, sp.astype(np.int64), rp.astype(np.int64), lc.astype(np.int64), lp, ent


def _option_of(
    local: tuple[NDArray[np.int64], ...], block_of: NDArray[np.integer], toward: int
) -> OptionModel:
    cells, rim, sp, rp, lc, lp, ent = local
    m, r = cells.shape[0], rim.shape[0]
    k = m + r
    target = np.zeros(k, dtype=bool)
    target[m:] = block_of[rim] == toward
    avoid = np.zeros(k, dtype=bool)
    avoid[m:] = ~target[m:]
    lex = apmdp.solve(MDP(sp, rp, lc, lp), objective="steps", target=target, avoid=avoid)
    assert lex.probability is not None and lex.steps_to_end is not None
    action = np.asarray(lex.policy[:m], dtype=np.int32)
    values = np.asarray(lex.steps_to_end[:m], dtype=np.float64)
    p_target = np.asarray(lex.probability[:m], dtype=np.float64)
    # The absorbing chain of the option's policy over the acting states.
    acts = action >= 0
    rows = sp[:m] + np.maximum(action, 0)
    q = np.zeros((m, k))
    for i in np.flatnonzero(acts).tolist():
        lo, hi = int(rp[rows[i]]), int(rp[rows[i] + 1])
        np.add.at(q[i], lc[lo:hi], lp[lo:hi])
    start = np.zeros(m)
    src = ent if ent.shape[0] else np.arange(m)
    start[src] = 1.0 / src.shape[0]
    # visits x: x = start + x Q  over acting states; mass on a non-acting state is stuck
    a_idx = np.flatnonzero(acts)
    qa = q[np.ix_(a_idx, a_idx)]
    visits = np.zeros(m)
    if a_idx.shape[0]:
        visits[a_idx] = np.linalg.solve((np.eye(a_idx.shape[0]) - qa).T, start[a_idx])
    flow = visits @ q  # mass arriving at every local state in one step from an acting state
    stuck_in = start.copy()
    stuck_in[a_idx] = 0.0
    stuck_in[~acts] += flow[:m][~acts]
    exit_mass = flow[m:]
    keep = exit_mass > 0
    return OptionModel(
        cells,
        action,
        np.where(acts, values, np.inf),
        p_target,
        cells[ent],
        rim[keep],
        exit_mass[keep],
        float(visits.sum()),
        float(stuck_in.sum()),
    )


def test_option_models_agree_with_their_policies() -> None:
    """The oracle's option models against value iteration of their own policy's chain."""
    e2 = worlds.get("e2")
    mdp = e2.to_mdp(SLIP)
    boc = np.asarray(e2.hierarchy.block_of_cell(1))
    g = e2.hierarchy.graph(1)
    options = np.array([(r, int(b)) for r in (0, 1, 9) for b in g.table[r, : g.degree[r]]])
    sp, rp, col, prob = mdp.to_csr()
    for (room, toward), om in zip(
        options.tolist(), option_models_numpy(mdp, boc, options), strict=True
    ):
        cells = om.cells
        assert np.array_equal(cells, np.flatnonzero(boc == room))
        assert (om.action >= 0).all() and np.isfinite(om.steps).all()
        assert om.p_stuck == pytest.approx(0.0, abs=1e-12)
        assert om.exit_probs.sum() == pytest.approx(1.0, abs=1e-9)
        assert (boc[om.exit_cells] != room).all()
        # the chain of the option's policy, by value iteration from each cell
        m = cells.shape[0]
        rows = sp[cells] + om.action
        p_in = np.zeros(m)  # probability of leaving into `toward`
        steps = np.zeros(m)
        for _ in range(5000):
            new_p, new_s = np.zeros(m), np.ones(m)
            for i, r in enumerate(rows.tolist()):
                for c, p in zip(col[rp[r] : rp[r + 1]], prob[rp[r] : rp[r + 1]], strict=True):
                    j = np.searchsorted(cells, c)
                    if j < m and cells[j] == c:
                        new_p[i] += p * p_in[j]
                        new_s[i] += p * steps[j]
                    elif boc[c] == toward:
                        new_p[i] += p
            done = np.abs(new_s - steps).max() < 1e-11 and np.abs(new_p - p_in).max() < 1e-13
            p_in, steps = new_p, new_s
            if done:
                break
        assert np.allclose(om.steps, steps, rtol=1e-8)
        assert np.allclose(om.p_target, p_in, atol=1e-9)  # the policy attains Pmax
        entry = np.searchsorted(cells, om.entry)
        assert om.mean_steps == pytest.approx(steps[entry].mean(), rel=1e-8)
        into = boc[om.exit_cells] == toward
        assert om.exit_probs[into].sum() == pytest.approx(p_in[entry].mean(), abs=1e-9)


CASES = [("e1", 1, 0.0)] + [(n, lv, SLIP) for n in ("e1", "e2", "drone") for lv in (1, 2)]


@pytest.mark.parametrize(("name", "level", "slip"), CASES)
def test_core_option_models_equal_the_oracle(name: str, level: int, slip: float) -> None:
    # level 1: every room toward each neighbouring room; level 2: every floor toward each
    # neighbouring floor (the same local models, one level up)
    world = worlds.get(name)
    mdp = world.to_mdp(slip)
    boc = np.asarray(world.hierarchy.block_of_cell(level))
    options = np.asarray(world.hierarchy.graph(level).edges, dtype=np.int64)  # block, neighbour
    core = _core.option_models(mdp._core, boc.astype(np.int32), options)
    state_ptr, row_ptr, col, prob = mdp.to_csr()
    middle = 0
    for (block, toward), got, want in zip(
        options.tolist(), core, option_models_numpy(mdp, boc, options), strict=True
    ):
        where = f"option ({block}, {toward})"
        assert np.array_equal(got.cells, want.cells), where
        assert np.array_equal(got.entry, want.entry), where
        assert np.allclose(got.p_target, want.p_target, atol=1e-9), where
        assert np.allclose(got.steps, want.steps, rtol=1e-6), where
        assert got.mean_steps == pytest.approx(want.mean_steps, rel=1e-6), where
        assert got.p_stuck == pytest.approx(want.p_stuck, abs=1e-9), where
        assert got.p_unfinished <= 1e-9, where
        total = got.exit_probs.sum() + got.p_stuck + got.p_unfinished
        assert total == pytest.approx(1.0, abs=1e-12), where
        mass = dict(zip(want.exit_cells.tolist(), want.exit_probs.tolist(), strict=True))
        core_mass = dict(zip(got.exit_cells.tolist(), got.exit_probs.tolist(), strict=True))
        assert set(core_mass) <= set(mass), where
        for cell, p in mass.items():
            assert core_mass.get(cell, 0.0) == pytest.approx(p, abs=1e-9), where
        # the core's action attains each cell's maximal probability (ties may pick another
        # row than the oracle's)
        acts = np.flatnonzero(got.action >= 0)
        rows = state_ptr[got.cells[acts]] + got.action[acts]
        inside = np.zeros(mdp.n_states, dtype=bool)
        inside[got.cells] = True
        p_of = np.zeros(mdp.n_states)
        p_of[got.cells] = got.p_target
        p_of[~inside] = boc[~inside] == toward  # the rim: the target or avoided
        for i, r in zip(acts.tolist(), rows.tolist(), strict=True):
            lo, hi = row_ptr[r], row_ptr[r + 1]
            reached = float(prob[lo:hi] @ p_of[col[lo:hi]])
            assert reached == pytest.approx(got.p_target[i], abs=1e-9), where
        middle += int(((got.p_target > 0) & (got.p_target < 1)).sum())
    # slippery rooms have cells that may slip into the wrong neighbour (a floor's slips are
    # sideways, within it: it leaves into the floor it aims at with probability 1)
    assert (middle > 0) == (slip > 0 and level == 1)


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
