r"""Ant Gather demos from a planner: a greedy apple tour around the bombs of one seeded layout, followed kinematically.

The layout is the one :class:`~hrlfd.envs.ant_gather.AntGatherEnv` draws at ``reset(seed=seed)`` (8 apples, 8
bombs on the even grid). From the start (0, 0) the planner repeatedly heads for the nearest apple it can reach on a
bomb-free path — straight, or through one detour point beside the offending bomb — where *bomb-free* means no live
bomb within :data:`BOMB_CLEARANCE` of the path (the catch radius is 1). A demo of quality q collects
:data:`QUALITY_APPLES`\ [q] apples (4, 5 or 8, the returns of the authors' three Gather demos) and ends at the last
one. The route is walked at :data:`SPEED` units per step with a seeded speed jitter
(:func:`hrlfd.data.ant_maze_planner.route_positions`).

Like the Ant Maze planner demo the ant is not simulated: each state is the standing pose at the route's (x, y),
heading along the motion (:func:`hrlfd.data.ant_maze_planner.kinematic_ant`), followed by the 10 + 10 range-sensor
bins computed by the env's own :func:`~hrlfd.envs.ant_model.gather_sensor_readings` from the objects still alive,
and t·0.01. Catches follow the env's rule (torso within 1 of an object); the metadata records the apples and
bombs caught and the return. No actions; relative hindsight subgoals every k steps.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from hrlfd.data.ant_demos import demo_from_trajectory
from hrlfd.data.ant_maze_planner import kinematic_ant, route_positions
from hrlfd.data.demo import DemoError, Demonstration
from hrlfd.envs.ant_gather import (
    ANT_GATHER_CATCH_RANGE,
    ANT_GATHER_ENV_ID,
    ANT_GATHER_MAX_STEPS,
    ANT_GATHER_TIME_SCALE,
)
from hrlfd.envs.ant_model import gather_sensor_readings, torso_yaw

#: quality → apples collected (the authors' Gather demos have returns 4, 5 and 8).
QUALITY_APPLES: dict[int, int] = {3: 4, 4: 5, 5: 8}
SPEED = 0.2
#: No live bomb closer than this to the planned path (the catch radius is 1).
BOMB_CLEARANCE = 1.5
#: The torso stays this far inside the walls at ±11 (interior ±10.5).
ARENA_HALF = 9.5


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance of points ``p`` (n, 2) to the segment a–b."""
    ab = b - a
    t = np.clip(((p - a) @ ab) / max(float(ab @ ab), 1e-12), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * ab), axis=1)


def _clear(a: np.ndarray, b: np.ndarray, bombs: np.ndarray) -> bool:
    return len(bombs) == 0 or bool((_segment_distance(bombs, a, b) > BOMB_CLEARANCE).all())


def _path(a: np.ndarray, b: np.ndarray, bombs: np.ndarray) -> list[np.ndarray] | None:
    """Waypoints after ``a`` to reach ``b`` without passing a bomb: [b] or [detour, b]; None if neither works."""
    if _clear(a, b, bombs):
        return [b]
    d = (b - a) / max(float(np.linalg.norm(b - a)), 1e-12)
    normal = np.array([-d[1], d[0]])
    blocking = bombs[_segment_distance(bombs, a, b) <= BOMB_CLEARANCE]
    for bomb in blocking:
        for side in (1.0, -1.0):
            via = bomb + side * (BOMB_CLEARANCE + 0.5) * normal
            if np.abs(via).max() <= ARENA_HALF and _clear(a, via, bombs) and _clear(via, b, bombs):
                return [via, b]
    return None


def plan_tour(apples: np.ndarray, bombs: np.ndarray, n: int) -> tuple[np.ndarray, list[int]]:
    """(waypoints from (0, 0), indices of the apples visited in order): the greedy nearest reachable apple."""
    here, left = np.zeros(2), list(range(len(apples)))
    points, order = [here], []
    while len(order) < n and left:
        options = sorted(left, key=lambda i: float(np.linalg.norm(apples[i] - here)))
        for i in options:
            path = _path(here, apples[i], bombs)
            if path is not None:
                points += path
                order.append(i)
                left.remove(i)
                here = apples[i]
                break
        else:
            break
    return np.array(points), order


def make_ant_gather_demo(quality: int, seed: int = 0, k: int = 10) -> Demonstration:
    """The planner demo of quality ``quality`` (3, 4, 5 → 4, 5, 8 apples) on the layout of ``reset(seed=seed)``."""
    from hrlfd.envs.ant_gather import AntGatherEnv

    if quality not in QUALITY_APPLES:
        raise DemoError(f"quality must be one of {sorted(QUALITY_APPLES)} for ant_gather, got {quality}")
    if k < 1:
        raise DemoError(f"k must be ≥ 1, got {k}")
    env = AntGatherEnv()
    env.reset(seed=seed)
    xy_obj, is_apple = env.objects_xy.copy(), env.objects_is_apple.copy()
    init_qpos = env.init_qpos.copy()
    env.close()
    n_apples = QUALITY_APPLES[quality]
    route, order = plan_tour(xy_obj[is_apple], xy_obj[~is_apple], n_apples)
    if len(order) < n_apples:
        raise DemoError(
            f"the layout of seed {seed} has only {len(order)} apples reachable around its bombs; try another seed"
        )
    xy, length = route_positions(route, SPEED, 0.0, np.random.default_rng(seed), ANT_GATHER_MAX_STEPS)
    if math.dist(xy[-1], route[-1]) > 1e-6:
        raise DemoError(
            f"the tour of seed {seed} ({length:.0f} units) does not fit in {ANT_GATHER_MAX_STEPS} steps"
        )
    ant = kinematic_ant(xy, init_qpos)
    alive = np.ones(len(xy_obj), dtype=bool)
    sensors, apples, bombs = [], 0, 0
    for t, p in enumerate(xy):
        if t > 0:  # the env catches after each step, then senses
            caught = alive & (np.sum((xy_obj - p) ** 2, axis=1) < ANT_GATHER_CATCH_RANGE**2)
            apples += int((caught & is_apple).sum())
            bombs += int((caught & ~is_apple).sum())
            alive &= ~caught
        a, b = gather_sensor_readings(p, torso_yaw(ant[t, 3:7]), xy_obj, is_apple, alive)
        sensors.append(np.concatenate([a, b]))
    time = np.arange(len(xy), dtype=np.float64)[:, None] * ANT_GATHER_TIME_SCALE
    states = torch.from_numpy(np.concatenate([ant, np.array(sensors), time], axis=1))
    return demo_from_trajectory(
        states,
        None,
        ANT_GATHER_ENV_ID,
        k=k,
        metadata={
            "source": "planner",
            "task": "ant_gather",
            "quality": int(quality),
            "seed": int(seed),
            "speed": SPEED,
            "route_length": float(length),
            "apples": apples,
            "bombs": bombs,
            "return": float(apples - bombs),
            "kinematic": True,
        },
    )
