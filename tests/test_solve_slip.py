"""Min-cost Gauss-Seidel on the slippery grids of benches/vi.py against its numpy Jacobi.

The core folds each row's self-loop into the row (a slip that stays, a move into a wall) and
sweeps the rows so folded; the numpy reference backs up the model's own rows. Both stop when
no value changes by more than the tolerance, so they agree to well within 1e-7.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

import apmdp

BENCHES = Path(__file__).resolve().parents[1] / "benches"


def _load(name: str) -> ModuleType:
    """A module of benches/ (vi.py imports numpy_vi from its own folder)."""
    if str(BENCHES) not in sys.path:
        sys.path.insert(0, str(BENCHES))
    spec = importlib.util.spec_from_file_location(f"bench_{name}", BENCHES / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize(
    ("shape", "slip"),
    [
        ((7, 6, 5), 0.1),
        ((7, 6, 5), 0.5),
        # 67,200 states: past the core's reorder threshold (2^16), so the sweeps run on the
        # copy renumbered in sweep order.
        ((42, 40, 40), 0.1),
    ],
)
def test_slippery_grid_matches_numpy_jacobi(shape: tuple[int, int, int], slip: float) -> None:
    vi = _load("vi")
    succ, prob = vi.grid(shape, slip)
    n = succ.shape[0]
    target = np.zeros(n, dtype=bool)
    target[n - 1] = True
    mdp = vi.build_apmdp(succ, prob)
    res = apmdp.solve(mdp, objective="steps", target=target, tol=1e-12)
    ref, ref_sweeps = vi.jacobi_min_steps(succ, prob, target, tol=1e-12)
    assert res.status == "converged"
    np.testing.assert_allclose(res.values, ref, rtol=1e-9, atol=1e-9)
    # The policy is greedy for the model's own rows.
    q = 1.0 + (res.values[succ] * prob).sum(axis=-1)
    chosen = q[np.arange(n), np.maximum(res.policy, 0)]
    free = ~target
    assert np.all(res.policy[free] >= 0) and np.all(res.policy[target] == -1)
    assert np.all(chosen[free] <= q[free].min(axis=1) + 1e-9 * np.maximum(res.values[free], 1.0))
    # Gauss-Seidel from the target with the self-loops folded in: fewer sweeps.
    assert res.sweeps < ref_sweeps
