"""Type stubs of the native module ``apmdp._core`` (private: use the ``apmdp`` API).

Every function that can run long releases the GIL and polls for Ctrl-C (raising
``KeyboardInterrupt``) through one helper of the binding (``rust/apmdp-py/src/interrupt.rs``).
"""

from collections.abc import Callable, Sequence
from typing import final

import numpy as np
from numpy.typing import NDArray

__version__: str
OBJECTIVES: tuple[str, ...]
PLANNER_OBJECTIVES: tuple[str, ...]
PAPER_GAMMA: float
PAPER_GOAL_REWARD: float
PAPER_STAY_REWARD: float
PAPER_FAIL_REWARD: float
MAX_THREADS: int
DEFAULT_MAX_PRODUCT_STATES: int

@final
class Mdp:
    @staticmethod
    def from_csr(
        state_ptr: NDArray[np.int64],
        row_ptr: NDArray[np.int64],
        col: NDArray[np.int64],
        prob: NDArray[np.float64],
        cost: NDArray[np.float64] | None = None,
    ) -> Mdp: ...
    @staticmethod
    def from_successors(
        table: NDArray[np.int64] | NDArray[np.int32], cost: NDArray[np.float64] | None = None
    ) -> Mdp: ...
    @property
    def n_states(self) -> int: ...
    @property
    def n_rows(self) -> int: ...
    @property
    def n_entries(self) -> int: ...
    @property
    def is_deterministic(self) -> bool: ...
    @property
    def n_actions(self) -> int | None: ...
    def cost(self) -> NDArray[np.float64] | None: ...
    def successors(self) -> NDArray[np.int64] | None: ...
    def to_csr(
        self,
    ) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]: ...
    def forward_reachable(
        self, start: int, terminal: NDArray[np.bool_] | None = None
    ) -> NDArray[np.bool_]: ...
    def backward_reachable(
        self, target: NDArray[np.bool_], through: NDArray[np.bool_]
    ) -> NDArray[np.bool_]: ...
    def completable(
        self, edges: list[tuple[NDArray[np.bool_], NDArray[np.bool_]]]
    ) -> list[NDArray[np.bool_]]: ...

@final
class Options:
    @property
    def tol(self) -> float: ...
    @property
    def max_sweeps(self) -> int: ...
    @property
    def gamma(self) -> float: ...
    @property
    def method(self) -> str: ...
    @property
    def order(self) -> str: ...
    @property
    def max_plan_steps(self) -> int | None: ...
    @property
    def parallel_threshold(self) -> int: ...
    @property
    def reorder_threshold(self) -> int: ...
    @property
    def n_threads(self) -> int: ...
    @property
    def lexicographic(self) -> bool: ...

@final
class Solution:
    @property
    def values(self) -> NDArray[np.float64]: ...
    @property
    def policy(self) -> NDArray[np.int32]: ...
    @property
    def sweeps(self) -> int: ...
    @property
    def backups(self) -> int: ...
    @property
    def backups_paper(self) -> int: ...
    @property
    def residual(self) -> float: ...
    @property
    def status(self) -> str: ...
    @property
    def n_considered(self) -> int: ...
    @property
    def n_updated(self) -> int: ...
    @property
    def plan(self) -> tuple[NDArray[np.int64], NDArray[np.int64], bool] | None: ...
    @property
    def probability(self) -> NDArray[np.float64] | None: ...
    @property
    def steps_to_end(self) -> NDArray[np.float64] | None: ...

@final
class Reach:
    @property
    def value(self) -> float: ...
    @property
    def probability(self) -> float: ...
    @property
    def sweeps(self) -> int: ...
    @property
    def backups(self) -> int: ...
    @property
    def backups_paper(self) -> int: ...
    @property
    def converged(self) -> bool: ...
    @property
    def n_considered(self) -> int: ...
    @property
    def states(self) -> list[int]: ...
    @property
    def actions(self) -> list[int]: ...
    @property
    def reached(self) -> bool: ...
    @property
    def policy(self) -> NDArray[np.int32] | None: ...

@final
class Chain:
    @property
    def cells(self) -> list[int]: ...
    @property
    def actions(self) -> list[int]: ...
    @property
    def ends(self) -> list[int]: ...
    @property
    def failed(self) -> int | None: ...
    @property
    def stopped(self) -> int | None: ...
    @property
    def solves(self) -> int: ...
    @property
    def sweeps(self) -> int: ...
    @property
    def backups(self) -> int: ...
    @property
    def backups_paper(self) -> int: ...
    @property
    def n_considered(self) -> int: ...
    @property
    def converged(self) -> bool: ...
    @property
    def last_value(self) -> float: ...

@final
class Product:
    @property
    def mdp(self) -> Mdp: ...
    @property
    def state(self) -> NDArray[np.uint32]: ...
    @property
    def q(self) -> NDArray[np.uint32]: ...
    @property
    def accepting(self) -> NDArray[np.bool_]: ...
    @property
    def rejecting(self) -> NDArray[np.bool_]: ...

def options(objective: str, *, planner: bool = False) -> Options: ...
def solve(
    mdp: Mdp,
    objective: str,
    *,
    target: NDArray[np.bool_] | None = None,
    avoid: NDArray[np.bool_] | None = None,
    start: int | None = None,
    gamma: float | None = None,
    row_reward: NDArray[np.float64] | None = None,
    arrival_reward: NDArray[np.float64] | None = None,
    tol: float | None = None,
    max_sweeps: int | None = None,
    method: str = "gauss-seidel",
    order: str = "auto",
    order_array: NDArray[np.int64] | None = None,
    v0: float | None = None,
    v0_array: NDArray[np.float64] | None = None,
    n_threads: int = 0,
    parallel_threshold: int | None = None,
    time_limit: float | None = None,
    max_plan_steps: int | None = None,
    reorder_threshold: int | None = None,
    lexicographic: bool = False,
) -> Solution: ...
def extract_plan(
    mdp: Mdp,
    policy: NDArray[np.int32],
    start: int,
    stop: NDArray[np.bool_],
    *,
    max_steps: int | None = None,
) -> tuple[NDArray[np.int64], NDArray[np.int64], bool]: ...
def reach(
    mdp: Mdp,
    target: NDArray[np.bool_],
    avoid: NDArray[np.bool_],
    start: int,
    objective: str,
    max_plan_steps: int | None = None,
    want_policy: bool = False,
) -> Reach: ...
def reach_chain(
    hops: list[tuple[Mdp, NDArray[np.bool_], NDArray[np.bool_], NDArray[np.int64]]],
    start: int,
    objective: str,
    *,
    stop_at: list[NDArray[np.int64] | None] | None = None,
    max_plan_steps: int | None = None,
) -> Chain: ...
def build_product(
    world: Mdp,
    letter_of_state: NDArray[np.int64],
    delta: NDArray[np.int64],
    q0: int,
    accepting: NDArray[np.bool_],
    rejecting: NDArray[np.bool_],
    start: int,
    *,
    max_states: int | None = None,
) -> Product: ...

@final
class Evaluation:
    @property
    def success_probability(self) -> float: ...
    @property
    def expected_steps(self) -> float | None: ...
    @property
    def chain_states(self) -> int: ...
    @property
    def sweeps(self) -> int: ...
    @property
    def backups(self) -> int: ...

def evaluate_policy(
    world: Mdp,
    letter_of_state: NDArray[np.int64],
    delta: NDArray[np.int64],
    q0: int,
    accepting: NDArray[np.bool_],
    rejecting: NDArray[np.bool_],
    policy: NDArray[np.int8],
    start: int,
) -> Evaluation: ...

@final
class OptionModel:
    @property
    def cells(self) -> NDArray[np.int64]: ...
    @property
    def action(self) -> NDArray[np.int32]: ...
    @property
    def steps(self) -> NDArray[np.float64]: ...
    @property
    def p_target(self) -> NDArray[np.float64]: ...
    @property
    def entry(self) -> NDArray[np.int64]: ...
    @property
    def exit_cells(self) -> NDArray[np.int64]: ...
    @property
    def exit_probs(self) -> NDArray[np.float64]: ...
    @property
    def p_stuck(self) -> float: ...
    @property
    def p_unfinished(self) -> float: ...
    @property
    def mean_steps(self) -> float: ...
    @property
    def sweeps(self) -> int: ...
    @property
    def backups(self) -> int: ...

def option_models(
    mdp: Mdp, block_of: NDArray[np.int32], options: NDArray[np.int64]
) -> list[OptionModel]: ...
def semi_mdp(
    world: Mdp,
    state_of: NDArray[np.int32],
    base: int,
    options: NDArray[np.int64],
    option_state: NDArray[np.int64],
    exit_ptr: NDArray[np.int64],
    exit_cells: NDArray[np.int64],
    exit_probs: NDArray[np.float64],
    mean_steps: NDArray[np.float64],
    expanded: NDArray[np.int64],
    follows: NDArray[np.int8],
) -> Mdp: ...
def slip_csr(
    succ: NDArray[np.int32], alternatives: Sequence[Sequence[int]], slip: float
) -> tuple[NDArray[np.int64], NDArray[np.int32], NDArray[np.float64]]: ...
def _set_poll_hook(hook: Callable[[int], object] | None) -> None:
    """Test hook: ``hook(n)`` runs at every poll of the core (n = 1, 2, ... per call)."""
