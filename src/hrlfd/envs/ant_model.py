"""What the single (gymnasium) and batched (TorchRL) ant envs share, so both step the same physics from the same draws.

The ant's MJCF and its compiled model live in :mod:`hrlfd.envs.ant_arena`, the wall layouts (U-maze blocks, gather
walls) in :mod:`hrlfd.envs.ant_walls`; both are re-exported here. This module holds the reset-noise draw, the torso
yaw, the gather object layout and sensor model (HRAC, Zhang et al. 2020, github.com/trzhang0116/HRAC
``envs/gather_env.py``) and :class:`AntArenaEnv`, a :class:`gymnasium.Env` base that owns one
``MjModel``/``MjData`` pair.

Reset (HIRO, Nachum et al. 2018, github.com/tensorflow/models research/efficient-hrl ``ant.py`` reset_model):
``qpos = qpos0 + U(−0.1, 0.1)^15``, ``qvel = qvel0 + 0.1·N(0, 1)^14`` (the quaternion is perturbed too and left
unnormalised, as in the reference; MuJoCo normalises it when integrating).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, ClassVar

import gymnasium
import mujoco
import numpy as np

from hrlfd.envs.ant_arena import (
    ACTUATOR_JOINTS,
    ANT_QPOS_DIM,
    ANT_QVEL_DIM,
    CTRL_LIMIT,
    FLOOR_HALF_SIZE,
    FRAME_SKIP,
    N_ACTUATORS,
    TIMESTEP,
    TORSO_HEIGHT,
    ant_arena_model,
    ant_arena_xml,
    build_ant_arena,
)
from hrlfd.envs.ant_walls import (
    GATHER_ACTIVITY_RANGE,
    MAZE_HEIGHT,
    MAZE_SIZE_SCALING,
    U_MAZE,
    WallBox,
    gather_walls,
    maze_cell_center,
    maze_walls,
)

__all__ = [
    "ACTUATOR_JOINTS",
    "ANT_QPOS_DIM",
    "ANT_QVEL_DIM",
    "CTRL_LIMIT",
    "FLOOR_HALF_SIZE",
    "FRAME_SKIP",
    "GATHER_ACTIVITY_RANGE",
    "MAZE_HEIGHT",
    "MAZE_SIZE_SCALING",
    "N_ACTUATORS",
    "RESET_QPOS_NOISE",
    "RESET_QVEL_NOISE",
    "TIMESTEP",
    "TORSO_HEIGHT",
    "U_MAZE",
    "AntArenaEnv",
    "WallBox",
    "ant_arena_model",
    "ant_arena_xml",
    "build_ant_arena",
    "gather_sensor_readings",
    "gather_walls",
    "maze_cell_center",
    "maze_walls",
    "sample_gather_objects",
    "sample_reset_state",
    "torso_yaw",
]

#: reset noise: qpos + U(−0.1, 0.1), qvel + 0.1·N(0, 1).
RESET_QPOS_NOISE = 0.1
RESET_QVEL_NOISE = 0.1


def sample_reset_state(
    rng: np.random.Generator, qpos0: np.ndarray, qvel0: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """HIRO's reset noise: ``qpos0 + U(−0.1, 0.1)^nq`` then ``qvel0 + 0.1·N(0, 1)^nv``, drawn in that order."""
    qpos = qpos0 + rng.uniform(low=-RESET_QPOS_NOISE, high=RESET_QPOS_NOISE, size=qpos0.shape[-1])
    qvel = qvel0 + rng.standard_normal(qvel0.shape[-1]) * RESET_QVEL_NOISE
    return qpos, qvel


def torso_yaw(quat: np.ndarray) -> np.ndarray:
    """Heading of the torso's x axis in the world xy plane, from the quaternion (w, x, y, z), shape (..., 4).

    HIRO's ``get_ori``: rotate the unit vector (1, 0, 0) by q (``q v q⁻¹``) and take ``atan2`` of its (x, y) part,
    ``atan2(2(xy + wz), w² + x² − y² − z²)`` (for a unit quaternion the denominator is ``1 − 2(y² + z²)``; the
    reference uses the conjugate, not the inverse, so an unnormalised q scales both parts alike and the angle is the
    same).
    """
    w, x, y, z = (quat[..., k] for k in range(4))
    return np.arctan2(2.0 * (x * y + w * z), w * w + x * x - y * y - z * z)


def gather_sensor_readings(
    robot_xy: np.ndarray,
    yaw: np.ndarray,
    obj_xy: np.ndarray,
    obj_is_apple: np.ndarray,
    obj_alive: np.ndarray,
    n_bins: int = 10,
    sensor_range: float = 6.0,
    sensor_span: float = 2 * math.pi,
) -> tuple[np.ndarray, np.ndarray]:
    """Range-sensor bins of the gather task (rllab/HRAC ``get_readings``), batched over leading dims.

    For an object at distance ``d ≤ range`` and bearing ``θ = atan2(Δy, Δx) − yaw`` wrapped to (−π, π] and inside the
    span (``|θ| ≤ span/2``), the bin is ``⌊(θ + span/2) / (span / n_bins)⌋`` (bin 0 starts right behind the ant, at
    θ = −π, and bins run counter-clockwise) and the reading is ``1 − d / range``; where several objects of a kind
    share a bin the nearest one wins (the reference writes far → near). Shapes: ``robot_xy`` (..., 2), ``yaw`` (...),
    ``obj_xy`` (..., K, 2), ``obj_is_apple``/``obj_alive`` (..., K) bool. Returns apple and bomb readings (..., n_bins).

    θ = π exactly would index bin ``n_bins`` (an IndexError in the reference, a measure-zero event); it is put in the
    last bin.
    """
    delta = obj_xy - robot_xy[..., None, :]
    dist = np.sqrt(delta[..., 0] ** 2 + delta[..., 1] ** 2)
    angle = np.arctan2(delta[..., 1], delta[..., 0]) - yaw[..., None]
    angle = np.mod(angle, 2 * math.pi)
    angle = np.where(angle > math.pi, angle - 2 * math.pi, angle)
    half_span = 0.5 * sensor_span
    seen = obj_alive & (dist <= sensor_range) & (np.abs(angle) <= half_span)
    bins = np.clip(((angle + half_span) / (sensor_span / n_bins)).astype(np.int64), 0, n_bins - 1)
    intensity = np.where(seen, 1.0 - dist / sensor_range, 0.0)
    # nearest object per bin = largest intensity; one-hot over bins then max over objects.
    onehot = bins[..., None] == np.arange(n_bins)
    per_bin = np.where(onehot, intensity[..., None], 0.0)
    apples = np.where(obj_is_apple[..., None], per_bin, 0.0).max(axis=-2, initial=0.0)
    bombs = np.where(obj_is_apple[..., None], 0.0, per_bin).max(axis=-2, initial=0.0)
    return apples, bombs


def sample_gather_objects(
    rng: np.random.Generator,
    n_apples: int = 8,
    n_bombs: int = 8,
    activity_range: float = GATHER_ACTIVITY_RANGE,
    robot_object_spacing: float = 2.0,
) -> tuple[np.ndarray, np.ndarray]:
    """HRAC's object layout: apples then bombs at distinct points ``2·(k_x, k_y)``, ``k ∈ {−r/2, …, r/2 − 1}``.

    Each coordinate is drawn as ``2·integers(−r/2, r/2)`` (x then y) and redrawn while the point is closer than
    ``robot_object_spacing`` to the origin (``x² + y² < 4`` excludes (0, 0) only) or already taken. Returns
    ``xy`` (n, 2) float64 and ``is_apple`` (n,) bool, apples first.
    """
    lo, hi = int(-activity_range / 2), int(activity_range / 2)
    taken: set[tuple[int, int]] = set()
    points: list[tuple[int, int]] = []
    for count in (n_apples, n_apples + n_bombs):
        while len(points) < count:
            x = int(rng.integers(lo, hi)) * 2
            y = int(rng.integers(lo, hi)) * 2
            if x * x + y * y < robot_object_spacing**2 or (x, y) in taken:
                continue
            points.append((x, y))
            taken.add((x, y))
    is_apple = np.zeros(len(points), dtype=bool)
    is_apple[:n_apples] = True
    return np.asarray(points, dtype=np.float64).reshape(-1, 2), is_apple


class AntArenaEnv(gymnasium.Env):
    """Base :class:`gymnasium.Env` for the ant tasks: one ``MjModel``/``MjData``, HIRO's reset noise and stepping.

    Extends ``gymnasium.Env`` directly rather than ``gymnasium.envs.mujoco.MujocoEnv`` (which insists on an XML file
    on disk and adds ``mj_rnePostConstraint`` to every step); the physics calls are the same:
    reset = ``mj_resetData`` + noisy ``qpos``/``qvel`` + ``mj_forward``; step = ``ctrl ← a`` then ``mj_step`` × 5.
    MuJoCo clamps ``ctrl`` to ±30 itself. Subclasses define the spaces, ``_task_reset`` and ``step``.
    """

    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": ["rgb_array"],
        "render_fps": round(1 / (TIMESTEP * FRAME_SKIP)),
    }

    def __init__(
        self, walls: Sequence[WallBox], render_mode: str | None = None, width: int = 480, height: int = 480
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}"
            )
        self.walls = tuple(walls)
        self.model = ant_arena_model(self.walls)
        self.data = mujoco.MjData(self.model)
        self.init_qpos = self.data.qpos.copy()
        self.init_qvel = self.data.qvel.copy()
        self.frame_skip = FRAME_SKIP
        self.dt = TIMESTEP * FRAME_SKIP
        self.torso_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "torso")
        self.action_space = gymnasium.spaces.Box(-CTRL_LIMIT, CTRL_LIMIT, (N_ACTUATORS,), np.float32)
        self.render_mode = render_mode
        self._render_size = (height, width)
        self._renderer: mujoco.Renderer | None = None
        self.t = 0

    # ---- physics ----------------------------------------------------------------------------------------------
    def set_state(self, qpos: np.ndarray, qvel: np.ndarray) -> None:
        """Write ``qpos``/``qvel`` and recompute the derived quantities (``mj_forward``), as gymnasium does."""
        self.data.qpos[:] = qpos
        self.data.qvel[:] = qvel
        mujoco.mj_forward(self.model, self.data)

    def _reset_ant(self) -> None:
        mujoco.mj_resetData(self.model, self.data)
        qpos, qvel = sample_reset_state(self.np_random, self.init_qpos, self.init_qvel)
        self.set_state(qpos, qvel)

    def _simulate(self, action: np.ndarray) -> None:
        action = np.asarray(action, dtype=np.float64)
        if action.shape != (N_ACTUATORS,):
            raise ValueError(f"action must have shape ({N_ACTUATORS},), got {action.shape}")
        self.data.ctrl[:] = action
        mujoco.mj_step(self.model, self.data, nstep=self.frame_skip)

    def ant_observation(self) -> np.ndarray:
        """The ant's 29 coordinates: ``qpos[:15]`` then ``qvel[:14]`` (float64)."""
        return np.concatenate([self.data.qpos[:ANT_QPOS_DIM], self.data.qvel[:ANT_QVEL_DIM]])

    @property
    def torso_xy(self) -> np.ndarray:
        """Torso position (x, y) as ``qpos[:2]``."""
        return self.data.qpos[:2].copy()

    # ---- rendering -----------------------------------------------------------------------------------------------
    def render(self) -> np.ndarray | None:
        """Top-down ``rgb_array`` frame (the reference viewer: camera distance 50, elevation −90), or None."""
        if self.render_mode is None:
            return None
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.model, *self._render_size)
            self._camera = mujoco.MjvCamera()
            self._camera.type = mujoco.mjtCamera.mjCAMERA_FREE
            xs = [w.pos[0] for w in self.walls] or [0.0]
            ys = [w.pos[1] for w in self.walls] or [0.0]
            self._camera.lookat[:] = [(min(xs) + max(xs)) / 2, (min(ys) + max(ys)) / 2, 0.0]
            self._camera.distance, self._camera.elevation, self._camera.azimuth = 50.0, -90.0, 90.0
        self._renderer.update_scene(self.data, self._camera)
        return self._renderer.render()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
