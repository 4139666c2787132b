"""ForgER's replay (:mod:`hrlfd.data.forger`) for each agent family: the demo's transitions in the agent's own
format, a prioritized demo buffer beside a prioritized agent buffer, one :class:`~hrlfd.data.forger.ForgERReplay`
per level that learns off-policy (the Maze: the manager; the continuous tasks: both levels).

The demo's rewards are the env's (recorded, or recomputed on the Maze); the controller's r^l and g_{t+1} come from
the same definitions as the env transforms' (:class:`~hrlfd.transforms.IntrinsicReward`,
:class:`~hrlfd.transforms.SubgoalTransition`), with segments aligned to the demo's start (t = 0, k, 2k, …).
"""

from __future__ import annotations

import torch

from hrlfd.data.demo_maze import maze_reached_goal
from hrlfd.data.forger import ForgERReplay, check_forger_demo, demo_segments, demo_steps, prioritized_buffer
from hrlfd.envs.maze import MAZE_GOAL


def _replay(cfg, rows, capacity: int, batch: int, device) -> ForgERReplay:
    agent = prioritized_buffer(capacity, cfg.forger_alpha, cfg.forger_beta, cfg.forger_agent_eps, device)
    demo = prioritized_buffer(len(rows), cfg.forger_alpha, cfg.forger_beta, cfg.forger_demo_eps, device)
    demo.extend(rows.to(device))
    return ForgERReplay(agent, demo, batch, cfg.forger_decay_episodes, cfg.forger_min_demo_share)


def maze_forger_replay(cfg, demo, device) -> ForgERReplay:
    """The Maze manager's replay: the demo's k-step segments with R from the Maze's per-step rewards (recomputed
    from the states); the last segment ends at G, terminally, when the demo reaches it."""
    check_forger_demo(demo)
    reached = maze_reached_goal(demo)
    rows = demo_segments(
        demo.states[:, :2].float(),
        demo.absolute_subgoals().float(),
        demo.env_rewards("ForgER"),
        cfg.k,
        final_state=torch.tensor(MAZE_GOAL, dtype=torch.float32) if reached else None,
        terminal_at_end=reached,
    )
    return _replay(cfg, rows, cfg.man_buffer, cfg.man_batch, device)


def continuous_forger_replays(cfg, demo, device) -> dict[str, ForgERReplay]:
    """Both levels' replays on a continuous task (keys ``ll`` and ``hl``).

    Manager rows: (s_t, G, g_t, R_t = scale·Σ r, s_{t+k}, G) with g_t clipped to the subgoal box; controller rows:
    (s_t, g_t, a_t, r^l_t, s_{t+1}, h(s_t, g_t, s_{t+1})) with r^l = −scale·‖φ(s_t) + g_t − φ(s_{t+1})‖ and
    ``replan`` after every k-th step. Ant Maze's G is the demo's ``metadata["goal"]``, else the evaluation goal
    its demos are made for.
    """
    check_forger_demo(demo)
    task, d = cfg.task, cfg.task.goal_dim
    states = demo.states.float()
    subgoals = demo.subgoals.float().clamp(-cfg.subgoal_scale, cfg.subgoal_scale)
    hl = demo_segments(states, subgoals, demo.env_rewards("ForgER"), cfg.k, reward_scale=cfg.man_rew_scale)
    if task.goal_key is not None:
        from hrlfd.envs.ant_maze import ANT_MAZE_EVAL_GOAL

        goal = torch.tensor(demo.metadata.get("goal", ANT_MAZE_EVAL_GOAL), dtype=torch.float32)
        hl.set(task.goal_key, goal.expand(len(hl), -1).clone())
        hl.set(("next", task.goal_key), goal.expand(len(hl), -1).clone())
    here, there = states[:-1, :d], states[1:, :d]
    g = demo.subgoals.float()
    miss = here + g[:-1] - there  # h(s_t, g_t, s_{t+1}), and the controller's miss
    t = torch.arange(len(demo) - 1)
    ll = demo_steps(
        states,
        g,
        demo.actions.float(),
        -cfg.ctrl_rew_scale * miss.norm(dim=-1),
        miss,
        (t + 1) % cfg.k == 0,
    )
    return {
        "ll": _replay(cfg, ll, cfg.ctrl_buffer, cfg.ctrl_batch, device),
        "hl": _replay(cfg, hl, cfg.man_buffer, cfg.man_batch, device),
    }


def maze_imitation(recipe, iterations: int, where: str) -> None:
    """ForgER's imitation phase on the Maze: ``iterations`` demo-only iterations of both levels, the controller's
    cross-entropy on the demo (:meth:`~hrlfd.losses.forger.ForgERControllerA2CLoss.imitation_loss`) and the
    manager's TD3 + BC on the demo's segments (``recipe.manager_iteration`` at an agent share of 0)."""
    from hrlfd.numerics import check_loss
    from hrlfd.training import optimizer_step

    ctrl = recipe.losses.controller
    for i in range(iterations):
        at = f"{where} (imitation update {i + 1})"
        loss = ctrl.imitation_loss()
        check_loss("loss_controller_bc", loss.item(), at)
        optimizer_step(recipe.opts["controller"], loss, ctrl.parameters(), "controller imitation", at)
        if recipe.correction is not None:
            recipe.correction.controller_updated(1)
        recipe.manager_iteration(at, agent_share=0.0)


__all__ = ["continuous_forger_replays", "maze_forger_replay", "maze_imitation"]
