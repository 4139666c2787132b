"""Validation of a :class:`~hrlfd.data.demonstration.Demonstration`: generic checks, then the env's own.

Every problem is raised as a :class:`~hrlfd.data.demonstration.DemoError` whose message is one line naming the demo
and what is wrong. Per-environment checks (state inside the maze, action range, ...) live in :data:`ENV_VALIDATORS`,
a registry keyed by env id that other tasks extend.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import torch

from hrlfd.data.demonstration import SUBGOAL_KINDS, Demonstration, _err
from hrlfd.envs.maze import MAZE_ENV_ID, MAZE_SHAPE, wall_grid


def _first_bad(mask: torch.Tensor) -> int:
    """Row index of the first True entry of a (T, ...) mask (caller checks mask.any())."""
    rows = mask.reshape(mask.shape[0], -1).any(-1)
    return int(rows.nonzero()[0, 0])


def check_continuous_layout(
    demo: Demonstration,
    source: str,
    *,
    state_dim: int,
    goal_names: str,
    action_dim: int,
    action_limit: float,
    action_tol: float,
) -> None:
    """The checks every continuous task's validator shares: ``state_dim``-wide states, relative subgoals with one
    dim per name in ``goal_names`` (e.g. ``"x, y"``), and — if the demo has actions — float32 ``(T, action_dim)``
    actions within ±``action_limit`` (+``action_tol``)."""
    env_id = demo.env_id
    if demo.states.shape[1] != state_dim:
        raise _err(source, f"states must have {state_dim} dims for '{env_id}', got {demo.states.shape[1]}")
    goal_dim = len(goal_names.split(","))
    if demo.subgoals.shape[1] != goal_dim:
        raise _err(
            source,
            f"subgoals must have {goal_dim} dims ({goal_names}) for '{env_id}', got {demo.subgoals.shape[1]}",
        )
    if demo.subgoal_kind != "relative":
        raise _err(source, f"subgoals must be relative for '{env_id}', got {demo.subgoal_kind!r}")
    a = demo.actions
    if a is not None:
        if a.dtype != torch.float32 or a.dim() != 2 or a.shape[1] != action_dim:
            raise _err(source, f"actions must be float32 (T, {action_dim}), got {a.dtype} {tuple(a.shape)}")
        out = a.abs() > action_limit + action_tol
        if out.any():
            raise _err(source, f"action at step {_first_bad(out)} is outside ±{action_limit:g}")


def _check_finite(name: str, x: torch.Tensor, source: str) -> None:
    if x.is_floating_point():
        nan = torch.isnan(x)
        if nan.any():
            raise _err(source, f"{name} contain NaN (first at step {_first_bad(nan)})")
        inf = torch.isinf(x)
        if inf.any():
            raise _err(source, f"{name} contain inf (first at step {_first_bad(inf)})")


def _check_rewards_type(rewards: Any, source: str) -> None:
    """Rewards, when present: a float32 tensor of shape (T,) (r_t, the env reward for a_t at s_t)."""
    if rewards is None:
        return
    if not isinstance(rewards, torch.Tensor):
        raise _err(source, f"rewards must be a torch.Tensor or None, got {type(rewards).__name__}")
    if rewards.dtype != torch.float32 or rewards.dim() != 1:
        raise _err(
            source,
            f"rewards must be float32 of shape (T,), got {rewards.dtype} of shape {tuple(rewards.shape)}",
        )


def _check_lengths(demo: Demonstration, source: str) -> None:
    """States, subgoals, actions and rewards (those present) have the same number of steps T ≥ 1."""
    names = ["states", "subgoals", "actions"] + (["rewards"] if demo.rewards is not None else [])
    lengths = {n: getattr(demo, n).shape[0] for n in names if getattr(demo, n) is not None}
    if len(set(lengths.values())) > 1:
        listed = ", ".join(f"{k} {v}" for k, v in lengths.items())
        raise _err(
            source, f"length mismatch between {', '.join(names[:-1])} and {names[-1]} ({listed} steps)"
        )
    if lengths["states"] == 0:
        raise _err(source, "is empty (0 steps)")


def _check_plain(value: Any, where: str, source: str) -> None:
    """Metadata must be plain Python (loadable with ``weights_only=True``)."""
    if value is None or type(value) in (bool, int, float, str):  # exact: np.float64 subclasses float
        return
    if type(value) in (list, tuple):
        for i, v in enumerate(value):
            _check_plain(v, f"{where}[{i}]", source)
        return
    if type(value) is dict:
        for k, v in value.items():
            if type(k) is not str:
                raise _err(source, f"metadata key {k!r} in {where} is not a str")
            _check_plain(v, f"{where}[{k!r}]", source)
        return
    raise _err(
        source, f"metadata {where} has type {type(value).__name__}; only plain Python values are allowed"
    )


def _validate_maze(demo: Demonstration, source: str) -> None:
    """Maze checks: (row, col) integral states inside the 13×17 grid and off walls; 2-d subgoals; actions 0..3."""
    if demo.states.shape[1] != 2:
        raise _err(
            source, f"states must have 2 dims (row, col) for '{MAZE_ENV_ID}', got {demo.states.shape[1]}"
        )
    if demo.subgoals.shape[1] != 2:
        raise _err(source, f"subgoals must have 2 dims for '{MAZE_ENV_ID}', got {demo.subgoals.shape[1]}")
    s = demo.states
    frac = s != torch.round(s)
    if frac.any():
        t = _first_bad(frac)
        raise _err(source, f"state {tuple(s[t].tolist())} at step {t} is not an integer (row, col) cell")
    cells = s.long()
    rows, cols = MAZE_SHAPE
    outside = (cells[:, 0] < 0) | (cells[:, 0] >= rows) | (cells[:, 1] < 0) | (cells[:, 1] >= cols)
    if outside.any():
        t = _first_bad(outside)
        raise _err(source, f"state {tuple(cells[t].tolist())} at step {t} is outside the {rows}×{cols} grid")
    on_wall = wall_grid()[cells[:, 0], cells[:, 1]]
    if on_wall.any():
        t = _first_bad(on_wall)
        raise _err(source, f"state {tuple(cells[t].tolist())} at step {t} is inside a wall")
    a = demo.actions
    if a is not None:
        if a.dtype != torch.int64 or a.dim() != 1:
            raise _err(
                source,
                f"actions must be int64 of shape (T,) for '{MAZE_ENV_ID}', got {a.dtype} {tuple(a.shape)}",
            )
        bad = (a < 0) | (a > 3)
        if bad.any():
            t = _first_bad(bad)
            raise _err(source, f"action {int(a[t])} at step {t} is out of range (expected 0..3)")


#: Per-environment demo checks, keyed by env id. A validator takes (demo, source) and raises DemoError.
ENV_VALIDATORS: dict[str, Callable[[Demonstration, str], None]] = {MAZE_ENV_ID: _validate_maze}


def validate_demo(demo: Demonstration, source: str = "demo") -> None:
    """Raise :class:`DemoError` (one line naming ``source``) unless ``demo`` is a well-formed demo of a known env.

    Generic checks: tensor types and dtypes, (T, S) states and (T, G) subgoals, (T,) float32 rewards if present,
    T ≥ 1, equal lengths, finite values, a valid subgoal kind, plain metadata; then the env's own checks from
    :data:`ENV_VALIDATORS`.
    """
    if not isinstance(demo, Demonstration):
        raise _err(source, f"expected a Demonstration, got {type(demo).__name__}")
    if not isinstance(demo.env_id, str):
        raise _err(source, f"env_id must be a str, got {type(demo.env_id).__name__}")
    if demo.subgoal_kind not in SUBGOAL_KINDS:
        raise _err(source, f"subgoal_kind must be one of {SUBGOAL_KINDS}, got {demo.subgoal_kind!r}")
    for name in ("states", "subgoals"):
        x = getattr(demo, name)
        if not isinstance(x, torch.Tensor):
            raise _err(source, f"{name} must be a torch.Tensor, got {type(x).__name__}")
        if x.dtype != torch.float32:
            raise _err(source, f"{name} must be float32, got {x.dtype}")
        if x.dim() != 2:
            raise _err(source, f"{name} must have shape (T, D), got {tuple(x.shape)}")
    a = demo.actions
    if a is not None:
        if not isinstance(a, torch.Tensor):
            raise _err(source, f"actions must be a torch.Tensor or None, got {type(a).__name__}")
        if not ((a.dtype == torch.int64 and a.dim() == 1) or (a.dtype == torch.float32 and a.dim() == 2)):
            raise _err(
                source,
                f"actions must be int64 (T,) or float32 (T, A), got {a.dtype} of shape {tuple(a.shape)}",
            )
    _check_rewards_type(demo.rewards, source)
    _check_lengths(demo, source)
    if demo.subgoal_kind == "relative" and demo.subgoals.shape[1] > demo.states.shape[1]:
        raise _err(source, "relative subgoals have more dims than the states")
    _check_finite("states", demo.states, source)
    _check_finite("subgoals", demo.subgoals, source)
    if a is not None:
        _check_finite("actions", a, source)
    if demo.rewards is not None:
        _check_finite("rewards", demo.rewards, source)
    if not isinstance(demo.metadata, dict):
        raise _err(source, f"metadata must be a dict, got {type(demo.metadata).__name__}")
    _check_plain(demo.metadata, "metadata", source)
    validator = ENV_VALIDATORS.get(demo.env_id)
    if validator is None:
        known = ", ".join(repr(k) for k in sorted(ENV_VALIDATORS))
        raise _err(source, f"unknown env_id {demo.env_id!r} (known: {known})")
    validator(demo, source)
