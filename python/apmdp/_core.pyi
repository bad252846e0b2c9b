"""Type stubs of the native module ``apmdp._core`` (private: use the ``apmdp`` API).

Every function that can run long releases the GIL and polls for Ctrl-C (raising
``KeyboardInterrupt``) through one helper of the binding (``rust/apmdp-py/src/interrupt.rs``).
"""

from collections.abc import Callable
from typing import final

import numpy as np
from numpy.typing import NDArray

__version__: str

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
        table: NDArray[np.int64], cost: NDArray[np.float64] | None = None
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

def solve(
    mdp: Mdp,
    objective: str,
    *,
    target: NDArray[np.bool_] | None = None,
    avoid: NDArray[np.bool_] | None = None,
    start: int | None = None,
    gamma: float = 0.99,
    row_reward: NDArray[np.float64] | None = None,
    arrival_reward: NDArray[np.float64] | None = None,
    tol: float = 1e-10,
    max_sweeps: int = 1000000,
    method: str = "gauss-seidel",
    order: str = "auto",
    order_array: NDArray[np.int64] | None = None,
    v0: float = 0.0,
    v0_array: NDArray[np.float64] | None = None,
    auto_v0: bool = True,
    n_threads: int = 0,
    parallel_threshold: int = 100000,
    time_limit: float | None = None,
    max_plan_steps: int = 100,
    reorder_threshold: int = 65536,
) -> tuple[
    NDArray[np.float64],
    NDArray[np.int32],
    int,
    int,
    int,
    float,
    str,
    int,
    int,
    tuple[NDArray[np.int64], NDArray[np.int64], bool] | None,
]: ...
def extract_plan(
    mdp: Mdp,
    policy: NDArray[np.int32],
    start: int,
    stop: NDArray[np.bool_],
    *,
    max_steps: int = 100,
) -> tuple[NDArray[np.int64], NDArray[np.int64], bool]: ...
def reach(
    mdp: Mdp,
    target: NDArray[np.bool_],
    avoid: NDArray[np.bool_],
    start: int,
    *,
    paper: tuple[float, float, float] | None,
    gamma: float,
    tol: float,
    max_sweeps: int,
    max_plan_steps: int,
    want_policy: bool,
) -> tuple[
    float,
    int,
    int,
    int,
    bool,
    int,
    tuple[list[int], list[int], bool] | None,
    NDArray[np.int32] | None,
]: ...
def build_product(
    world: Mdp,
    letter_of_state: NDArray[np.int64],
    delta: NDArray[np.int64],
    q0: int,
    accepting: NDArray[np.bool_],
    rejecting: NDArray[np.bool_],
    start: int,
    *,
    max_states: int = 100000000,
) -> tuple[Mdp, NDArray[np.uint32], NDArray[np.uint32], NDArray[np.bool_], NDArray[np.bool_]]: ...
def _set_poll_hook(hook: Callable[[int], object] | None) -> None:
    """Test hook: ``hook(n)`` runs at every poll of the core (n = 1, 2, ... per call)."""
