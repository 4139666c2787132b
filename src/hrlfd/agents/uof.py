"""UOF (Yang et al. 2021), a baseline of HRLfD-RbRS, on the Maze: options over the demo's waypoints.

The high level is a discrete twin Q over M options, option o meaning "reach waypoint w_o" (the demo's subgoals at
t = 0, k, 2k, …, repeats dropped, the goal last: :func:`hrlfd.agents.a2.maze_waypoints`), learnt by intra-option
Q-learning from every primitive step (:class:`~hrlfd.losses.uof.UOFOptionLoss`) and acting ε-greedy
(:class:`~hrlfd.modules.options.OptionStep`), except in the episodes that follow the demonstrated order 0, 1, …,
M − 1, whose steps enter the same buffer as if chosen. An option ends on reaching its waypoint's cell, after
``uof_option_steps`` steps, or with the episode (:class:`~hrlfd.transforms.options.OptionTermination`). The controller is the A2C
controller on (s, w_o), rewarded 1 on reaching w_o, with UOF's auto-adjusting exploration per option (AAES:
uniform moves at ε_max(1 − sr_o), :class:`~hrlfd.modules.exploration.AdaptiveExploration`). Ours: the options
taken from the demo, their time-out (2k: k steps between the demo's waypoints leave no slack for the Maze's 25 %
random moves), the task's reward for the options (UOF: −1/0), ε's decay scaled to the budget, success rates
from the training batches, no hindsight relabelling (the controller learns on-policy).
"""

from __future__ import annotations

import dataclasses
import math

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictSequential
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

from hrlfd.agents.a2 import maze_waypoints
from hrlfd.losses.uof import UOFOptionLoss, option_epsilon
from hrlfd.modules.exploration import AdaptiveExploration
from hrlfd.modules.networks import mlp
from hrlfd.modules.options import OptionStep
from hrlfd.numerics import check_loss
from hrlfd.training import adam, optimizer_step
from hrlfd.transforms.options import OptionTermination


def maze_option_termination(cfg, evaluate: bool = False) -> OptionTermination:
    """Options end in their waypoint's cell (∞-norm ≤ 0.5) or after ``uof_option_steps`` steps; no demonstrated
    order at evaluation."""
    fraction = 0.0 if evaluate else cfg.uof_demo_fraction
    return OptionTermination(
        2, radius=0.5, max_steps=cfg.uof_option_steps, norm="inf", demo_fraction=fraction
    )


def with_options(cfg, agent, waypoints: torch.Tensor) -> tuple:
    """(the agent with UOF's policies, the option loss): training = option step (ε-greedy / demonstrated order),
    controller, AAES; evaluation = greedy option step, controller."""
    device = next(agent.ctrl_net.parameters()).device
    m = int(waypoints.shape[0])
    loss = UOFOptionLoss([mlp(2, m, cfg.hidden), mlp(2, m, cfg.hidden)], gamma=cfg.uof_gamma, input_dim=2).to(
        device
    )
    explore = AdaptiveExploration(
        m, eps_max=cfg.uof_aaes_eps, sigma_max=0.0, tau=cfg.uof_aaes_tau, n_actions=4, index_key="option"
    ).to(device)
    return option_policies(agent, loss, waypoints.to(device), explore, input_dim=2), loss


def option_policies(agent, loss: UOFOptionLoss, waypoints: torch.Tensor, explore, **step_kwargs):
    """``agent`` with UOF's policies over ``loss``'s first option-value net: training = option step (ε-greedy /
    demonstrated order), controller, ``explore``; evaluation = greedy option step, controller."""
    act = OptionStep(loss.q_nets[0], waypoints, **step_kwargs)
    greedy = OptionStep(loss.q_nets[0], waypoints, greedy=True, **step_kwargs)
    greedy.waypoints = act.waypoints  # one tensor: loading the saved policy fills the evaluation policy's too
    return dataclasses.replace(
        agent,
        policy=TensorDictSequential(act, agent.controller, explore),
        eval_policy=TensorDictSequential(greedy, agent.controller),
    )


def option_transitions(batch: TensorDictBase, goal_key: str | None = None) -> TensorDict:
    """Every primitive step of a batch as an option transition (s, o, r, s', c = ¬replan', d), flattened; with
    ``goal_key`` the task's goal at both ends too (what the option values read beside s)."""
    data = {
        "observation": batch["observation"],
        "option": batch["option"],
        ("next", "observation"): batch["next", "observation"],
        ("next", "reward"): batch["next", "reward"],
        ("next", "replan"): batch["next", "replan"],
        ("next", "terminated"): batch["next", "terminated"],
    }
    if goal_key is not None:
        data[goal_key], data["next", goal_key] = batch[goal_key], batch["next", goal_key]
    return TensorDict(data, batch_size=batch.batch_size).reshape(-1)


class UOFMethod:
    """UOF inside the Maze recipe: the options, the training envs' option termination, the agent's policies, the
    option values' loss, optimizer and buffer, and what each batch teaches beyond the controller's A2C."""

    goal_key: str | None = None  # the task's goal the option values read (none on the Maze)

    def __init__(self, cfg, agent, demo, device) -> None:
        self.cfg, self.waypoints = cfg, maze_waypoints(demo, cfg.k)
        self.agent, self.loss = with_options(cfg, agent, self.waypoints)
        self._buffers(cfg, device)

    def _buffers(self, cfg, device) -> None:
        """The option values' optimizer and buffer, and the episode count ε decays over."""
        self.opt = adam(self.loss.q_nets.parameters(), lr=cfg.uof_lr)
        self.rb = TensorDictReplayBuffer(
            storage=LazyTensorStorage(cfg.uof_buffer, device=device), batch_size=cfg.uof_batch
        )
        self.episodes = 0

    def schedule(self) -> OptionTermination:
        return maze_option_termination(self.cfg)

    def modules(self) -> dict:
        return {"option_loss": self.loss}

    def buffers(self) -> dict:
        return {"option_buffer": self.rb}

    def optimizers(self) -> dict:
        return {"options": self.opt}

    def state_dict(self) -> dict:
        return {"episodes": self.episodes}

    def load_state_dict(self, state: dict) -> None:
        self.episodes = int(state["episodes"])

    def learn(self, batch: TensorDictBase, frames_before: int, frames: int, where: str) -> dict[str, float]:
        """Store the batch's steps, take the option updates its frames owe, then ε and AAES's success rates."""
        cfg = self.cfg
        self.rb.extend(option_transitions(batch, self.goal_key))
        rate = cfg.uof_updates_per_episode / cfg.max_steps
        owed = math.floor(frames * rate + 1e-9) - math.floor(frames_before * rate + 1e-9)
        out: dict[str, float] = {}
        for _ in range(owed):
            td = self.loss(self.rb.sample())
            loss = td["loss_options"]
            out = {"loss_options": check_loss("loss_options", loss.item(), where)}
            optimizer_step(self.opt, loss, self.loss.q_nets.parameters(), "loss_options", where)
            self.loss.update_targets(cfg.uof_tau)
        self.episodes += int(batch["next", "done"].sum())
        eps = option_epsilon(self.episodes, cfg.uof_eps_start, cfg.uof_eps_end, cfg.uof_eps_decay_episodes)
        self.agent.policy[0].epsilon.fill_(eps)
        index, reached = option_attempts(batch)
        explore = self.agent.policy[-1]
        explore.update(index, reached)
        return {**out, "option_epsilon": eps, "subtask_success": float(explore.success.mean())}


def option_attempts(batch: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
    """(option, reached) of every option that ended in ``batch``."""
    end = batch["next", "replan"].reshape(-1)
    return batch["option"].reshape(-1)[end], batch["next", "option_reached"].reshape(-1)[end]


__all__ = [
    "UOFMethod",
    "maze_option_termination",
    "option_attempts",
    "option_policies",
    "option_transitions",
    "with_options",
]
