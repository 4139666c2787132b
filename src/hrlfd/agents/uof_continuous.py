r"""UOF (Yang et al. 2021), a baseline of HRLfD-RbRS, on the continuous tasks (Ant Maze, door-open, drawer-open).

As on the Maze (:mod:`hrlfd.agents.uof`): the manager is a discrete twin Q over M options, option o meaning
"reach waypoint w_o", learnt by intra-option Q-learning from every primitive step
(:class:`~hrlfd.losses.uof.UOFOptionLoss`), ε-greedy with ε decaying exponentially, except in the share
``uof_demo_fraction`` of the episodes that follow the demonstrated order 0, 1, …, M − 1 and enter the same buffer
as if chosen. The option values read the state and the task's goal (UOF's high level sees state ⊕ desired goal:
Ant Maze's G; Meta-World's goal is inside its observation). An option ends within ρ (``waypoint_radius``) of its
waypoint, after ``uof_option_steps`` steps, or with the episode
(:class:`~hrlfd.transforms.options.OptionTermination`, relative subgoals moved by HIRO's goal transition).

The options are A²'s waypoints (:func:`hrlfd.agents.a2_continuous.continuous_waypoints`): the demo's subgoals at
its manager steps, then the task's goal read from the env at each reset, on Meta-World placed at each variation's
object. The TD3 controller pursues w_o − φ(s) with HRAC's reward −‖w_o − φ(s′)‖, its target ending with the
option, and explores by UOF's AAES (uniform actions at 0.2(1 − sr_o), else Gaussian noise 0.05(1 − sr_o) of the
action range). **Hindsight relabelling** (UOF's, through TorchRL's
:class:`~torchrl.data.HERReplayBuffer`): a share ``uof_her_ratio`` of every sampled batch of the controller gets
as its goal a position achieved later in the same option segment ("future"), rewards and relative subgoals
recomputed. Ours: the options from the demo (UOF's are hand-made subtasks), the task's reward for the options
(UOF: −1/0), HRAC's dense reward for the controller (UOF: −1/0 at a 2 cm threshold), the segments cut at every
collector batch's end as well (the buffer holds the batch's envs one after another).
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import HERReplayBuffer, LazyTensorStorage

from hrlfd.agents.a2_continuous import continuous_waypoints
from hrlfd.agents.uof import UOFMethod, option_policies
from hrlfd.data.buffers import low_level_transitions
from hrlfd.losses.uof import UOFOptionLoss
from hrlfd.modules.exploration import AdaptiveExploration
from hrlfd.modules.networks import mlp
from hrlfd.transforms.options import OptionTermination

#: The controller rows' absolute goal φ(s) + g and achieved goal φ(s'), and the end of their relabelling segment.
GOAL, ACHIEVED, SEGMENT_END = "goal_abs", "achieved_goal", ("next", "her_end")


def continuous_option_termination(cfg, evaluate: bool = False) -> OptionTermination:
    """Options end within ρ of their waypoint (2-norm) or after ``uof_option_steps`` steps; relative subgoals; no
    demonstrated order at evaluation."""
    task = cfg.task
    return OptionTermination(
        task.goal_dim,
        radius=cfg.waypoint_radius,
        max_steps=cfg.uof_option_steps,
        norm="l2",
        demo_fraction=0.0 if evaluate else cfg.uof_demo_fraction,
        relative=True,
        anchor=task.waypoint_anchor,
        final_goal=task.waypoint_final,
    )


def with_options(cfg, agent, waypoints: torch.Tensor) -> tuple:
    """(the agent with UOF's policies, the option loss) for the (M − 1, G) listed ``waypoints`` (the task's goal is
    option M − 1): training = option step, controller, AAES; evaluation = greedy option step, controller."""
    task = cfg.task
    device = agent.subgoal_scale.device
    m = int(waypoints.shape[0]) + 1
    width = task.obs_dim + (task.goal_dim if task.goal_key else 0)
    nets = [mlp(width, m, cfg.hidden), mlp(width, m, cfg.hidden)]
    loss = UOFOptionLoss(nets, gamma=cfg.uof_gamma, input_dim=task.obs_dim, goal_key=task.goal_key).to(device)
    explore = AdaptiveExploration(
        m,
        eps_max=cfg.uof_aaes_eps,
        sigma_max=cfg.uof_aaes_sigma,
        tau=cfg.uof_aaes_tau,
        action_limit=float(task.action_limit),
        index_key="option",
    ).to(device)
    agent = option_policies(
        agent,
        loss,
        waypoints.to(device),
        explore,
        input_dim=task.obs_dim,
        relative=True,
        anchored=task.waypoint_anchor is not None,
        final=True,
        goal_key=task.goal_key,
    )
    return agent, loss


def hindsight_reward(scale: float, goal_dim: int):
    r"""The :class:`~torchrl.data.HERReplayBuffer` reward of a relabelled row, :math:`-\text{scale}\lVert g -
    \phi(s')\rVert` for its new absolute goal g; it also rewrites the row's relative subgoals g − φ(s), g − φ(s′)
    (the controller's inputs), which the buffer cannot know of."""

    def reward(td: TensorDictBase) -> torch.Tensor:
        g = td.get(GOAL)
        s, s2 = td.get("observation")[..., :goal_dim], td.get(("next", "observation"))[..., :goal_dim]
        td.set_("subgoal", g - s)
        td.set_(("next", "subgoal"), g - s2)
        return -scale * (g - s2).norm(dim=-1, keepdim=True)

    return reward


def hindsight_buffer(cfg, device: torch.device) -> HERReplayBuffer:
    """The controller's buffer with UOF's hindsight relabelling ("future" goals inside each option segment)."""
    return HERReplayBuffer(
        hindsight_reward(cfg.ctrl_rew_scale, cfg.task.goal_dim),
        her_ratio=cfg.uof_her_ratio,
        strategy="future",
        goal_key=GOAL,
        achieved_goal_key=ACHIEVED,
        reward_key=("next", "intrinsic_reward"),
        end_key=SEGMENT_END,
        storage=LazyTensorStorage(cfg.ctrl_buffer, device=device),
        batch_size=cfg.ctrl_batch,
    )


def hindsight_rows(batch: TensorDictBase) -> TensorDict:
    """A batch ``[N, T]``'s steps as controller rows for :func:`hindsight_buffer`: with the absolute goal
    φ(s) + g at both ends, the achieved φ(s'), and a segment end where an option ends or the env's share of the
    batch does (the rows are stored env after env)."""
    rows = low_level_transitions(batch)
    d = batch.get("subgoal").shape[-1]
    s, s2 = batch.get("observation")[..., :d], batch.get(("next", "observation"))[..., :d]
    chunk_end = torch.zeros_like(batch.get(("next", "replan")))
    chunk_end[..., -1, :] = True
    extra = TensorDict(
        {
            GOAL: s + batch.get("subgoal"),
            ("next", GOAL): s2 + batch.get(("next", "subgoal")),
            ACHIEVED: s2,
            SEGMENT_END: batch.get(("next", "replan")) | chunk_end,
        },
        batch_size=batch.batch_size,
    ).reshape(-1)
    return rows.update(extra)


class ContinuousUOF(UOFMethod):
    """UOF inside the continuous recipe: :class:`~hrlfd.agents.uof.UOFMethod`'s option values, buffer, ε and
    AAES, with the task's options, termination and goal, and the hindsight buffer of the controller."""

    def __init__(self, cfg, agent, demo, device) -> None:
        self.cfg, self.goal_key = cfg, cfg.task.goal_key
        self.waypoints = continuous_waypoints(demo, cfg.task, cfg.k, cfg.waypoint_radius)
        self.agent, self.loss = with_options(cfg, agent, self.waypoints)
        self._buffers(cfg, device)
        self.controller_buffer = hindsight_buffer(cfg, device)

    def schedule(self) -> OptionTermination:
        return continuous_option_termination(self.cfg)

    def controller_rows(self, batch: TensorDictBase) -> TensorDict:
        return hindsight_rows(batch)


def run_agent(cfg, agent, policy_state: dict):
    """``agent`` with the UOF policies that a run's saved ``policy_state`` fits (as many options as it had)."""
    shape = next(v.shape for k, v in policy_state.items() if k.endswith("waypoints"))
    return with_options(cfg, agent, torch.zeros(shape))[0]


__all__ = [
    "ContinuousUOF",
    "continuous_option_termination",
    "hindsight_buffer",
    "hindsight_reward",
    "hindsight_rows",
    "run_agent",
    "with_options",
]
