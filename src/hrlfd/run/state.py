"""The part of a run's checkpointed state that both recipes share, as functions over the recipe object (no base
class): the networks by their checkpoint names, optimizers, ψ's graph, counters, the running means, the last
evaluation, the evaluation env's and the collector's runtime state, and the global RNG states last."""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import torch

from hrlfd.checkpoint import (
    collector_state,
    env_runtime_state,
    load_env_runtime_state,
    rng_state,
    set_rng_state,
)
from hrlfd.numerics import check_params


def recipe_modules(losses: Any, agent: Any) -> dict[str, torch.nn.Module]:
    """The modules a checkpoint stores, by their names in it (the losses hold the target networks)."""
    return {
        "manager_loss": losses.manager,
        "controller_loss": losses.controller,
        "adjacency_network": agent.psi,
        "policy": agent.policy,
    }


def run_state(recipe: Any, collector=None, **extra: Any) -> dict[str, Any]:
    """Everything a resume needs: the shared entries, the family's ``extra`` ones, then the RNG states."""
    return {
        "recipe": recipe.cfg.recipe,
        "config": dataclasses.asdict(recipe.cfg),
        "phase": recipe.phase,
        "frames": recipe.frames,
        "next_eval": recipe.next_eval,
        "next_checkpoint": recipe.checkpointer.next_at,
        "wall_s": recipe.wall_s(),
        "modules": {k: m.state_dict() for k, m in recipe.modules().items()},
        "optimizers": {k: o.state_dict() for k, o in recipe.opts.items()},
        "graph": recipe.graph.state_dict(),
        "means": recipe.means.state_dict(),
        "last_eval": recipe.last_eval,
        "eval_env": env_runtime_state(recipe.eval_env),
        "collector": None if collector is None else {**collector_state(collector), "rng": rng_state()},
        **extra,
        "rng": rng_state(),
    }


def checked_state(recipe: Any, collector=None) -> dict[str, Any]:
    """The recipe's state after the numerics guard has checked every parameter."""
    check_params(recipe.modules(), f"frame {recipe.frames} (checkpoint)")
    return recipe.state_dict(collector)


def load_run_state(recipe: Any, state: dict[str, Any]) -> None:
    """Restore the shared entries (the family's own first, by the caller), the RNG states last; the collector's
    entry waits in ``recipe.saved_collector`` for the collector the loop builds."""
    for k, m in recipe.modules().items():
        m.load_state_dict(state["modules"][k])
    for k, o in recipe.opts.items():
        o.load_state_dict(state["optimizers"][k])
    recipe.graph.load_state_dict(state["graph"])
    recipe.means.load_state_dict(state["means"])
    recipe.phase, recipe.frames, recipe.next_eval = state["phase"], state["frames"], state["next_eval"]
    recipe.wall_before, recipe.last_eval = state["wall_s"], state["last_eval"]
    load_env_runtime_state(recipe.eval_env, state["eval_env"])
    set_rng_state(state["rng"])
    recipe.saved_collector, recipe.t0 = state["collector"], time.perf_counter()


def run_phase(
    recipe: Any, collector, on_batch, *, sync_weights: bool = True, keep_open: bool = False
) -> None:
    """A phase of the loop: every batch of ``collector`` (timed) through ``on_batch``, then the batch boundary
    (checkpoint, signal stop) and, with ``sync_weights``, the policy's weights to the collector's workers.

    ``keep_open`` (a ``RayCollector``, for :func:`hrlfd.training.carry_into_phase`): the phase ends after the batch
    that reaches the collector's ``total_frames``, before its iterator shuts the remote actors down; otherwise the
    collector is closed at the end."""
    from hrlfd.run.logging import timed_batches
    from hrlfd.training import close_collector

    for batch in timed_batches(collector):
        on_batch(batch)
        recipe._boundary(collector)
        if sync_weights:
            collector.update_policy_weights_()
        if keep_open and collector.collected_frames >= collector.total_frames:
            return
    close_collector(collector)


def finish_run(recipe: Any) -> None:
    """The end of a run: a final evaluation unless the last batch just had one, then the final checkpoint."""
    cfg = recipe.cfg
    if recipe.last_eval is None or recipe.frames > recipe.next_eval - cfg.eval_every:
        recipe._evaluate()
    recipe.phase = "done"
    recipe.checkpointer.final(recipe.frames, checked_state(recipe), recipe.buffers())
