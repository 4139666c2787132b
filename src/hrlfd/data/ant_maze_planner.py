r"""Ant Maze demos from a maze planner: a route through the U-maze's free cells, followed kinematically.

The planner runs a breadth-first search over the free cells of HIRO's maze structure from the start cell to the
cell of the evaluation goal G = (0, 16), and turns the cell path into waypoints: the cell centres, then G. A demo of
quality q follows the waypoints at ``speed`` world units per env step (one step = 0.1 s), with, for lower
qualities, a lateral zig-zag inside the corridor and a back-track along the route (:data:`QUALITY_LEVELS`):

.. math::
    p(\ell) = \mathrm{route}(\ell) + A \sin(2\pi\,\ell_{seg}/L_{seg})\,n_{seg}, \qquad \ell_{t+1} = \ell_t + v\,u_t,
    \quad u_t \sim U(0.8, 1.2),

with ℓ the arc length along the (back-tracking) route, ℓ_seg/L_seg the position within its current segment (so the
zig-zag vanishes at every waypoint), n_seg the segment's left normal and u_t a seeded speed jitter.

The demo is *kinematic*: the ant is not simulated. Each state is the ant's standing pose (the model's initial
``qpos``) placed at p(ℓ_t), its torso turned along the direction of travel, with the finite-difference torso
velocity in ``qvel[:2]`` and the time feature t·0.001 — so φ(s) = (x, y) is exact and the rest is a plausible
pose. It records no actions: a ⟨state, subgoal⟩ demo, which both demonstration terms accept (the reachability hinge
reads φ(s^D); the similarity potential compares φ(s) and the subgoal, and ignores actions when the demo has none).
Subgoals are relative, in hindsight every k steps (:func:`hrlfd.data.ant_demos.hindsight_subgoals`). The episode
ends when p reaches G, or after 500 steps; the metadata records the steps, the path length, the env return
Σ −‖φ(s_{t+1}) − G‖ and whether the success radius (5) was reached.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
import torch

from hrlfd.data.ant_demos import demo_from_trajectory
from hrlfd.data.demo import DemoError, Demonstration
from hrlfd.envs.ant_maze import (
    ANT_MAZE_ENV_ID,
    ANT_MAZE_EVAL_GOAL,
    ANT_MAZE_MAX_STEPS,
    ANT_MAZE_SUCCESS_DISTANCE,
    ANT_MAZE_TIME_SCALE,
)
from hrlfd.envs.ant_model import (
    ANT_QPOS_DIM,
    ANT_QVEL_DIM,
    FRAME_SKIP,
    MAZE_SIZE_SCALING,
    TIMESTEP,
    U_MAZE,
    maze_cell_center,
    maze_walls,
)

#: quality → (speed v in units/step, zig-zag amplitude A, back-track length along the route).
QUALITY_LEVELS: dict[int, tuple[float, float, float]] = {
    5: (0.20, 0.0, 0.0),
    4: (0.15, 2.0, 0.0),
    3: (0.15, 2.5, 24.0),
}
#: The ant's torso keeps this far from every wall block (its legs span ≈ 1 unit).
WALL_MARGIN = 1.0


def cell_route(structure=U_MAZE, goal=ANT_MAZE_EVAL_GOAL, scaling: float = MAZE_SIZE_SCALING) -> np.ndarray:
    """(n, 2) waypoints: the centres of the BFS-shortest free-cell path from the start cell to G's cell, then G."""
    free = {
        (i, j): maze_cell_center(i, j, structure, scaling)
        for i, row in enumerate(structure)
        for j, c in enumerate(row)
        if c in (0, "r")
    }
    start = next((i, j) for i, row in enumerate(structure) for j, c in enumerate(row) if c == "r")
    target = min(free, key=lambda c: math.dist(free[c], goal))
    parent: dict[tuple[int, int], tuple[int, int] | None] = {start: None}
    queue = deque([start])
    while queue:
        cell = queue.popleft()
        for di, dj in ((-1, 0), (1, 0), (0, -1), (0, 1)):
            nxt = (cell[0] + di, cell[1] + dj)
            if nxt in free and nxt not in parent:
                parent[nxt] = cell
                queue.append(nxt)
    if target not in parent:
        raise DemoError(f"no free-cell route from {start} to the goal's cell {target}")
    path, cell = [], target
    while cell is not None:
        path.append(free[cell])
        cell = parent[cell]
    points = np.array([*path[::-1], tuple(goal)], dtype=np.float64)
    keep = np.r_[True, np.linalg.norm(np.diff(points, axis=0), axis=1) > 1e-9]
    return points[keep]


def _with_backtrack(points: np.ndarray, length: float) -> np.ndarray:
    """The route with a back-track of ``length`` inserted at its last corner (there and back again)."""
    if length <= 0 or len(points) < 3:
        return points
    d = np.diff(points, axis=0)
    cross = d[:-1, 0] * d[1:, 1] - d[:-1, 1] * d[1:, 0]
    corners = np.flatnonzero(np.abs(cross) > 1e-9) + 1
    turn = int(corners[-1]) if len(corners) else len(points) - 2
    back, left, k = [points[turn]], length, turn
    while left > 0 and k > 0:
        seg = points[k - 1] - points[k]
        d = float(np.linalg.norm(seg))
        step = min(left, d)
        back.append(points[k] + seg * (step / d))
        left -= step
        k -= 1
    return np.concatenate(
        [points[: turn + 1], np.array(back[1:]), np.array(back[-2::-1]), points[turn + 1 :]]
    )


def route_positions(
    points: np.ndarray, speed: float, amplitude: float, rng: np.random.Generator, horizon: int
) -> tuple[np.ndarray, float]:
    """(xy at each step, route length): xy (T+1, 2), stopping at the route's end or after ``horizon`` steps."""
    seg = np.diff(points, axis=0)
    lengths = np.linalg.norm(seg, axis=1)
    ends = np.cumsum(lengths)
    total = float(ends[-1])
    normals = np.stack([-seg[:, 1], seg[:, 0]], axis=1) / lengths[:, None]
    ell = np.concatenate([[0.0], np.cumsum(speed * rng.uniform(0.8, 1.2, horizon))])
    n = int(np.searchsorted(ell, total))  # first step at or past the end
    ell = np.minimum(ell[: min(n, horizon) + 1], total)
    i = np.minimum(np.searchsorted(ends, ell, side="right"), len(seg) - 1)
    start = ends[i] - lengths[i]
    frac = np.clip((ell - start) / lengths[i], 0.0, 1.0)
    xy = points[i] + seg[i] * frac[:, None]
    return xy + amplitude * np.sin(2 * np.pi * frac)[:, None] * normals[i], total


def kinematic_ant(xy: np.ndarray, init_qpos: np.ndarray) -> np.ndarray:
    """(T+1, 29) ant coordinates (qpos[:15], qvel[:14]): the standing pose at ``xy``, heading along the motion,
    finite-difference torso velocity."""
    n = len(xy)
    vel = np.zeros_like(xy)
    vel[1:] = np.diff(xy, axis=0) / (TIMESTEP * FRAME_SKIP)
    heading = np.arctan2(vel[:, 1], vel[:, 0])
    heading[0] = heading[1] if n > 1 else 0.0
    qpos = np.repeat(init_qpos[None, :ANT_QPOS_DIM], n, axis=0)
    qpos[:, :2] = xy
    qpos[:, 3:7] = np.stack(
        [np.cos(heading / 2), np.zeros(n), np.zeros(n), np.sin(heading / 2)], axis=1
    )  # (w, x, y, z): a yaw
    qvel = np.zeros((n, ANT_QVEL_DIM))
    qvel[:, :2] = vel
    return np.concatenate([qpos, qvel], axis=1)


def make_ant_maze_demo(quality: int, seed: int = 0, k: int = 10) -> Demonstration:
    """The planner demo of quality ``quality`` (3, 4 or 5; see :data:`QUALITY_LEVELS`) with speed jitter ``seed``."""
    from hrlfd.envs.ant_maze import AntMazeEnv

    if quality not in QUALITY_LEVELS:
        raise DemoError(f"quality must be one of {sorted(QUALITY_LEVELS)} for ant_maze, got {quality}")
    if k < 1:
        raise DemoError(f"k must be ≥ 1, got {k}")
    speed, amplitude, backtrack = QUALITY_LEVELS[quality]
    route = _with_backtrack(cell_route(), backtrack)
    xy, length = route_positions(route, speed, amplitude, np.random.default_rng(seed), ANT_MAZE_MAX_STEPS)
    walls = maze_walls()
    inside = [t for t, p in enumerate(xy) if any(w.contains_xy(p, WALL_MARGIN) for w in walls)]
    if inside:  # a planner bug, not a user error
        raise RuntimeError(f"planner route enters a wall at step {inside[0]}: {xy[inside[0]]}")
    env = AntMazeEnv()
    t = np.arange(len(xy), dtype=np.float64)[:, None] * ANT_MAZE_TIME_SCALE
    states = torch.from_numpy(np.concatenate([kinematic_ant(xy, env.init_qpos), t], axis=1))
    env.close()
    dist = np.linalg.norm(xy[1:] - np.asarray(ANT_MAZE_EVAL_GOAL), axis=1)
    return demo_from_trajectory(
        states,
        None,
        ANT_MAZE_ENV_ID,
        k=k,
        metadata={
            "source": "planner",
            "task": "ant_maze",
            "quality": int(quality),
            "seed": int(seed),
            "speed": float(speed),
            "zigzag": float(amplitude),
            "backtrack": float(backtrack),
            "route_length": float(length),
            "return": float(-dist.sum()),
            "reached_goal": bool((dist < ANT_MAZE_SUCCESS_DISTANCE).any()),
            "first_success_step": int(np.argmax(dist < ANT_MAZE_SUCCESS_DISTANCE)) + 1
            if (dist < ANT_MAZE_SUCCESS_DISTANCE).any()
            else None,
            "kinematic": True,
        },
    )
