"""What the replay buffers store: a collector batch's rows as the controller's and the manager's transitions.

The env's :class:`~hrlfd.transforms.SegmentAggregator` writes a closed k-step segment at ``("next", "segment")``
of the step that ends it (``("next", "replan")``); the manager's transition is that row, read out.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict

#: A controller transition (s, g, a, r^l, s', g', flags): the keys of one collector row it keeps.
LOW_LEVEL_KEYS = [
    "observation",
    "subgoal",
    "action",
    ("next", "observation"),
    ("next", "subgoal"),
    ("next", "intrinsic_reward"),
    ("next", "done"),
    ("next", "terminated"),
    ("next", "replan"),
]


def flat_batches(batch: TensorDict) -> TensorDict:
    """[workers, envs, T] (multiprocess collectors) or [envs, T] → [envs, T]."""
    return batch.reshape(-1, batch.shape[-1]) if batch.ndim > 2 else batch


def low_level_transitions(batch: TensorDict) -> TensorDict:
    """Every row of a collector batch as a controller transition, flattened."""
    return batch.select(*LOW_LEVEL_KEYS).reshape(-1)


def high_level_transitions(
    batch: TensorDict,
    *,
    timeout_terminal: bool = False,
    reward_scale: float = 1.0,
    goal_key: str | None = None,
    start_step: bool = False,
) -> TensorDict:
    """The rows of a collector batch that end a segment, as manager transitions: (s, g, R · ``reward_scale``, s',
    done, terminated) and the segment's observations and actions (for the off-policy correction).

    ``timeout_terminal``: a time-out ends the TD target too (HRAC's Maze); ``goal_key``: the task goal the
    manager also reads (Ant Maze: ``desired_goal``), at both ends; ``start_step``: the segment's start time
    ``step`` (needs a :class:`~torchrl.envs.StepCounter`), for the time-indexed reachability readings.
    """
    rows = batch[batch["next", "replan"].squeeze(-1)]
    seg = rows["next", "segment"]
    reward = seg["reward"] if reward_scale == 1.0 else seg["reward"] * reward_scale
    data: dict = {
        "observation": seg["observation"],
        "action": seg["subgoal"],
        "obs_seq": seg["obs_seq"],
        "action_seq": seg["action_seq"],
        "length": seg["length"],
        ("next", "observation"): rows["next", "observation"],
        ("next", "reward"): reward,
        ("next", "done"): rows["next", "done"],
        ("next", "terminated"): rows["next", "done" if timeout_terminal else "terminated"],
    }
    if start_step:
        data["step"] = rows["next", "step_count"] - seg["length"]
    if goal_key is not None:
        data[goal_key] = rows[goal_key]
        data[("next", goal_key)] = rows["next", goal_key]
    return TensorDict(data, batch_size=rows.batch_size)


def segment_end_miss(batch: TensorDict, scale: float) -> torch.Tensor:
    r"""How far each finished segment ended from the manager's target, in goal units:
    :math:`\lVert \phi(s_{kt}) + g_{kt} - \phi(s_{k(t+1)}) \rVert` = −r^l / scale at the steps that close a
    segment. A diagnostic of the controller (relative subgoals, distance reward)."""
    end = batch["next", "replan"].reshape(-1)
    return -batch["next", "intrinsic_reward"].reshape(-1)[end] / scale
