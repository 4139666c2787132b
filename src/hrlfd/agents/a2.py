"""A² (Yang et al. 2022), a baseline of HRLfD-RbRS, on the Maze: no manager; the demo's waypoints sequence the goal of
the A2C controller (:class:`~hrlfd.transforms.WaypointSchedule`) and its exploration follows each subtask's success
(:class:`~hrlfd.modules.exploration.AdaptiveExploration`).

A² is flat as published: one universal goal-conditioned policy. Here that policy is the controller, which sees
(s, g) with g the waypoint in force, is rewarded 1 on reaching it (:class:`~hrlfd.transforms.IntrinsicReward`,
``reached``) and has its returns cut where a subtask ends. At evaluation g is the Maze's goal from the first step
(no demo at test). Ours (A² relabels each sequenced prefix with the next goal, off-policy data that the on-policy
A2C cannot use): no prefix relabelling on the Maze; the exploration rates measured from the training batches.
"""

from __future__ import annotations

import dataclasses

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictSequential

from hrlfd.data.waypoints import demo_waypoints
from hrlfd.envs.maze import MAZE_GOAL
from hrlfd.modules.exploration import AdaptiveExploration
from hrlfd.transforms.waypoints import WaypointSchedule

#: The Maze's goal as the one waypoint of an evaluation env (sequencing off: the goal from the first step).
GOAL_ONLY = torch.tensor([MAZE_GOAL], dtype=torch.float32)


def maze_waypoints(demo, k: int) -> torch.Tensor:
    """(M, 2) cells: the demo's absolute subgoals at its manager steps, rounded to cells, repeats dropped, G last."""
    if demo is None:
        raise ValueError("algo=a2 sequences the demo's waypoints: set demo=<name or path>")
    cells = demo.absolute_subgoals().round()
    return demo_waypoints(cells, k, final_goal=GOAL_ONLY[0], tolerance=0.0)


def maze_schedule(cfg, waypoints: torch.Tensor | None, evaluate: bool = False) -> WaypointSchedule:
    """The Maze's waypoint schedule: a waypoint is reached in its cell (∞-norm ≤ 0.5); at evaluation (or without
    waypoints) the goal from the first step."""
    if evaluate or waypoints is None:
        return WaypointSchedule(GOAL_ONLY, radius=0.5, norm="inf", demo_fraction=0.0)
    return WaypointSchedule(waypoints, radius=0.5, norm="inf", demo_fraction=cfg.a2_demo_fraction)


def with_adaptive_exploration(cfg, agent, n_subtasks: int):
    """The agent with A²'s policies: the controller then :class:`AdaptiveExploration` (ε_j uniform actions over
    the 4 moves) for training, the controller alone for evaluation."""
    explore = AdaptiveExploration(
        n_subtasks, eps_max=cfg.a2_eps, sigma_max=cfg.a2_sigma, tau=cfg.a2_tau, n_actions=4
    ).to(next(agent.ctrl_net.parameters()).device)
    return dataclasses.replace(
        agent, policy=TensorDictSequential(agent.controller, explore), eval_policy=agent.controller
    )


class StatelessMethod:
    """The checkpoint side of a method protocol for a method whose only state is its policy's (the recipe saves
    that): no modules, buffers, optimizers or counters of its own."""

    def modules(self) -> dict:
        return {}

    def buffers(self) -> dict:
        return {}

    def optimizers(self) -> dict:
        return {}

    def state_dict(self) -> dict:
        return {}

    def load_state_dict(self, state: dict) -> None:
        pass


class A2Method(StatelessMethod):
    """A² inside the Maze recipe: the waypoints, the schedule of the training envs, the agent's policies, and
    what each batch teaches beyond the controller's A2C (the success rates). No state beyond the policy's."""

    def __init__(self, cfg, agent, demo, device) -> None:
        self.cfg, self.waypoints = cfg, maze_waypoints(demo, cfg.k)
        self.agent = with_adaptive_exploration(cfg, agent, len(self.waypoints))

    def schedule(self) -> WaypointSchedule:
        return maze_schedule(self.cfg, self.waypoints)

    def learn(self, batch: TensorDictBase, frames_before: int, frames: int, where: str) -> dict[str, float]:
        index, reached = subtask_attempts(batch)
        explore = self.agent.policy[-1]
        explore.update(index, reached)
        return {"subtask_success": float(explore.success.mean())}


def subtask_attempts(batch: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
    """(subtask index, reached) of every subtask that ended in ``batch``: reached and switched, or cut by the
    episode's end (reached when the last step earned the intrinsic reward)."""
    end = batch["next", "replan"].reshape(-1)
    index = batch["waypoint"].reshape(-1)[end]
    reached = batch["next", "intrinsic_reward"].reshape(-1)[end] > 0
    return index, reached


__all__ = [
    "A2Method",
    "StatelessMethod",
    "maze_schedule",
    "maze_waypoints",
    "subtask_attempts",
    "with_adaptive_exploration",
]
