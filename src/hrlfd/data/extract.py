r"""Demonstrations extracted from a run: one successful but suboptimal episode of a trained agent (paper §5.1).

The run's latest checkpoint is rolled out on ``N`` freshly seeded evaluation envs (the run's evaluation protocol:
noise-free manager, the env's own stochasticity). Each sub-env's first episode is a candidate; on the tasks with a
goal (Maze, Ant Maze, Meta-World) only the episodes that reached it (``terminated`` before truncation) qualify and
they are ranked by their length, fewest steps first; on Ant Gather every episode qualifies, ranked by its return.
``pick`` chooses the ``best``, the ``median`` (default: a successful, typically suboptimal episode) or the
``worst`` qualifying episode.

The demo keeps what the agent did, step by step: the state :math:`s_t` before each action, the subgoal
:math:`g_t` the controller actually followed (after the subgoal transition h, in the run's own convention —
absolute cells on the Maze, relative offsets on the continuous tasks), the action :math:`a_t` and the env reward
:math:`r_t` it received (the rollout's ``("next", "reward")``, which sums to the episode's return); its metadata
records the run, the pick, the episode's steps and return and the success rate of the ``N`` episodes, so the demo's
quality is measured, not asserted.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDictBase

from hrlfd.data.demo import Demonstration, validate_demo
from hrlfd.errors import HrlfdError
from hrlfd.evaluate import first_episode_mask

PICKS = ("best", "median", "worst")


@dataclass(frozen=True)
class RolloutInfo:
    """What the recipe knows about the rollout it hands over."""

    env_id: str
    subgoal_kind: str  # "absolute" | "relative"
    has_success: bool  # the task has a goal: only episodes that reached it qualify
    source: str  # e.g. the run directory


def rank_episodes(
    rollout: TensorDictBase, has_success: bool
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(order, steps, returns) of each sub-env's first episode; ``order`` lists the qualifying episodes best
    first (goal tasks: the successful ones by steps, then return; otherwise all by return)."""
    mask = first_episode_mask(rollout)
    steps = mask.sum(-1)
    returns = (rollout["next", "reward"].squeeze(-1).float() * mask).sum(-1)
    if has_success:
        ok = (rollout["next", "terminated"].squeeze(-1) & mask).any(-1)
        # lexicographic: steps ascending, then return descending (a stable sort on the secondary key first)
        by_return = torch.argsort(-returns, stable=True)
        order = by_return[torch.argsort(steps[by_return], stable=True)]
        order = order[ok[order]]
    else:
        order = torch.argsort(-returns, stable=True)
    return order, steps, returns


def choose(order: torch.Tensor, pick: str) -> int:
    """Index into the ranked ``order``: best (first), median (the lower middle) or worst (last)."""
    if pick not in PICKS:
        raise HrlfdError(f"unknown pick {pick!r}; expected one of {', '.join(PICKS)}")
    position = {"best": 0, "median": (len(order) - 1) // 2, "worst": len(order) - 1}[pick]
    return int(order[position])


def demo_from_rollout(rollout: TensorDictBase, info: RolloutInfo, pick: str = "median") -> Demonstration:
    """The ``pick`` episode of ``rollout`` ([N, T], keys ``observation``, ``subgoal``, ``action`` and
    ``("next", reward|done|terminated)``) as a validated :class:`~hrlfd.data.demo.Demonstration`."""
    if pick not in PICKS:
        raise HrlfdError(f"unknown pick {pick!r}; expected one of {', '.join(PICKS)}")
    order, steps, returns = rank_episodes(rollout, info.has_success)
    n = rollout.shape[0]
    if len(order) == 0:
        raise HrlfdError(
            f"no episode of {n} reached the goal for {info.source}; train longer, or evaluate more episodes"
        )
    i = choose(order, pick)
    length = int(steps[i])
    action = rollout["action"][i, :length]
    actions = action.long() if not action.is_floating_point() else action.float()
    if not action.is_floating_point():
        actions = actions.reshape(length)
    demo = Demonstration(
        states=rollout["observation"][i, :length].float().contiguous(),
        subgoals=rollout["subgoal"][i, :length].float().contiguous(),
        actions=actions.contiguous(),
        rewards=rollout["next", "reward"][i, :length].reshape(length).float().contiguous(),
        env_id=info.env_id,
        subgoal_kind=info.subgoal_kind,
        metadata={
            "source": "extracted",
            "run": info.source,
            "pick": pick,
            "episode": i,
            "steps": length,
            "return": float(returns[i]),
            "reached_goal": bool(info.has_success),
            "episodes": int(n),
            "qualifying_episodes": len(order),
            "success_rate": float(len(order) / n) if info.has_success else None,
            "mean_success_steps": float(steps[order].float().mean()) if info.has_success else None,
        },
    )
    validate_demo(demo, f"extracted from {info.source}")
    return demo
