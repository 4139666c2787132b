"""Numerics guard: a non-finite loss, gradient or parameter stops the run, naming the term and the step.

Checks are placed where a value is already synchronised to the host (the logged ``loss.item()``) or cost one
fused reduction (``torch._foreach_norm`` over a parameter group), so the guard adds one host sync per update.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import torch

from hrlfd.errors import NonFiniteError

__all__ = ["NonFiniteError", "check_grads", "check_loss", "check_params"]


def check_loss(name: str, value: float, where: str) -> float:
    """``value`` is a host float (the logged loss); raises :class:`NonFiniteError` if it is not finite."""
    if not math.isfinite(value):
        raise NonFiniteError(f"non-finite {name} ({value}) at {where}")
    return value


def _all_finite(tensors: list[torch.Tensor]) -> bool:
    if not tensors:
        return True
    norms = torch._foreach_norm(tensors)
    return bool(torch.isfinite(torch.stack(norms)).all())


def check_grads(name: str, params: Iterable[torch.nn.Parameter], where: str) -> None:
    """The gradients of ``params`` (after ``backward``, before ``step``) are finite."""
    grads = [p.grad for p in params if p.grad is not None]
    if not _all_finite(grads):
        raise NonFiniteError(f"non-finite gradient of {name} at {where}")


def check_params(modules: dict[str, torch.nn.Module], where: str) -> None:
    """Every parameter and buffer of every module is finite."""
    for name, module in modules.items():
        tensors = [t for t in (*module.parameters(), *module.buffers()) if t.is_floating_point()]
        if not _all_finite(tensors):
            raise NonFiniteError(f"non-finite parameter in {name} at {where}")
