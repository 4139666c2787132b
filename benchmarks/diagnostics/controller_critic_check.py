"""Does the controller's TD3 critic diverge on a run's own data? Re-fit fresh critics to its saved buffer.

For a continuous run (Ant or Meta-World) with a checkpoint: load its low-level replay buffer and its controller
actor π_l, then fit two fresh twin critics by TD3's target alone (no actor step, π_l fixed):

    y = r^l + γ_l · min_i Q'_i(s̄', g', clip(π_l(s̄', g') + clip(ε, ±c)))

once with the run's critic architecture made plain (HRAC's ``Linear–ReLU`` MLP) and once with ``Linear–LayerNorm–
ReLU`` (``ctrl_critic_layer_norm``). π_l is fixed, so Q^π of every stored (s, g, a) lies in
[min r^l / (1 − γ_l), 0]; a fit whose mean Q leaves that interval has diverged. Prints the mean Q every
``--updates / 10`` updates and that bound. A diagnostic: it reads one run's checkpoint once and asserts nothing.

    python benchmarks/diagnostics/controller_critic_check.py runs/mwl/runs/drawer_open-rbrs-q1-s0 --updates 40000
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import torch

from hrlfd.checkpoint import load_checkpoint
from hrlfd.evaluate import load_run_agent
from hrlfd.registry import recipe_module
from hrlfd.run.directory import load_config


def fit(recipe, cfg, actor, buffer, layer_norm: bool, updates: int, seed: int) -> list[tuple[int, float]]:
    """Mean Q of the training batch every ``updates // 10`` updates of fresh critics under the fixed ``actor``.

    The critics, the loss and the optimiser are the run's own (the recipe's ``make_agent``, the continuous family's
    ``make_losses`` and ``make_optimizers``) with ``ctrl_critic_layer_norm=layer_norm``; only the critic step is
    taken."""
    from hrlfd.agents.continuous import make_losses, make_optimizers

    torch.manual_seed(seed)
    cfg = dataclasses.replace(cfg, ctrl_critic_layer_norm=layer_norm, eta_reachability=0.0, shaping=0.0)
    agent = recipe.make_agent(cfg, torch.device("cpu"))
    agent.ctrl_actor.load_state_dict(actor.state_dict())  # before make_losses copies it into the target
    losses = make_losses(cfg, agent, None, "cpu")
    loss, opt = losses.controller, make_optimizers(cfg, losses)["ctrl_critic"]
    trace = []
    for i in range(1, updates + 1):
        q_loss, meta = loss.value_loss(buffer.sample())
        opt.zero_grad(set_to_none=True)
        q_loss.backward()
        opt.step()
        loss.update_targets(cfg.ctrl_tau)
        if i % max(updates // 10, 1) == 0:
            trace.append((i, float(meta["pred_value"])))
    return trace


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--updates", type=int, default=40_000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    torch.set_num_threads(1)
    from hrlfd.agents.continuous import make_buffers

    recipe = recipe_module(load_config(args.run_dir)["recipe"])
    cfg, agent = load_run_agent(recipe, args.run_dir)
    buffer = make_buffers(cfg, torch.device("cpu"))["ll_buffer"]
    load_checkpoint(args.run_dir, {"ll_buffer": buffer})
    reward = buffer[:]["next", "intrinsic_reward"]
    bound = float(reward.min()) / (1 - cfg.ctrl_gamma)
    print(
        f"{args.run_dir}: {len(buffer)} transitions, r^l mean {float(reward.mean()):.3f} min {float(reward.min()):.3f};"
        f" Q^π lies in [{bound:.1f}, 0]"
    )
    actor = agent.ctrl_actor.requires_grad_(False)
    for layer_norm in (False, True):
        start = time.perf_counter()
        trace = fit(recipe, cfg, actor, buffer, layer_norm, args.updates, args.seed)
        name = "LayerNorm" if layer_norm else "plain    "
        steps = "  ".join(f"{i // 1000}k: {q:.1f}" for i, q in trace)
        out = "DIVERGED" if min(q for _, q in trace) < bound else "within the bound"
        print(f"{name} mean Q  {steps}  ({out}; {time.perf_counter() - start:.0f} s)", flush=True)


if __name__ == "__main__":
    main()
