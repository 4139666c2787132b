"""Waypoints from a demonstration: the ordered key points that UOF's options and A²'s abstract demonstration are
made of (Yang et al. 2021, 2022), taken from one (state, subgoal, action) demo.

UOF's and A²'s abstract demonstrations are hand-written orders of a task's subtasks; a demo of ours has no such
list, so the subtasks are the demo's own subgoals at its manager steps (t = 0, k, 2k, …, in goal space), in time
order, with consecutive repeats dropped and the task's goal last (ours).
"""

from __future__ import annotations

import torch


def demo_waypoints(
    subgoals: torch.Tensor, k: int, final_goal: torch.Tensor | None = None, tolerance: float = 0.0
) -> torch.Tensor:
    """(M, G) waypoints: the absolute ``subgoals`` (T, G) at rows 0, k, 2k, …, each kept when it lies farther
    than ``tolerance`` (∞-norm) from the point before it, then ``final_goal`` unless the last one already is it.

    Raises:
        ValueError: k < 1, a negative tolerance, or no subgoal.
    """
    if k < 1 or tolerance < 0:
        raise ValueError(f"need k ≥ 1 and tolerance ≥ 0, got k={k}, tolerance={tolerance}")
    if subgoals.ndim != 2 or subgoals.shape[0] == 0:
        raise ValueError(f"need (T, G) subgoals with T ≥ 1, got shape {tuple(subgoals.shape)}")
    points = subgoals[::k].float()
    if final_goal is not None:
        points = torch.cat([points, final_goal.reshape(1, -1).to(points)])
    step = (points[1:] - points[:-1]).abs().amax(-1)
    keep = torch.cat([torch.ones(1, dtype=torch.bool), step > tolerance])
    return points[keep].contiguous()


__all__ = ["demo_waypoints"]
