"""Array namespace: the few numeric operations predicates need, for numpy and for torch.

Predicates are written once against :class:`Ops`; :func:`namespace` picks the numpy or torch
implementation from the type of the robot-state arrays. torch is imported only when a tensor is
passed (detected by module name, so importing this module never imports torch).
"""

from __future__ import annotations

from typing import Any

import numpy as np

#: Added under square roots so that distances have a finite gradient at zero (bias <= 1e-6 m).
EPS = 1e-12


class Ops:
    """Numpy implementation; :class:`_TorchOps` overrides what differs."""

    name = "numpy"

    def const(self, value: Any, like: Any) -> Any:
        """``value`` as an array of ``like``'s float type (and device)."""
        return np.asarray(value, dtype=np.result_type(np.asarray(like).dtype, np.float64))

    def sqrt(self, x: Any) -> Any:
        return np.sqrt(x)

    def abs(self, x: Any) -> Any:
        return np.abs(x)

    def minimum(self, a: Any, b: Any) -> Any:
        return np.minimum(a, b)

    def maximum(self, a: Any, b: Any) -> Any:
        return np.maximum(a, b)

    def sum_last(self, x: Any) -> Any:
        return np.sum(x, axis=-1)

    def zeros_like(self, x: Any) -> Any:
        return np.zeros_like(np.asarray(x, dtype=float))

    def norm(self, x: Any) -> Any:
        """Euclidean norm over the last axis, ``sqrt(sum x^2 + EPS)``. ``(..., k) -> (...)``."""
        return self.sqrt(self.sum_last(x * x) + EPS)


class _TorchOps(Ops):
    name = "torch"

    def __init__(self) -> None:
        import torch

        self.torch = torch

    def const(self, value: Any, like: Any) -> Any:
        return self.torch.as_tensor(value, dtype=like.dtype, device=like.device)

    def sqrt(self, x: Any) -> Any:
        return self.torch.sqrt(x)

    def abs(self, x: Any) -> Any:
        return self.torch.abs(x)

    def minimum(self, a: Any, b: Any) -> Any:
        return self.torch.minimum(a, b)

    def maximum(self, a: Any, b: Any) -> Any:
        return self.torch.maximum(a, b)

    def sum_last(self, x: Any) -> Any:
        return self.torch.sum(x, dim=-1)

    def zeros_like(self, x: Any) -> Any:
        return self.torch.zeros_like(x)


_NUMPY = Ops()
_TORCH: list[_TorchOps] = []


def is_tensor(x: Any) -> bool:
    """True for a torch tensor, without importing torch."""
    return type(x).__module__.startswith("torch")


def namespace(*arrays: Any) -> Ops:
    """The ops for ``arrays``: torch if any is a tensor, numpy otherwise."""
    if any(is_tensor(a) for a in arrays):
        if not _TORCH:
            _TORCH.append(_TorchOps())
        return _TORCH[0]
    return _NUMPY
