"""One controller TD3 update: our loss modules and optimizers, and TorchRL's ``TD3Loss``, against the same math in
plain PyTorch.

All sides use the same networks (copies of the Ant recipe's controller: actor 300-300 on (s̄, g), twin critics),
the same batch (128 by default) and HRAC's TD3 update (target smoothing noise 0.2 clipped at 0.5, in action
units as the recipe's loss takes them, on ±30 actions; smooth-L1 critic
loss, actor step every iteration, Polyak τ = 0.005). Ours is ``hrlfd.training.controller_td3_step``
(``ControllerTD3Loss`` on a TensorDict, with the numerics guard, fused Adam); the plain one is a function on
tensors (Adam, one fused ``lerp`` for the targets); TorchRL's is ``torchrl.objectives.TD3Loss`` (vmapped twin
critics, functional parameters) with TorchRL's ``SoftUpdate`` and the plain side's Adam. Target: ours ≤ 1.3×
plain. Figures: ``docs/results/micro_benchmarks.md``.

    python benchmarks/td3_update_speed.py [--batch 128] [--iters 300] [--reps 5]
"""

from __future__ import annotations

import argparse
import copy
import statistics
import time

import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch.nn import functional as F
from torchrl.objectives import SoftUpdate, TD3Loss, ValueEstimators

from hrlfd.agents.continuous import make_losses, make_optimizers
from hrlfd.registry import build_config, recipe_module
from hrlfd.training import controller_td3_step

A_MAX = 30.0  # the Ant's action limit


def random_batch(n: int, obs_dim: int = 30, act_dim: int = 8) -> TensorDict:
    return TensorDict(
        {
            "observation": torch.randn(n, obs_dim),
            "subgoal": torch.randn(n, 2) * 5,
            "action": torch.rand(n, act_dim) * 60 - 30,
            ("next", "observation"): torch.randn(n, obs_dim),
            ("next", "subgoal"): torch.randn(n, 2) * 5,
            ("next", "intrinsic_reward"): -torch.rand(n, 1) * 10,
            ("next", "done"): torch.zeros(n, 1, dtype=torch.bool),
            ("next", "terminated"): torch.zeros(n, 1, dtype=torch.bool),
            ("next", "replan"): torch.zeros(n, 1, dtype=torch.bool),
        },
        batch_size=[n],
    )


class PlainTD3:
    """TD3 (Fujimoto et al. 2018) on tensors, CleanRL-style, with the recipe's hyper-parameters."""

    def __init__(self, actor, critics, cfg) -> None:
        self.actor, self.q1, self.q2 = actor, critics[0], critics[1]
        self.actor_t, self.q1_t, self.q2_t = (
            copy.deepcopy(m).requires_grad_(False) for m in (actor, *critics)
        )
        self.opt_a = torch.optim.Adam(actor.parameters(), lr=cfg.ctrl_lr_actor)
        self.opt_q = torch.optim.Adam(
            [*self.q1.parameters(), *self.q2.parameters()],
            lr=cfg.ctrl_lr_critic,
            weight_decay=cfg.ctrl_weight_decay,
        )
        self.gamma, self.tau = cfg.ctrl_gamma, cfg.ctrl_tau
        self.noise, self.clip, self.a_max = cfg.ctrl_policy_noise, cfg.ctrl_noise_clip, A_MAX
        self.online = [*actor.parameters(), *self.q1.parameters(), *self.q2.parameters()]
        self.target = [*self.actor_t.parameters(), *self.q1_t.parameters(), *self.q2_t.parameters()]

    def update(self, s, g, a, r, s2, g2, d) -> None:
        with torch.no_grad():
            eps = (torch.randn_like(a) * self.noise).clamp(-self.clip, self.clip)
            a2 = (self.actor_t(s2, g2) + eps).clamp(-self.a_max, self.a_max)
            q_t = torch.min(self.q1_t(s2, g2, a2), self.q2_t(s2, g2, a2))
            y = r + self.gamma * (1 - d) * q_t
        q_loss = F.smooth_l1_loss(self.q1(s, g, a), y) + F.smooth_l1_loss(self.q2(s, g, a), y)
        self.opt_q.zero_grad(set_to_none=True)
        q_loss.backward()
        self.opt_q.step()
        a_loss = -self.q1(s, g, self.actor(s, g)).mean()
        self.opt_a.zero_grad(set_to_none=True)
        a_loss.backward()
        self.opt_a.step()
        torch._foreach_lerp_(self.target, self.online, self.tau)
        q_loss.item(), a_loss.item()  # the host syncs a logging loop makes


class TorchRLTD3:
    """TorchRL's ``TD3Loss`` on the same actor and critic (it stacks the critic's parameters for its twin Q),
    keys mapped onto our batch, TD(0) targets, ``SoftUpdate``; Adam as :class:`PlainTD3`."""

    def __init__(self, actor, critic, cfg) -> None:
        self.loss = TD3Loss(
            TensorDictModule(actor, in_keys=["observation", "subgoal"], out_keys=["action"]),
            TensorDictModule(
                critic, in_keys=["observation", "subgoal", "action"], out_keys=["state_action_value"]
            ),
            bounds=(-A_MAX, A_MAX),
            num_qvalue_nets=2,
            policy_noise=cfg.ctrl_policy_noise,
            noise_clip=cfg.ctrl_noise_clip,
            loss_function="smooth_l1",
        )
        self.loss.set_keys(reward="intrinsic_reward")
        self.loss.make_value_estimator(ValueEstimators.TD0, gamma=cfg.ctrl_gamma)
        self.target = SoftUpdate(self.loss, tau=cfg.ctrl_tau)
        self.opt_a = torch.optim.Adam(self.loss.actor_network_params.values(True, True), lr=cfg.ctrl_lr_actor)
        self.opt_q = torch.optim.Adam(
            self.loss.qvalue_network_params.values(True, True),
            lr=cfg.ctrl_lr_critic,
            weight_decay=cfg.ctrl_weight_decay,
        )

    def update(self, batch: TensorDict) -> None:
        q_loss, _ = self.loss.value_loss(batch)
        self.opt_q.zero_grad(set_to_none=True)
        q_loss.backward()
        self.opt_q.step()
        a_loss, _ = self.loss.actor_loss(batch)
        self.opt_a.zero_grad(set_to_none=True)
        a_loss.backward()
        self.opt_a.step()
        self.target.step()
        q_loss.item(), a_loss.item()  # the host syncs a logging loop makes


def _time(fn, iters: int) -> float:
    fn()
    t = time.perf_counter()
    for _ in range(iters):
        fn()
    return (time.perf_counter() - t) / iters


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--batch", type=int, default=128)
    p.add_argument("--iters", type=int, default=300)
    p.add_argument("--reps", type=int, default=5)
    p.add_argument("--threads", type=int, default=1)
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    cfg = build_config("ant_maze", ["algo=hrac", "logger=none", "device=cpu"])
    recipe, cpu = recipe_module("ant_maze"), torch.device("cpu")
    agent = recipe.make_agent(cfg, cpu)
    losses = make_losses(cfg, agent, None, cpu)
    opts = make_optimizers(cfg, losses)
    plain_agent = recipe.make_agent(cfg, cpu)
    plain = PlainTD3(plain_agent.ctrl_actor, plain_agent.ctrl_critics, cfg)
    torchrl_agent = recipe.make_agent(cfg, cpu)
    torchrl = TorchRLTD3(torchrl_agent.ctrl_actor, torchrl_agent.ctrl_critics[0], cfg)
    batch = random_batch(args.batch)
    # the plain side gets the same inputs as tensors
    s, g, a = batch["observation"], batch["subgoal"], batch["action"]
    r, s2, g2 = batch["next", "intrinsic_reward"], batch["next", "observation"], batch["next", "subgoal"]
    d = batch["next", "done"].float()

    ours_t, plain_t, torchrl_t = [], [], []
    for _ in range(args.reps):  # interleaved, so a busy machine slows all alike
        ours_t.append(
            _time(lambda: controller_td3_step(losses, opts, batch, cfg.ctrl_tau, "bench"), args.iters)
        )
        plain_t.append(_time(lambda: plain.update(s, g, a, r, s2, g2, d), args.iters))
        torchrl_t.append(_time(lambda: torchrl.update(batch), args.iters))
    ours, base, trl = (statistics.median(t) for t in (ours_t, plain_t, torchrl_t))
    print(
        f"batch {args.batch}, hidden {cfg.hidden}, {args.threads} thread(s), median of {args.reps}×{args.iters}"
    )
    print(f"ours  (ControllerTD3Loss + guard): {ours * 1e3:.2f} ms/update")
    print(f"plain PyTorch TD3:                 {base * 1e3:.2f} ms/update")
    print(f"TorchRL TD3Loss + SoftUpdate:      {trl * 1e3:.2f} ms/update")
    print(f"ratio ours / plain: {ours / base:.3f}  (target ≤ 1.3)")
    print(f"ratio TorchRL / plain: {trl / base:.3f}")


if __name__ == "__main__":
    main()
