"""Both levels' TD3 losses under ``torch.compile``, and on CUDA as CUDA graphs (``compile=`` / ``cudagraphs=``).

The math is unchanged: :meth:`value_loss` and :meth:`actor_loss` of each loss module are replaced by their
compiled versions (inductor), as TorchRL's ``sota-implementations/td3`` compiles its update. With ``cudagraphs``
the mode is ``"reduce-overhead"``: inductor records the compiled forward and backward as CUDA graphs and replays
them, which removes the per-kernel launch cost that dominates small MLP updates on a GPU. The optimizer steps,
the non-finite guards and the off-policy correction stay eager, between the graphs. Each call of a compiled
:meth:`value_loss` opens a new step (``torch.compiler.cudagraph_mark_step_begin``): the previous update's outputs,
already read by then, may be overwritten by the replay.

On the CPU, compilation was measured not to pay for these networks (``docs/results/micro_benchmarks.md``).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from functools import wraps

import torch
import torch._inductor.config

from hrlfd.errors import HrlfdError


def _new_step(fn: Callable) -> Callable:
    @wraps(fn)
    def call(*args, **kwargs):
        torch.compiler.cudagraph_mark_step_begin()
        return fn(*args, **kwargs)

    return call


def compile_losses(losses: Iterable[torch.nn.Module], device: torch.device, cudagraphs: bool = False) -> None:
    """Replace each loss's ``value_loss`` and ``actor_loss`` with ``torch.compile``'d versions, in place; with
    ``cudagraphs`` (CUDA only) in mode ``"reduce-overhead"``."""
    if cudagraphs and torch.device(device).type != "cuda":
        raise HrlfdError(f"cudagraphs=true needs a CUDA device; the run's device is {device}")
    mode = "reduce-overhead" if cudagraphs else None
    torch._inductor.config.fallback_random = True  # TD3's target noise: eager's random stream, not inductor's
    for loss in losses:
        value_loss = torch.compile(loss.value_loss, mode=mode)
        loss.value_loss = _new_step(value_loss) if cudagraphs else value_loss
        loss.actor_loss = torch.compile(loss.actor_loss, mode=mode)
