"""Checked conversion of user arrays to the contiguous buffers the core reads."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from apmdp.errors import InvalidArgumentError, InvalidModelError

__all__ = ["as_float", "as_index", "as_mask"]


def _error(model: bool) -> type[ValueError]:
    return InvalidModelError if model else InvalidArgumentError


def as_index(name: str, x: Any, *, ndim: int = 1, model: bool = False) -> NDArray[np.int64]:
    """``x`` as a C-contiguous int64 array; raises naming ``name`` if it is not integral."""
    err = _error(model)
    try:
        a = np.asarray(x)
    except (TypeError, ValueError, OverflowError) as e:
        raise err(f"{name} is not an array of integers: {e}") from None
    if a.size == 0 and a.dtype.kind == "f":
        a = a.astype(np.int64)
    if a.dtype.kind not in "iu":
        raise err(f"{name} must hold integers, got dtype {a.dtype}")
    if a.ndim != ndim:
        raise err(f"{name} must be {ndim}-dimensional, got shape {a.shape}")
    if a.dtype.kind == "u" and a.size and int(a.max()) > np.iinfo(np.int64).max:
        raise err(f"{name} holds {int(a.max())}, too large")
    return np.ascontiguousarray(a, dtype=np.int64)


def as_float(
    name: str, x: Any, *, length: int | None = None, model: bool = False
) -> NDArray[np.float64]:
    """``x`` as a C-contiguous 1-d float64 array (of ``length`` entries when given)."""
    err = _error(model)
    try:
        a = np.ascontiguousarray(x, dtype=np.float64)
    except (TypeError, ValueError, OverflowError) as e:
        raise err(f"{name} is not an array of numbers: {e}") from None
    if a.ndim != 1:
        raise err(f"{name} must be 1-dimensional, got shape {a.shape}")
    if length is not None and a.shape[0] != length:
        raise err(f"{name} has length {a.shape[0]}, expected {length}")
    return a


def as_mask(name: str, x: Any, length: int) -> NDArray[np.bool_]:
    """``x`` as a C-contiguous bool mask of ``length`` entries (0/1 integers accepted)."""
    a = np.asarray(x)
    if a.dtype != np.bool_:
        if a.dtype.kind in "iu" and a.size and not np.isin(a, (0, 1)).all():
            bad = a[~np.isin(a, (0, 1))][0]
            raise InvalidArgumentError(f"{name} must be a boolean mask, got the value {bad}")
        if a.dtype.kind not in "iu" and not (a.size == 0 and a.dtype.kind == "f"):
            raise InvalidArgumentError(f"{name} must be a boolean mask, got dtype {a.dtype}")
        a = a.astype(np.bool_)
    if a.ndim != 1 or a.shape[0] != length:
        raise InvalidArgumentError(f"{name} has shape {a.shape}, expected ({length},)")
    return np.ascontiguousarray(a)
