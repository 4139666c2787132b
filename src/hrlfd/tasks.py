"""The tasks of the continuous two-level agent: what differs between Ant Maze, Ant Gather, door-open and drawer-open.

Every task implements :class:`Task` in full: its env, widths, goal space φ(s) = s[:goal_dim], what the controller
is blind to, the adjacency graph's cell size, the evaluation seeds, whether it has a success, its demo checks, its
batched env, what the manager reads, its video frames, and the config values it derives (:meth:`Task.resolve`).
:func:`get_task` returns one by its recipe name; the Meta-World ones are built on first use, because importing
Meta-World patches it for mujoco 4 (:mod:`hrlfd.envs.metaworld_compat`), which the Ant tasks do not need.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any, Protocol

from hrlfd.config import require
from hrlfd.envs.ant_gather import ANT_GATHER_ENV_ID, ANT_GATHER_OBS_DIM
from hrlfd.envs.ant_maze import ANT_MAZE_ENV_ID, ANT_MAZE_OBS_DIM
from hrlfd.envs.ant_model import CTRL_LIMIT, N_ACTUATORS

#: The recipe names of the continuous tasks.
TASK_NAMES = ("ant_maze", "ant_gather", "door_open", "drawer_open")
#: The keys a Meta-World config may leave null (:meth:`MetaWorldTask.resolve` derives them); Ant sets them all.
DERIVED_KEYS = ("m", "subgoal_scale", "man_noise", "man_policy_noise", "man_noise_clip")
#: Meta-World's ``action_scale``: the largest mocap move per axis and step (metres).
HAND_STEP = 0.01


class Task(Protocol):
    """What the continuous recipe asks of a task.

    Attributes:
        name: the recipe name (``ant_maze`` …); env_id: the id its demos carry.
        obs_dim: the observation's width; goal_dim: d of the goal space φ(s) = s[:d].
        action_dim, action_limit: the controller's actions, in [−limit, limit].
        n_masked: leading state dims the controller is blind to (HRAC's no-xy: 2; 0: it sees the whole state).
        cell_size: the adjacency graph's cells are round(φ(s) / cell_size); ψ reads φ / cell_size.
        eval_seed_offset: the evaluation env is seeded ``seed + eval_seed_offset``.
    """

    name: str
    env_id: str
    obs_dim: int
    goal_dim: int
    action_dim: int
    action_limit: float
    n_masked: int
    cell_size: float
    eval_seed_offset: int

    @property
    def has_success(self) -> bool:
        """Whether evaluation reports a success rate (else ``eval_success`` is NaN: the metric is the return)."""

    @property
    def goal_key(self) -> str | None:
        """The task goal the manager reads beside the observation (Ant Maze: ``desired_goal``), or None."""

    @property
    def manager_keys(self) -> list[str]:
        """The manager's input keys: ``observation`` (and :attr:`goal_key`)."""

    @property
    def waypoint_anchor(self) -> tuple[int, int] | None:
        """Observation indices that A²'s waypoints are relative to (:class:`~hrlfd.transforms.WaypointSchedule`'s
        ``anchor``), or None: absolute waypoints."""

    @property
    def waypoint_final(self) -> str | tuple[int, int] | None:
        """Where A²'s last waypoint, the task's goal in goal space, is read at reset (a key or observation
        indices), or None where the task has no goal (A² does not apply)."""

    def register_validators(self) -> None:
        """Make this task's demo checks known to :data:`hrlfd.data.demo.ENV_VALIDATORS`."""

    def base_env(self, cfg: Any, batch: int, seed: int, evaluate: bool = False) -> Any:
        """The batched env of ``batch`` episodes seeded ``seed`` (``evaluate``: the evaluation protocol)."""

    def video_frames(self, env: Any, cfg: Any) -> Any:
        """A :class:`hrlfd.video.MujocoFrames` on the one sub-env of ``env`` (a transformed env of batch 1)."""

    def resolve(self, cfg: Any) -> None:
        """Fill the keys ``cfg`` leaves null that this task derives, and check its own limits (one-line errors)."""


def _camera(name: str) -> str | int:
    """``free``: MuJoCo's free camera (-1); any other name: that camera of the model."""
    return -1 if name == "free" else name


@dataclass(frozen=True)
class AntTask:
    """HIRO's Ant Maze (the manager sees (s, G); success = reaching G) or HRAC's Ant Gather (s only; the return)."""

    name: str
    env_id: str
    obs_dim: int
    has_goal: bool
    goal_dim: int = 2
    action_dim: int = N_ACTUATORS
    action_limit: float = float(CTRL_LIMIT)
    n_masked: int = 2
    cell_size: float = 1.0
    eval_seed_offset: int = 100

    @property
    def has_success(self) -> bool:
        return self.has_goal

    @property
    def goal_key(self) -> str | None:
        return "desired_goal" if self.has_goal else None

    @property
    def manager_keys(self) -> list[str]:
        return ["observation", "desired_goal"] if self.has_goal else ["observation"]

    @property
    def waypoint_anchor(self) -> tuple[int, int] | None:
        """The maze does not move: A²'s waypoints are absolute."""
        return None

    @property
    def waypoint_final(self) -> str | None:
        """A²'s last waypoint, the episode's goal G (training draws it per episode); Gather has none."""
        return "desired_goal" if self.has_goal else None

    def register_validators(self) -> None:
        from hrlfd.data.ant_demos import register_ant_validators

        register_ant_validators()

    def base_env(self, cfg: Any, batch: int, seed: int, evaluate: bool = False):
        from hrlfd.envs.ant_batch import AntGatherBatchEnv, AntMazeBatchEnv

        steps = cfg.eval_steps if evaluate else cfg.max_steps
        if self.has_goal:
            return AntMazeBatchEnv(
                batch,
                evaluate=evaluate,
                terminate_on_success=evaluate,  # HRAC's evaluation stops an episode at its first success
                max_episode_steps=steps,
                nthread=cfg.nthread,
                seed=seed,
            )
        return AntGatherBatchEnv(batch, max_episode_steps=steps, nthread=cfg.nthread, seed=seed)

    def video_frames(self, env: Any, cfg: Any):
        """Frames of simulation 0 of the env's ``mujoco.batch.Batch`` (copied into an ``MjData`` per frame);
        ``video_camera=track`` follows the ant's torso."""
        from hrlfd.video import BatchFrames

        base = env.base_env
        if cfg.video_camera == "track":
            return BatchFrames(base.model, base.sim, track=base.torso_id)
        return BatchFrames(base.model, base.sim, camera=_camera(cfg.video_camera))

    def resolve(self, cfg: Any) -> None:
        missing = [key for key in DERIVED_KEYS if getattr(cfg, key) is None]
        require(
            not missing,
            f"{self.name} needs a value for {', '.join(missing)} (only Meta-World derives null ones)",
        )
        require(cfg.protocol is None, f"protocol is Meta-World's; {self.name} has none, got {cfg.protocol!r}")


@dataclass(frozen=True)
class MetaWorldTask:
    """A Meta-World MT1 task: hand xyz goals on 2 cm cells, 4 actions in ±1, nothing masked, success from the env
    (the task goal is inside the observation: the manager reads ``observation`` only)."""

    name: str
    env_id: str
    obs_dim: int
    action_dim: int
    goal_dim: int = 3
    action_limit: float = 1.0
    n_masked: int = 0
    cell_size: float = 0.02
    eval_seed_offset: int = 1000

    @property
    def has_success(self) -> bool:
        return True

    @property
    def goal_key(self) -> str | None:
        return None

    @property
    def manager_keys(self) -> list[str]:
        return ["observation"]

    @property
    def waypoint_anchor(self) -> tuple[int, int] | None:
        """A²'s waypoints follow the object, whose position (obs[4:7]) each variation moves."""
        from hrlfd.envs.metaworld_facts import OBJECT_SLICE

        return (OBJECT_SLICE.start, OBJECT_SLICE.stop)

    @property
    def waypoint_final(self) -> tuple[int, int] | None:
        """A²'s last waypoint: the task's goal xyz (obs[36:39]) as the hand's target."""
        from hrlfd.envs.metaworld_facts import GOAL_SLICE

        return (GOAL_SLICE.start, GOAL_SLICE.stop)

    def register_validators(self) -> None:
        from hrlfd.data.metaworld_demos import register_metaworld_validators

        register_metaworld_validators()

    def base_env(self, cfg: Any, batch: int, seed: int, evaluate: bool = False):
        from hrlfd.envs.metaworld_batch import MetaWorldBatchEnv

        return MetaWorldBatchEnv(
            self.name,
            batch,
            seed=seed,
            max_episode_steps=cfg.eval_steps if evaluate else cfg.max_steps,
            terminate_on_success=evaluate,
        )

    def video_frames(self, env: Any, cfg: Any):
        """Frames of the one sub-env (Meta-World's cameras are upside down, hence the flip)."""
        from hrlfd.video import MujocoFrames

        base = env.base_env.envs[0].unwrapped
        return MujocoFrames(base.model, base.data, camera=_camera(cfg.video_camera), flip=True)

    def resolve(self, cfg: Any) -> None:
        """Meta-World's horizon; null ``m``, ``subgoal_scale`` and manager noises from k and the workspace: σ =
        min(k · 1 cm, ½ · the workspace's smallest extent), exploration 0.6 σ, target smoothing 0.02 σ clipped at
        0.05 σ (``docs/results/continuous_design_notes.md``)."""
        from hrlfd.envs.metaworld_facts import HAND_WORKSPACE, MAX_PATH_LENGTH

        require(
            1 <= cfg.max_steps <= MAX_PATH_LENGTH and 1 <= cfg.eval_steps <= MAX_PATH_LENGTH,
            f"max_steps and eval_max_steps must lie in 1..{MAX_PATH_LENGTH} (Meta-World's horizon), "
            f"got {cfg.max_steps} and {cfg.eval_steps}",
        )
        require(cfg.k >= 1, f"k must be ≥ 1, got {cfg.k}")
        if cfg.m is None:
            cfg.m = float(reach_radius(self.name, cfg.k))
        if cfg.subgoal_scale is None:
            low, high = HAND_WORKSPACE.get(self.name, HAND_WORKSPACE["door_open"])
            half = min(h - lo for lo, h in zip(low, high)) / 2
            cfg.subgoal_scale = round(min(cfg.k * HAND_STEP, half), 6)
        for key, ratio in (("man_noise", 0.6), ("man_policy_noise", 0.02), ("man_noise_clip", 0.05)):
            if getattr(cfg, key) is None and cfg.subgoal_scale is not None:
                setattr(cfg, key, ratio * cfg.subgoal_scale)


def reach_radius(task: str, k: int) -> int:
    """The reachability radius m (steps) that keeps every task variation's object inside the demo's region G_R.

    The hand moves ≤ ``HAND_STEP`` per axis and step, so d_st between two hand positions is at least their
    Chebyshev distance over ``HAND_STEP``. One demo shows one variation; another variation's object can lie the
    widest side of :data:`~hrlfd.envs.metaworld_env.OBJECT_RANGE` away. m = k + ⌈that side / HAND_STEP⌉ keeps
    it within m steps of the demo's states, with one segment to spare: drawer 5 + 20 = 25, door 5 + 10 = 15.
    Unknown tasks get the widest range of the two.
    """
    from hrlfd.envs.metaworld_facts import OBJECT_RANGE

    ranges = [OBJECT_RANGE[task]] if task in OBJECT_RANGE else list(OBJECT_RANGE.values())
    side = max(h - lo for low, high in ranges for lo, h in zip(low, high))
    return k + math.ceil(round(side / HAND_STEP, 6))


@functools.cache
def get_task(name: str) -> Task:
    """The task of recipe ``name`` (one of :data:`TASK_NAMES`)."""
    if name == "ant_maze":
        return AntTask("ant_maze", ANT_MAZE_ENV_ID, ANT_MAZE_OBS_DIM, has_goal=True)
    if name == "ant_gather":
        return AntTask("ant_gather", ANT_GATHER_ENV_ID, ANT_GATHER_OBS_DIM, has_goal=False)
    if name in ("door_open", "drawer_open"):
        from hrlfd.envs.metaworld_facts import ACTION_DIM, METAWORLD_DEMO_ENV_IDS, OBS_DIM

        return MetaWorldTask(name, METAWORLD_DEMO_ENV_IDS[name], OBS_DIM, ACTION_DIM)
    raise KeyError(name)


def task_of_env(env_id: str) -> Task:
    """The task whose demos carry ``env_id``."""
    return next(t for t in map(get_task, TASK_NAMES) if t.env_id == env_id)
