"""HRAC's Ant Gather (rllab ``gather_env.py`` with the HIRO ant) as a :class:`gymnasium.Env`.

Extends :class:`hrlfd.envs.ant_model.AntArenaEnv` (a ``gymnasium.Env``). Facts (HRAC, Zhang et al. 2020,
github.com/trzhang0116/HRAC ``envs/gather_env.py`` and the ``GatherEnv`` wrapper of ``envs/__init__.py``):

* arena: four walls at ±11 (half-sizes 11.5 × 0.5 × 1), interior [−10.5, 10.5]²;
* objects: per episode 8 apples and 8 bombs at distinct points of the even grid ``{−10, −8, …, 8}²`` minus (0, 0),
  drawn apples first (:func:`~hrlfd.envs.ant_model.sample_gather_objects`). They are bookkeeping only (no geoms);
* catch: an object whose distance to the torso is < 1 is removed and pays +1 (apple) or −1 (bomb); several may be
  caught in one step. The episode terminates when no object is left; it is truncated after 500 steps. (HRAC's inner
  ant reward has coefficient 0 and its −10 dying cost is unreachable: the ant never ends an episode.)
* sensors: 10 apple and 10 bomb bins over 2π around the torso heading, range 6, intensity ``1 − d/6``, the nearest
  object per bin wins (:func:`~hrlfd.envs.ant_model.gather_sensor_readings`);
* observation (50): ``qpos[:15] ++ qvel[:14] ++ apples(10) ++ bombs(10) ++ [t·0.01]``.

The torso position that catches and senses objects is ``data.xpos`` of the torso body after the step, which is what
the reference reads (``get_body_com("torso")``): MuJoCo computes it inside ``mj_step`` before integrating, so it is
the position at the start of the last physics substep (0.02 s behind ``qpos``). The heading is the yaw of the
current ``qpos`` quaternion, as in the reference.

Random draws come from gymnasium's ``np_random``: the objects, then the ant's qpos and qvel noise (HRAC's order).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import gymnasium
import numpy as np

from hrlfd.envs.ant_model import (
    ANT_QPOS_DIM,
    ANT_QVEL_DIM,
    GATHER_ACTIVITY_RANGE,
    AntArenaEnv,
    gather_sensor_readings,
    gather_walls,
    sample_gather_objects,
    torso_yaw,
)

ANT_GATHER_ENV_ID = "hrlfd/AntGather-v0"  # the same literal as hrlfd.envs.ant_registration
ANT_GATHER_N_BINS = 10
ANT_GATHER_OBS_DIM = ANT_QPOS_DIM + ANT_QVEL_DIM + 2 * ANT_GATHER_N_BINS + 1  # 50
#: time feature scale: observation[49] = t · 0.01.
ANT_GATHER_TIME_SCALE = 0.01
ANT_GATHER_MAX_STEPS = 500
ANT_GATHER_CATCH_RANGE = 1.0
ANT_GATHER_SENSOR_RANGE = 6.0


class AntGatherEnv(AntArenaEnv):
    """Ant Gather: collect apples (+1), avoid bombs (−1) in a walled 21×21 arena.

    Args:
        n_apples, n_bombs: objects per episode (8, 8).
        activity_range: half-width of the object grid; walls at ±(range + 1) (10 ⇒ ±11).
        catch_range: catch radius (1).
        n_bins, sensor_range, sensor_span: the range sensor (10 bins, 6, 2π).
        max_episode_steps: truncation horizon (500).
        render_mode: None or ``"rgb_array"``.

    ``reset(options={"objects": (xy, is_apple)})`` places the objects instead of drawing them (``xy`` (n, 2),
    ``is_apple`` (n,) bool). ``info`` holds ``apples`` and ``bombs``, the numbers caught in the step.
    ``objects_xy``, ``objects_is_apple`` and ``objects_alive`` expose the layout.
    """

    def __init__(
        self,
        n_apples: int = 8,
        n_bombs: int = 8,
        activity_range: float = GATHER_ACTIVITY_RANGE,
        catch_range: float = ANT_GATHER_CATCH_RANGE,
        n_bins: int = ANT_GATHER_N_BINS,
        sensor_range: float = ANT_GATHER_SENSOR_RANGE,
        sensor_span: float = 2 * math.pi,
        max_episode_steps: int = ANT_GATHER_MAX_STEPS,
        render_mode: str | None = None,
    ) -> None:
        super().__init__(gather_walls(activity_range), render_mode=render_mode)
        self.n_apples, self.n_bombs = int(n_apples), int(n_bombs)
        self.activity_range = float(activity_range)
        self.catch_range = float(catch_range)
        self.n_bins, self.sensor_range, self.sensor_span = (
            int(n_bins),
            float(sensor_range),
            float(sensor_span),
        )
        self.max_episode_steps = int(max_episode_steps)
        obs_dim = ANT_QPOS_DIM + ANT_QVEL_DIM + 2 * self.n_bins + 1
        self.observation_space = gymnasium.spaces.Box(-np.inf, np.inf, (obs_dim,), np.float64)
        self.objects_xy = np.zeros((0, 2))
        self.objects_is_apple = np.zeros(0, dtype=bool)
        self.objects_alive = np.zeros(0, dtype=bool)

    @property
    def torso_xy(self) -> np.ndarray:
        """The torso (x, y) that catches and senses: ``data.xpos[torso]`` (see the module docstring)."""
        return self.data.xpos[self.torso_id, :2].copy()

    def sensor_readings(self) -> tuple[np.ndarray, np.ndarray]:
        """Apple and bomb bins (``n_bins`` each) for the current torso position and heading."""
        return gather_sensor_readings(
            self.torso_xy,
            torso_yaw(self.data.qpos[3:7]),
            self.objects_xy,
            self.objects_is_apple,
            self.objects_alive,
            self.n_bins,
            self.sensor_range,
            self.sensor_span,
        )

    def _get_obs(self) -> np.ndarray:
        apples, bombs = self.sensor_readings()
        return np.concatenate([self.ant_observation(), apples, bombs, [self.t * ANT_GATHER_TIME_SCALE]])

    def place_objects(self, xy: Sequence[Sequence[float]], is_apple: Sequence[bool]) -> None:
        """Replace the episode's objects (all alive)."""
        self.objects_xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        self.objects_is_apple = np.asarray(is_apple, dtype=bool).reshape(-1)
        if len(self.objects_is_apple) != len(self.objects_xy):
            raise ValueError("objects: xy and is_apple differ in length")
        self.objects_alive = np.ones(len(self.objects_xy), dtype=bool)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        options = options or {}
        self.t = 0
        if options.get("objects") is not None:
            self.place_objects(*options["objects"])
        else:
            self.place_objects(
                *sample_gather_objects(self.np_random, self.n_apples, self.n_bombs, self.activity_range)
            )
        self._reset_ant()
        return self._get_obs(), {"apples": np.asarray(0), "bombs": np.asarray(0)}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        self._simulate(action)
        self.t += 1
        delta = self.objects_xy - self.torso_xy
        caught = self.objects_alive & (np.sum(delta * delta, axis=-1) < self.catch_range**2)
        apples = int(np.sum(caught & self.objects_is_apple))
        bombs = int(np.sum(caught & ~self.objects_is_apple))
        self.objects_alive = self.objects_alive & ~caught
        terminated = not bool(self.objects_alive.any())
        truncated = self.t >= self.max_episode_steps
        info = {"apples": np.asarray(apples), "bombs": np.asarray(bombs)}
        return self._get_obs(), float(apples - bombs), terminated, truncated, info
