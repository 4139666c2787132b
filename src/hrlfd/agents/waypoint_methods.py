"""The Maze's baselines without a learnt HRAC manager, A² and UOF, behind one protocol the Maze recipe drives.

Each method (:class:`~hrlfd.agents.a2.A2Method`, :class:`~hrlfd.agents.uof.UOFMethod`) gives the agent its
policies, the training envs their schedule transform (``schedule()``), its own modules, buffers, optimizers and
counters for the checkpoint, and ``learn(batch, …)``: what a collector batch teaches beyond the controller's A2C.
"""

from __future__ import annotations

from hrlfd.agents.a2 import A2Method, maze_schedule, with_adaptive_exploration
from hrlfd.agents.uof import UOFMethod, maze_option_termination, with_options


def waypoint_method(cfg, agent, demo, device):
    """The method of ``cfg.algo`` (None for the HRAC-based variants)."""
    if cfg.waypoint_sequenced:
        return A2Method(cfg, agent, demo, device)
    if cfg.option_manager:
        return UOFMethod(cfg, agent, demo, device)
    return None


def evaluation_schedule(cfg):
    """The schedule of an evaluation env: the goal from the first step (A²), greedy options without the
    demonstrated order (UOF)."""
    return (
        maze_schedule(cfg, None, evaluate=True)
        if cfg.waypoint_sequenced
        else maze_option_termination(cfg, True)
    )


def run_agent(cfg, agent, policy_state: dict):
    """``agent`` with the policies a run's saved ``policy_state`` fits (as many subtasks or options as it had)."""
    import torch

    if cfg.waypoint_sequenced:
        (n,) = next(v.shape for k, v in policy_state.items() if k.endswith("success"))
        return with_adaptive_exploration(cfg, agent, n)
    if cfg.option_manager:
        shape = next(v.shape for k, v in policy_state.items() if k.endswith("waypoints"))
        return with_options(cfg, agent, torch.zeros(shape))[0]
    return agent


__all__ = ["evaluation_schedule", "run_agent", "waypoint_method"]
