"""Lazy import of torch, the optional dependency of training, export and ``.pt`` checkpoints."""

from __future__ import annotations

import importlib
from types import ModuleType

from apmdp.errors import MissingDependencyError

__all__ = ["INSTALL_HINT", "require_torch"]

#: How to install torch (training, ``apmdp lang train``, export, ``.pt`` checkpoints).
INSTALL_HINT = "pip install 'apmdp[train]'"


def require_torch(what: str = "training a language model") -> ModuleType:
    """Import torch, or explain how to install it.

    Args:
        what: what needs torch, for the message (``"loading the checkpoint 'm.pt'"``).

    Returns:
        The torch module.

    Raises:
        MissingDependencyError: torch is not installed.
    """
    try:
        return importlib.import_module("torch")
    except ImportError as exc:
        raise MissingDependencyError(
            f"{what} needs PyTorch, which is not installed ({exc}); install it with "
            f"`{INSTALL_HINT}` (translating with the shipped model needs only "
            "`pip install 'apmdp[lang]'`)"
        ) from exc
