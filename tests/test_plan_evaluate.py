"""Exact evaluation of slippery plans' policies (apmdp.plan.evaluate, one call into the
core): P-MDP's optimum, Storm's value of the same chain, the numpy reference chain (the
oracle here), Monte Carlo flights, and risky policies reported as such."""

from __future__ import annotations

import io
import math
from dataclasses import dataclass

import numpy as np
import pytest
from numpy.typing import NDArray

import apmdp
from apmdp import cli_plan, errors, worlds
from apmdp.env.world import World
from apmdp.mdp import MDP
from apmdp.plan.api import _evaluate_result
from apmdp.plan.evaluate import (
    Policy,
    PolicyValue,
    evaluate_from_index,
    evaluate_policy,
    format_probability,
    policy_table,
)
from apmdp.plan.pmdp import task_product
from apmdp.plan.result import PlanResult, PlanStats, PlanStatus
from apmdp.plan.task import Task
from apmdp.product import Product
from test_interrupt import _default_sigint, assert_interruptible  # noqa: F401 (fixture)

SLIP = 0.1
E1_TASKS = ("F (room_5 & F room_9)", "!green_room U blue_room", "F landmark_3 & G !room_9")
E2_TASKS = (
    "F (cell_25_10_3 & F cell_26_19_9)",
    "F cell_1_18_2 & F room_18",
    "!floor_5 U cell_28_16_1",
    "F room_15 & G !floor_4",
)


@pytest.fixture(scope="module")
def e1() -> World:
    return worlds.get("e1")


@pytest.fixture(scope="module")
def e2() -> World:
    return worlds.get("e2")


def optimum(world: World, task: Task, start: int) -> float:
    """P-MDP's optimal expected steps, solved here on the product directly."""
    product = task_product(world.to_mdp(SLIP), task, start)
    res = apmdp.solve(
        product.mdp,
        objective="steps",
        target=product.accepting,
        avoid=product.rejecting,
        start=product.start,
    )
    return float(res.values[product.start])


def plan_policy(world: World, text: str) -> tuple[Task, dict[int, list[int]]]:
    """The deterministic plan as a policy: its action at each of its cells, none elsewhere.

    Executed on a slippery world, a slip off the plan leaves the policy with nothing to
    do (a failure), so it completes the task with probability below 1.
    """
    res = apmdp.plan(world, text, method="pmdp")
    assert res.solved and res.length and res.task is not None
    policy: dict[int, list[int]] = {}
    for cell, q, action in zip(res.cells, res.automaton_states, res.actions, strict=False):
        row = policy.setdefault(q, [-1] * world.n_cells)
        row[world.index_of(cell)] = apmdp.env.actions.action_id(action)
    return res.task, policy


# ------------------------------------------------------------- the numpy reference chain
# The oracle of the core's evaluation (apmdp_core::evaluate_policy): the same chain built
# another way, from the core's whole reachable product over the world cut down to the
# policy's actions, each product state's chosen row selected with numpy, then solved by
# apmdp.solve. Storm reads this chain too.


@dataclass(frozen=True)
class PolicyChain:
    """The Markov chain of a policy on the product (one row per product state).

    Attributes:
        chain: the chain as an MDP with one action per state; terminal and failure states
            have a self-loop.
        product: the product it was built from (its states' cells and automaton states).
        accepting: product states that completed the task.
        failed: product states that failed: rejecting, or without an action of the policy.
    """

    chain: MDP
    product: Product
    accepting: np.ndarray
    failed: np.ndarray


def _select_rows(
    row_ptr: np.ndarray, col: np.ndarray, prob: np.ndarray, rows: np.ndarray, loop_to: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """CSR rows ``rows`` of ``(row_ptr, col, prob)``, in order; -1: a self-loop row to
    ``loop_to[i]``. Returns ``(row_ptr, col, prob)``."""
    moving = rows >= 0
    r = np.where(moving, rows, 0)
    lo = row_ptr[r]
    length = np.where(moving, row_ptr[r + 1] - lo, 1)
    ptr = np.zeros(len(rows) + 1, dtype=np.int64)
    np.cumsum(length, out=ptr[1:])
    owner = np.repeat(np.arange(len(rows), dtype=np.int64), length)
    offset = np.arange(int(ptr[-1]), dtype=np.int64) - ptr[owner]
    mv = moving[owner]
    src = np.where(mv, lo[owner] + offset, 0)
    return ptr, np.where(mv, col[src], loop_to[owner]), np.where(mv, prob[src], 1.0)


def _used_world(mdp: MDP, table: np.ndarray) -> tuple[MDP, np.ndarray]:
    """The world MDP cut down to the actions the policy uses (a cell no automaton state
    acts in keeps one self-loop), and ``rank[c, a]``: action ``a``'s new row index."""
    state_ptr, row_ptr, col, prob = mdp.to_csr()
    n_cells, n_actions = table.shape[1], int(state_ptr[1] - state_ptr[0])
    used = np.zeros((n_cells, n_actions), dtype=bool)
    qs, cs = np.nonzero(table >= 0)
    used[cs, table[qs, cs]] = True
    rank = np.cumsum(used, axis=1, dtype=np.int64) - 1
    none = ~np.any(used, axis=1)
    used[none, 0] = True
    cells, acts = np.nonzero(used)
    rows = np.where(none[cells], -1, state_ptr[cells] + acts)
    ptr, c, p = _select_rows(row_ptr, col, prob, rows, cells)
    world_ptr = np.zeros(n_cells + 1, dtype=np.int64)
    np.cumsum(used.sum(axis=1), out=world_ptr[1:])
    return MDP(world_ptr, ptr, c, p), rank


def policy_chain(
    world: World, task: Task, policy: Policy, start: int, *, slip: float
) -> PolicyChain:
    """The Markov chain of ``policy`` on the product of the slippery world and the task,
    over the product's reachable states (product state 0 the start)."""
    table = policy_table(policy, int(task.delta.shape[0]), world.n_cells).astype(np.int64)
    used_world, rank = _used_world(world.to_mdp(slip), table)
    product = task_product(used_world, task, start)
    state_ptr, row_ptr, col, prob = product.mdp.to_csr()
    n = product.n_states
    cell = np.asarray(product.state, dtype=np.int64)
    act = table[np.asarray(product.q, dtype=np.int64), cell]
    terminal = product.accepting | product.rejecting
    acts = ~terminal & (act >= 0)
    row = np.where(acts, state_ptr[:-1] + rank[cell, np.maximum(act, 0)], -1)
    chain_ptr, chain_col, chain_prob = _select_rows(row_ptr, col, prob, row, np.arange(n))
    chain = MDP(np.arange(n + 1, dtype=np.int64), chain_ptr, chain_col, chain_prob)
    failed = product.rejecting | (~terminal & ~acts)
    return PolicyChain(chain, product, np.asarray(product.accepting), failed)


def reference_value(pc: PolicyChain) -> PolicyValue:
    """The chain's value solved by apmdp.solve (steps, then reach when not certain)."""
    if not pc.accepting.any():
        reached = pc.chain.forward_reachable(0, pc.accepting | pc.failed)
        return PolicyValue(0.0, None, int(reached.sum()))
    steps = apmdp.solve(pc.chain, objective="steps", target=pc.accepting, avoid=pc.failed, start=0)
    if math.isfinite(float(steps.values[0])):
        return PolicyValue(1.0, float(steps.values[0]), int(steps.n_considered))
    reach = apmdp.solve(pc.chain, objective="reach", target=pc.accepting, avoid=pc.failed, start=0)
    return PolicyValue(float(reach.values[0]), None, int(steps.n_considered))


# ------------------------------------------------------------- (a) P-MDP's own optimum


@pytest.mark.parametrize(
    ("name", "text"), [("e1", t) for t in E1_TASKS] + [("e2", t) for t in E2_TASKS]
)
def test_pmdp_policy_evaluates_to_its_optimum(name: str, text: str) -> None:
    world = worlds.get(name)
    res = apmdp.plan(world, text, method="pmdp", slip=SLIP)
    assert res.solved and res.task is not None and res.policy is not None
    best = optimum(world, res.task, world.start_index)
    assert res.success_probability == 1.0
    assert res.expected_steps is not None and abs(res.expected_steps - best) <= 1e-6
    assert "probability" not in res.stats.note
    assert "evaluate" in res.stats.seconds and res.stats.sizes["evaluated_states"] >= 1
    doc = res.to_dict()
    assert doc["success_probability"] == 1.0 and doc["expected_steps"] == res.expected_steps


@pytest.mark.parametrize("method", ["apmdp", "apmdp-level0"])
@pytest.mark.parametrize("text", E2_TASKS)
def test_apmdp_policy_is_evaluated_and_never_beats_the_optimum(
    e2: World, method: str, text: str
) -> None:
    res = apmdp.plan(e2, text, method=method, slip=SLIP)
    assert res.solved and res.task is not None and res.policy is not None
    assert res.success_probability == 1.0 and res.expected_steps is not None
    assert res.expected_steps >= optimum(e2, res.task, e2.start_index) - 1e-6
    again = evaluate_policy(e2, res.task, res.policy, e2.start, slip=SLIP)
    assert again == PolicyValue(1.0, res.expected_steps, res.stats.sizes["evaluated_states"])


def test_deterministic_and_unsolved_results_have_no_success_probability(e1: World) -> None:
    det = apmdp.plan(e1, "F landmark_3 & G !room_9")
    assert det.success_probability is None and det.expected_steps == det.length
    assert "evaluate" not in det.stats.seconds and det.to_dict()["success_probability"] is None
    none = apmdp.plan(e1, "!room_6 U floor_2", slip=SLIP)
    assert none.status == "infeasible" and none.success_probability is None


def test_already_satisfied_evaluates_to_zero_steps(e1: World) -> None:
    res = apmdp.plan(e1, "F floor_1", slip=SLIP)
    assert res.solved and res.success_probability == 1.0 and res.expected_steps == 0.0


# ------------------------------------------------------------- (b) Storm, same chain


def storm_value(pc: PolicyChain) -> tuple[float, float]:
    """Storm's probability of reaching the accepting states, and its expected steps."""
    stormpy = pytest.importorskip("stormpy", reason="stormpy (the oracle) is not installed")
    from stormpy import datastructures as sd
    from stormpy import environments as se
    from stormpy import models as sm

    state_ptr, row_ptr, col, prob = pc.chain.to_csr()
    n = len(state_ptr) - 1
    rows = np.repeat(np.arange(n), np.diff(row_ptr))
    builder = sd.SparseMatrixBuilder[float](rows=n, columns=n, entries=len(col))
    for r, c, p in zip(rows.tolist(), col.tolist(), prob.tolist(), strict=True):
        builder.add_next_value(r, c, p)
    labels = sm.StateLabeling(n)
    labels.add_label("init")
    labels.add_label_to_state("init", 0)
    for name, mask in (("goal", pc.accepting), ("fail", pc.failed)):
        labels.add_label(name)
        for s in np.flatnonzero(mask):
            labels.add_label_to_state(name, int(s))
    steps = sm.SparseRewardModel(
        optional_state_reward_vector=[0.0 if pc.accepting[s] else 1.0 for s in range(n)]
    )
    components = sm.SparseModelComponents(
        transition_matrix=builder.build(), state_labeling=labels, reward_models={"steps": steps}
    )
    model = sm.SparseDtmc(components)
    env = se.Environment()
    env.solver().set_linear_equation_solver_type(se.EquationSolverType.EIGEN)
    values = []
    for text in ('P=? [ F "goal" ]', 'R=? [ F "goal" ]'):
        prop = stormpy.parse_properties(text)[0]
        result = stormpy.model_checking(model, prop, environment=env)
        values.append(float(result.get_value(0)))
    return values[0], values[1]


@pytest.mark.parametrize("text", E1_TASKS)
def test_evaluation_matches_storm(e1: World, text: str) -> None:
    res = apmdp.plan(e1, text, method="apmdp", slip=SLIP)
    assert res.solved and res.task is not None and res.policy is not None
    pc = policy_chain(e1, res.task, res.policy, e1.start_index, slip=SLIP)
    p, steps = storm_value(pc)
    assert abs(p - 1.0) <= 1e-6 and res.expected_steps is not None
    assert abs(steps - res.expected_steps) <= 1e-6
    # a risky policy: the probability agrees, and Storm's expectation is infinite too
    task, naive = plan_policy(e1, text)
    value = evaluate_policy(e1, task, naive, e1.start, slip=SLIP)
    p, steps = storm_value(policy_chain(e1, task, naive, e1.start_index, slip=SLIP))
    assert value.expected_steps is None and math.isinf(steps)
    assert 0.0 < value.success_probability < 1.0 and abs(p - value.success_probability) <= 1e-6


# ------------------------------------------------------------- (c) the core's chain


def with_holes(policy: Policy, n_cells: int, seed: int) -> dict[int, np.ndarray]:
    """``policy`` with no action (-1) at a random tenth of the cells of each state."""
    rng = np.random.default_rng(seed)
    out = {}
    for q, row in policy.items():
        actions = np.array(row, dtype=np.int64)
        actions[rng.random(n_cells) < 0.1] = -1
        out[q] = actions
    return out


def random_policy(task: Task, n_cells: int, seed: int) -> dict[int, np.ndarray]:
    """A random action at every cell of every non-terminal automaton state (-1 at some)."""
    rng = np.random.default_rng(seed)
    return {q: rng.integers(-1, 6, n_cells) for q in range(int(task.delta.shape[0]))}


REFERENCE_CASES = (
    [("e1", t, slip) for t in E1_TASKS for slip in (0.1, 0.3)]
    + [("e1", E1_TASKS[0], 0.0)]
    + [("e2", t, SLIP) for t in E2_TASKS]
)


@pytest.mark.parametrize(("name", "text", "slip"), REFERENCE_CASES)
def test_the_core_evaluation_equals_the_numpy_reference_chain(
    name: str, text: str, slip: float
) -> None:
    world = worlds.get(name)
    # (a policy planned for slip 0.1 when the evaluation is without slip)
    res = apmdp.plan(world, text, method="apmdp", slip=slip or SLIP)
    assert res.solved and res.task is not None and res.policy is not None
    task, naive = plan_policy(world, text)
    n = world.n_cells
    cases: list[tuple[str, Task, Policy]] = [
        ("planned", res.task, res.policy),
        ("deterministic plan", task, naive),
        ("planned with holes", res.task, with_holes(res.policy, n, seed=1)),
        ("random", task, random_policy(task, n, seed=2)),
    ]
    values = {}
    for label, t, policy in cases:
        got = evaluate_from_index(world, t, policy, world.start_index, slip)
        want = reference_value(policy_chain(world, t, policy, world.start_index, slip=slip))
        assert got.chain_states == want.chain_states, label
        # Exactly 1.0 on both sides or on neither (the same graph analysis decides it).
        assert (got.success_probability == 1.0) == (want.success_probability == 1.0), label
        assert got.success_probability == pytest.approx(want.success_probability, abs=1e-9)
        if want.expected_steps is None:
            assert got.expected_steps is None, label
        else:
            assert got.expected_steps == pytest.approx(want.expected_steps, rel=1e-9), label
        values[label] = got
    assert values["planned"].success_probability == 1.0
    naive_p = values["deterministic plan"].success_probability
    if slip > 0.0:  # a slip off the deterministic plan leaves it without an action
        assert 0.0 < naive_p < 1.0
        assert values["planned with holes"].success_probability < 1.0
    else:
        # without slip the plan is followed to its end: one chain state per cell of it
        det = values["deterministic plan"]
        assert det.success_probability == 1.0 and det.expected_steps == det.chain_states - 1


def test_policy_rows_may_be_lists_or_numpy_integer_arrays(e1: World) -> None:
    res = apmdp.plan(e1, E1_TASKS[0], method="apmdp", slip=SLIP)
    assert res.task is not None and res.policy is not None
    rows: dict[int, NDArray[np.int64]] = {
        q: np.asarray(row, dtype=np.int64) for q, row in res.policy.items()
    }
    want = evaluate_policy(e1, res.task, rows, e1.start, slip=SLIP)
    assert want.success_probability == 1.0 and want.expected_steps == res.expected_steps
    typed: Policy
    for signed in ("int8", "int16", "int32", "int64"):
        typed = {q: r.astype(signed) for q, r in rows.items()}
        assert evaluate_policy(e1, res.task, typed, e1.start, slip=SLIP) == want
    # unsigned rows have no -1: the same policy acting (action 0) wherever it had none
    acting = {q: np.maximum(r, 0) for q, r in rows.items()}
    everywhere = evaluate_policy(e1, res.task, acting, e1.start, slip=SLIP)
    for unsigned in ("uint8", "uint64"):
        typed = {q: r.astype(unsigned) for q, r in acting.items()}
        assert evaluate_policy(e1, res.task, typed, e1.start, slip=SLIP) == everywhere
    lists = {int(q): [int(a) for a in r] for q, r in rows.items()}
    assert evaluate_policy(e1, res.task, lists, e1.start, slip=SLIP) == want
    # a strided (non-contiguous) numpy row is read the same
    strided = {q: np.repeat(r, 2)[::2] for q, r in rows.items()}
    assert evaluate_policy(e1, res.task, strided, e1.start, slip=SLIP) == want


def test_ctrl_c_ends_an_evaluation_at_any_poll(e2: World) -> None:
    # A random policy on e2: a chain of ~2000 states whose reach solve runs long enough to
    # poll often; SIGINT at polls spread over the call ends it right there (the binding's
    # one helper, as every core call), and the evaluation runs the same afterwards.
    task = apmdp.task(e2, E2_TASKS[3])
    policy = random_policy(task, e2.n_cells, seed=2)

    def call() -> PolicyValue:
        return evaluate_from_index(e2, task, policy, e2.start_index, SLIP)

    before = call()
    assert assert_interruptible(call) >= 3
    assert call() == before and 0.0 < before.success_probability < 1e-6


# ------------------------------------------------------------- (d) Monte Carlo flights


def fly(
    world: World, task: Task, policy: dict[int, list[int]], n: int, *, slip: float, seed: int
) -> tuple[np.ndarray, np.ndarray]:
    """``n`` flights of ``policy`` from the world's start under the slip model, at once.

    Each flight samples its successors from the world's slip model (the MDP's rows) and
    runs the automaton on the cells' letters; it stops on acceptance, on rejection or
    where the policy has no action. Returns (completed, moves) per flight.
    """
    rng = np.random.default_rng(seed)
    state_ptr, row_ptr, col, prob = world.to_mdp(slip).to_csr()
    table = np.full((task.delta.shape[0], world.n_cells), -1, dtype=np.int64)
    for q, row in policy.items():
        table[q] = row
    letters = task.letter_of_cell.astype(np.int64)
    cell = np.full(n, world.start_index, dtype=np.int64)
    q = np.full(n, task.delta[task.q0, letters[world.start_index]], dtype=np.int64)
    moves = np.zeros(n, dtype=np.int64)
    live = np.ones(n, dtype=bool)
    while live.any():
        live &= q != task.accepting
        if task.rejecting is not None:
            live &= q != task.rejecting
        act = table[q, cell]
        live &= act >= 0
        idx = np.flatnonzero(live)
        row = state_ptr[cell[idx]] + act[idx]
        lo, hi = row_ptr[row], row_ptr[row + 1]
        u = rng.random(len(idx))
        nxt = col[hi - 1]
        cum = np.zeros(len(idx))
        chosen = np.zeros(len(idx), dtype=bool)
        for k in range(int((hi - lo).max(initial=0))):
            has = lo + k < hi
            cum = cum + np.where(has, prob[np.minimum(lo + k, len(prob) - 1)], 0.0)
            pick = has & ~chosen & (u < cum)
            nxt = np.where(pick, col[np.minimum(lo + k, len(col) - 1)], nxt)
            chosen |= pick
        cell[idx] = nxt
        q[idx] = task.delta[q[idx], letters[nxt]]
        moves[idx] += 1
    return q == task.accepting, moves


def test_monte_carlo_flights_lie_in_the_confidence_interval(e1: World) -> None:
    z = 3.29  # two-sided 99.9 %
    n = 4000
    res = apmdp.plan(e1, "F (room_5 & F room_9)", method="apmdp", slip=0.2)
    assert res.solved and res.task is not None and res.policy is not None
    done, moves = fly(e1, res.task, res.policy, n, slip=0.2, seed=15)
    assert done.all() and res.expected_steps is not None
    half = z * moves.std(ddof=1) / math.sqrt(n)
    assert abs(moves.mean() - res.expected_steps) <= half
    # a risky policy: the success frequency lies in the binomial interval
    task, naive = plan_policy(e1, "!green_room U blue_room")
    value = evaluate_policy(e1, task, naive, e1.start, slip=0.2)
    done, _ = fly(e1, task, naive, n, slip=0.2, seed=16)
    p = value.success_probability
    assert 0.0 < p < 1.0
    assert abs(done.mean() - p) <= z * math.sqrt(p * (1 - p) / n)


# ------------------------------------------------------------- (e) risky policies


def test_a_risky_policy_is_reported_as_risky(e1: World) -> None:
    task, naive = plan_policy(e1, "!green_room U blue_room")
    value = evaluate_policy(e1, task, naive, e1.start, slip=SLIP)
    assert not value.safe and value.expected_steps is None and value.success_probability < 1.0
    stats = PlanStats(method="apmdp", objective="steps", note="earlier note")
    result = PlanResult(PlanStatus.SOLVED, [e1.start], [], [], task, stats, policy=naive)
    _evaluate_result(e1, task, e1.start_index, SLIP, result)
    assert result.status is PlanStatus.SOLVED and result.expected_steps is None
    assert result.success_probability == value.success_probability
    assert stats.note.startswith("earlier note; the policy completes the task with probability")
    assert stats.note.endswith("< 1") and result.to_dict()["success_probability"] < 1.0


def test_planners_never_return_a_risky_policy_on_e1(e1: World) -> None:
    # A slip can carry the drone into green_room on the way to blue_room: the planners
    # return only a policy that avoids it with certainty, or say none exists.
    for method in ("apmdp", "pmdp"):
        for text in ("!green_room U blue_room", "!room_6 U floor_2", "F red_room & G !blue_room"):
            res = apmdp.plan(e1, text, method=method, slip=0.2)
            assert res.success_probability in (None, 1.0)
            assert res.solved == (res.success_probability == 1.0)


def test_a_policy_leaving_its_states_fails_there(e1: World) -> None:
    # no action anywhere: the start is not accepting, so the policy never completes it
    task = apmdp.task(e1, "F room_9")
    assert evaluate_policy(e1, task, {}, e1.start, slip=SLIP) == PolicyValue(0.0, None, 1)


def test_bad_policies_are_refused(e1: World) -> None:
    task = apmdp.task(e1, "F room_9")
    with pytest.raises(errors.InvalidArgumentError, match="automaton state 99"):
        evaluate_policy(e1, task, {99: [0] * e1.n_cells}, e1.start, slip=SLIP)
    with pytest.raises(errors.InvalidArgumentError, match=r"policy\[0\] has shape \(3,\)"):
        evaluate_policy(e1, task, {0: [0, 1, 2]}, e1.start, slip=SLIP)
    with pytest.raises(errors.InvalidArgumentError, match=r"policy\[0\]\[5\] is 6"):
        evaluate_policy(e1, task, {0: [0] * 5 + [6] + [0] * (e1.n_cells - 6)}, e1.start, slip=SLIP)
    wrapping = np.zeros(e1.n_cells, dtype=np.uint64)
    wrapping[7] = 2**64 - 1  # cast to int64 it would read -1, "no action"
    with pytest.raises(
        errors.InvalidArgumentError, match=r"policy\[0\]\[7\] is 18446744073709551615"
    ):
        evaluate_policy(e1, task, {0: wrapping}, e1.start, slip=SLIP)
    with pytest.raises(errors.InvalidArgumentError, match="expected a mapping"):
        evaluate_policy(e1, task, [[0] * e1.n_cells], e1.start, slip=SLIP)  # type: ignore[arg-type]
    with pytest.raises(errors.CellError):
        evaluate_policy(e1, task, {}, (0, 0, 0), slip=SLIP)


def test_the_cli_shows_the_policy_line(e1: World, capsys: pytest.CaptureFixture[str]) -> None:
    from apmdp.cli import main

    assert main(["plan", "--ltl", "F (room_5 & F room_9)", "--world", "e1"]) == 0
    assert "policy" not in capsys.readouterr()[0]  # deterministic: no evaluation
    source = cli_plan.resolve_task(None, "F (room_5 & F room_9)", e1, None)
    res = apmdp.plan(e1, source.formula, slip=0.2)
    doc = cli_plan.plan_document(source, e1, res)
    assert doc["success_probability"] == 1.0 and doc["expected_steps"] == res.expected_steps
    out = io.StringIO()
    cli_plan._print_text(doc, out)
    expected = f"completes the task with probability 1 (exact), expected {res.expected_steps:.4f}"
    assert f"policy      {expected} moves" in out.getvalue().splitlines()
    risky = cli_plan._policy_line(1.0 - 1e-12, None)
    assert risky == "RISKY: completes the task with probability 0.999999999999 < 1 (exact)"
    assert format_probability(1.0 - 1e-16) == "0.9999999999999999"
    assert format_probability(0.25) == "0.25"


def test_a_task_of_another_world_is_refused_never_evaluated_on_its_letters() -> None:
    # Same shape, the place "t" elsewhere: the letters differ, so task_a cannot be read on
    # b's cells (it was: probability 1.0 where b's own task gives a risky 0.05).
    a = worlds.grid(2, 2, 1, 4, places={"t": {"cells": [(8, 8, 1)]}})
    b = worlds.grid(2, 2, 1, 4, places={"t": {"cells": [(2, 2, 1)]}})
    res = apmdp.plan(a, "F t", slip=0.1)
    assert res.solved and res.task is not None and res.policy is not None
    with pytest.raises(errors.InvalidArgumentError, match="other letters"):
        evaluate_policy(b, res.task, res.policy, b.start, slip=0.1)
    with pytest.raises(errors.InvalidArgumentError, match="expected an apmdp Task"):
        evaluate_policy(a, "F t", res.policy, a.start, slip=0.1)  # type: ignore[arg-type]
    with pytest.raises(errors.InvalidArgumentError, match="expected an apmdp World"):
        res.task.for_world("e2")  # type: ignore[arg-type]
