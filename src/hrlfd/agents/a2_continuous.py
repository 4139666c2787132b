r"""A² (Yang et al. 2022), a baseline of HRLfD-RbRS, on the continuous tasks (Ant Maze, door-open, drawer-open).

As on the Maze (:mod:`hrlfd.agents.a2`), A² is flat: no manager is learnt; the demo's waypoints sequence the goal
of the TD3 controller (:class:`~hrlfd.transforms.WaypointSchedule`, relative subgoals w_j − φ(s)), which is
rewarded :math:`-\lVert w_j - \phi(s_{t+1}) \rVert` (HRAC's intrinsic reward, the goal in force) and explores by
each subtask's success (:class:`~hrlfd.modules.exploration.AdaptiveExploration`: uniform actions at
:math:`\varepsilon_j = \varepsilon_{\max}(1 - sr_j)`, else Gaussian noise :math:`\sigma_j = \sigma_{\max}(1 -
sr_j)` of the action range, in place of TD3's fixed noise). Evaluation pursues the task's goal from the first
step (no demo at test).

The waypoints (ours, as A²'s abstract demonstrations are hand-written subtask orders): the demo's absolute
subgoals at its manager steps, consecutive ones closer than ρ (``waypoint_radius``) merged, then the task's goal, read
from the env at every reset (Ant Maze: the episode's G, drawn per training episode; Meta-World: the goal xyz as
the hand's target). On Meta-World they are stored relative to the demo's object position and placed at each
episode's own (the variations move the object). Ant Gather has no goal: A² as published does not apply there.

From A²'s code: an achieved subtask ends the TD target (``terminate_on_achieve``: the controller's
``inner_dones`` on the subtask ends), and **prefix relabelling**: when the goal switches from w_j to w_{j+1},
the steps before the switch are also stored with w_{j+1} as their goal, rewards recomputed. Ours: each step is
relabelled once, with the waypoint that follows its own subtask, and only back to the start of its collector
batch (A² relabels the whole prefix with every later goal).
"""

from __future__ import annotations

import dataclasses

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictSequential

from hrlfd.agents.a2 import StatelessMethod
from hrlfd.data.buffers import LOW_LEVEL_KEYS, low_level_transitions
from hrlfd.data.waypoints import demo_waypoints
from hrlfd.modules.exploration import AdaptiveExploration
from hrlfd.transforms.waypoints import WaypointSchedule


def continuous_waypoints(demo, task, k: int, radius: float) -> torch.Tensor:
    """(M, G) intermediate waypoints of ``demo`` (the task's goal follows them, from the env): its absolute
    subgoals at rows 0, k, 2k, …, each kept when farther than ρ from the one before, relative to the demo's
    anchor (:attr:`hrlfd.tasks.Task.waypoint_anchor`) at its first state."""
    if demo is None:
        raise ValueError("algo=a2 sequences the demo's waypoints: set demo=<name or path>")
    points = demo.absolute_subgoals()[:, : task.goal_dim]
    if task.waypoint_anchor is not None:
        lo, hi = task.waypoint_anchor
        points = points - demo.states[0, lo:hi]
    return demo_waypoints(points, k, tolerance=radius)


def continuous_schedule(cfg, waypoints: torch.Tensor | None, evaluate: bool = False) -> WaypointSchedule:
    """The task's waypoint schedule (relative subgoals, 2-norm radius ρ); at evaluation (or without waypoints)
    the task's goal from the first step."""
    task = cfg.task
    if evaluate or waypoints is None:
        waypoints, fraction = torch.zeros(0, task.goal_dim), 0.0
    else:
        fraction = cfg.a2_demo_fraction
    return WaypointSchedule(
        waypoints,
        radius=cfg.waypoint_radius,
        norm="l2",
        demo_fraction=fraction,
        relative=True,
        anchor=task.waypoint_anchor,
        final_goal=task.waypoint_final,
    )


def with_adaptive_exploration(cfg, agent, n_subtasks: int):
    """The agent with A²'s policies: the controller then :class:`AdaptiveExploration` (continuous actions within
    ±the task's limit) for training, the controller alone for evaluation."""
    explore = AdaptiveExploration(
        n_subtasks,
        eps_max=cfg.a2_eps,
        sigma_max=cfg.a2_sigma,
        tau=cfg.a2_tau,
        n_actions=None,
        action_limit=float(cfg.task.action_limit),
    ).to(agent.subgoal_scale.device)
    return dataclasses.replace(
        agent, policy=TensorDictSequential(agent.controller, explore), eval_policy=agent.controller
    )


def relabelled_prefixes(batch: TensorDictBase, scale: float, radius: float) -> TensorDict:
    r"""A²'s prefix relabelling of a collector batch ``[N, T]``: every step followed, in its episode and batch,
    by a switch of the goal to :math:`w'` is copied with :math:`w'` as its goal: subgoals
    :math:`w' - \phi(s_t)` and :math:`w' - \phi(s_{t+1})`, reward :math:`-\text{scale}\lVert w' -
    \phi(s_{t+1})\rVert`, and a subtask end where :math:`\phi(s_{t+1})` lies within ρ of :math:`w'` or the
    episode ends. :math:`w' = \phi(s_{\tau+1}) + g_{\tau+1}` at the first switch τ ≥ t. Returns the copies as
    controller transitions (the keys of :data:`~hrlfd.data.buffers.LOW_LEVEL_KEYS`), flattened."""
    nxt = batch.get("next")
    d = batch.get("subgoal").shape[-1]
    s2 = nxt.get("observation")[..., :d]
    switch = (nxt.get("waypoint") != batch.get("waypoint")).squeeze(-1)  # [N, T]
    new_goal = s2 + nxt.get("subgoal")
    done = nxt.get("done").squeeze(-1)
    goal = torch.zeros_like(new_goal)
    valid = torch.zeros_like(switch)
    carry, carry_ok = torch.zeros_like(new_goal[:, -1]), torch.zeros_like(switch[:, -1])
    for t in range(switch.shape[1] - 1, -1, -1):  # over time only
        carry_ok = carry_ok & ~done[:, t]  # the carried goal belongs to the next episode
        carry = torch.where(switch[:, t, None], new_goal[:, t], carry)
        carry_ok = carry_ok | switch[:, t]
        goal[:, t], valid[:, t] = carry, carry_ok
    rows = batch[valid]
    goal = goal[valid]
    s, s2 = rows.get("observation")[..., :d], rows.get(("next", "observation"))[..., :d]
    gap = (goal - s2).norm(dim=-1, keepdim=True)
    out = rows.select(*LOW_LEVEL_KEYS).clone()
    out.set("subgoal", goal - s)
    out.set(("next", "subgoal"), goal - s2)
    out.set(("next", "intrinsic_reward"), -scale * gap)
    out.set(("next", "replan"), (gap <= radius) | rows.get(("next", "done")))
    return out


def subtask_attempts(batch: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
    """(subtask index, reached) of every subtask that ended in ``batch``: reached (and switched) or cut by the
    episode's end, reached when the last step lies within ρ of the subtask's waypoint (φ(s) + g = w_j)."""
    end = batch.get(("next", "replan")).reshape(-1)
    d = batch.get("subgoal").shape[-1]
    w = (batch.get("observation")[..., :d] + batch.get("subgoal")).reshape(-1, d)[end]
    s2 = batch.get(("next", "observation"))[..., :d].reshape(-1, d)[end]
    return batch.get("waypoint").reshape(-1)[end], (w - s2).norm(dim=-1)


class ContinuousA2(StatelessMethod):
    """A² inside the continuous recipe (:mod:`hrlfd.agents.continuous_methods`' protocol): the waypoints, the
    training envs' schedule, the agent's policies, the controller's rows (the steps and their relabelled
    prefixes) and what each batch teaches beyond the controller's TD3 (the success rates)."""

    controller_buffer = None  # the recipe's

    def __init__(self, cfg, agent, demo, device=None) -> None:
        self.cfg = cfg
        self.waypoints = continuous_waypoints(demo, cfg.task, cfg.k, cfg.waypoint_radius)
        self.agent = with_adaptive_exploration(cfg, agent, len(self.waypoints) + 1)
        self.n_relabelled = 0

    def schedule(self) -> WaypointSchedule:
        return continuous_schedule(self.cfg, self.waypoints)

    def controller_rows(self, batch: TensorDictBase) -> TensorDict:
        relabelled = relabelled_prefixes(batch, self.cfg.ctrl_rew_scale, self.cfg.waypoint_radius)
        self.n_relabelled = relabelled.numel()
        return torch.cat([low_level_transitions(batch), relabelled])

    def learn(self, batch: TensorDictBase, frames_before: int, frames: int, where: str) -> dict[str, float]:
        index, miss = subtask_attempts(batch)
        explore = self.agent.policy[-1]
        explore.update(index, miss <= self.cfg.waypoint_radius)
        return {"subtask_success": float(explore.success.mean()), "relabelled_rows": float(self.n_relabelled)}


def run_agent(cfg, agent, policy_state: dict):
    """``agent`` with the A² policies that a run's saved ``policy_state`` fits (as many subtasks as it had)."""
    (n,) = next(v.shape for k, v in policy_state.items() if k.endswith("success"))
    return with_adaptive_exploration(cfg, agent, n)


__all__ = [
    "ContinuousA2",
    "continuous_schedule",
    "continuous_waypoints",
    "relabelled_prefixes",
    "run_agent",
    "subtask_attempts",
    "with_adaptive_exploration",
]
