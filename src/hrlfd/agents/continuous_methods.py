"""The continuous tasks' baselines without an HRAC manager, A² and UOF, behind one protocol the continuous recipe
drives (as :mod:`hrlfd.agents.waypoint_methods` does for the Maze's).

Each method (:class:`~hrlfd.agents.a2_continuous.ContinuousA2`, :class:`~hrlfd.agents.uof_continuous.ContinuousUOF`)
gives the agent its policies, the training envs their transform (``schedule()``), the rows its controller's buffer
stores (``controller_rows(batch)``) and, where it needs its own, that buffer (``controller_buffer``); its modules,
buffers, optimizers and counters for the checkpoint; and ``learn(batch, …)``: what a collector batch teaches
beyond the controller's TD3.
"""

from __future__ import annotations

from hrlfd.agents import a2_continuous, uof_continuous


def continuous_method(cfg, agent, demo, device):
    """The method of ``cfg.algo`` (None for the HRAC-based variants)."""
    if cfg.waypoint_sequenced:
        return a2_continuous.ContinuousA2(cfg, agent, demo, device)
    if cfg.option_manager:
        return uof_continuous.ContinuousUOF(cfg, agent, demo, device)
    return None


def evaluation_transform(cfg):
    """The transform of an evaluation env: the task's goal from the first step (A²), greedy options without the
    demonstrated order (UOF)."""
    if cfg.waypoint_sequenced:
        return a2_continuous.continuous_schedule(cfg, None, evaluate=True)
    return uof_continuous.continuous_option_termination(cfg, evaluate=True)


def run_agent(cfg, agent, policy_state: dict):
    """``agent`` with the policies a run's saved ``policy_state`` fits (as many subtasks or options as it had)."""
    if cfg.waypoint_sequenced:
        return a2_continuous.run_agent(cfg, agent, policy_state)
    if cfg.option_manager:
        return uof_continuous.run_agent(cfg, agent, policy_state)
    return agent


__all__ = ["continuous_method", "evaluation_transform", "run_agent"]
