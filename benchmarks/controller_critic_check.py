"""Does the controller's TD3 critic diverge on a run's own data? Re-fit fresh critics to its saved buffer.

For a continuous run (Ant or Meta-World) with a checkpoint: load its low-level replay buffer and its controller
actor π_l, then fit two fresh twin critics by TD3's target alone (no actor step, π_l fixed):

    y = r^l + γ_l · min_i Q'_i(s̄', g', clip(π_l(s̄', g') + clip(ε, ±c)))

once with the run's critic architecture made plain (HRAC's ``Linear–ReLU`` MLP) and once with ``Linear–LayerNorm–
ReLU`` (``ctrl_critic_layer_norm``). π_l is fixed, so Q^π of every stored (s, g, a) lies in
[min r^l / (1 − γ_l), 0]; a fit whose mean Q leaves that interval has diverged. Prints the mean Q every
``--updates / 10`` updates and that bound. It asserts nothing: it measures.

    python benchmarks/controller_critic_check.py runs/mwl/runs/drawer_open-rbrs-q1-s0 --updates 40000
"""

from __future__ import annotations

import argparse
import importlib
import time
from pathlib import Path

import torch

from hrlfd.checkpoint import load_checkpoint
from hrlfd.losses.controller_td3 import ControllerTD3Loss
from hrlfd.modules.masking import MaskedObservation
from hrlfd.modules.networks import ScaledInput, mlp
from hrlfd.runs import load_config


def fit(cfg, actor, buffer, layer_norm: bool, updates: int, seed: int) -> list[tuple[int, float]]:
    """Mean Q of the training batch every ``updates // 10`` updates of fresh critics under the fixed ``actor``."""
    task = cfg.task
    torch.manual_seed(seed)
    scale = torch.full((task.goal_dim,), cfg.subgoal_scale)

    def critic() -> torch.nn.Module:
        net = mlp(task.obs_dim + task.goal_dim + task.action_dim, 1, cfg.hidden, layer_norm=layer_norm)
        if cfg.subgoal_input_norm:
            net = ScaledInput(net, scale, 1, first=1)
        return MaskedObservation(net, task.n_masked)

    a_max = torch.full((task.action_dim,), float(task.action_limit))
    loss = ControllerTD3Loss(
        actor,
        [critic(), critic()],
        action_low=-a_max,
        action_high=a_max,
        gamma=cfg.ctrl_gamma,
        policy_noise=cfg.ctrl_policy_noise,
        noise_clip=cfg.ctrl_noise_clip,
        loss_function="smooth_l1",
    )
    if cfg.time_limit_terminal:
        loss.set_keys(terminated="done")
    opt = torch.optim.Adam(
        loss.critic_parameters(), lr=cfg.ctrl_lr_critic, weight_decay=cfg.ctrl_weight_decay
    )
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
    from hrlfd.recipes.ant_common import make_buffers

    recipe = importlib.import_module(f"hrlfd.recipes.{load_config(args.run_dir)['recipe']}")
    cfg, agent = recipe.load_agent(args.run_dir)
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
        trace = fit(cfg, actor, buffer, layer_norm, args.updates, args.seed)
        name = "LayerNorm" if layer_norm else "plain    "
        steps = "  ".join(f"{i // 1000}k: {q:.1f}" for i, q in trace)
        out = "DIVERGED" if min(q for _, q in trace) < bound else "within the bound"
        print(f"{name} mean Q  {steps}  ({out}; {time.perf_counter() - start:.0f} s)", flush=True)


if __name__ == "__main__":
    main()
