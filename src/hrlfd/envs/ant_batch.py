"""Batched Ant Maze / Ant Gather as TorchRL envs: N ants stepped closed-loop on MuJoCo's thread pool.

Extends :class:`torchrl.envs.EnvBase` with ``batch_size = [N]``. The N simulations share one ``MjModel`` and are
held by :class:`mujoco.batch.Batch` (MuJoCo ≥ 4): each is one ``mjSTATE_INTEGRATION`` row, a step writes the N
control rows and runs ``mj_step`` × 5 per simulation on ``nthread`` threads, and MuJoCo documents (and
``tests/test_ant_envs.py`` checks) that the result is bit-identical to a loop over one ``MjData`` per simulation —
i.e. to :class:`~hrlfd.envs.ant_maze.AntMazeEnv` / :class:`~hrlfd.envs.ant_gather.AntGatherEnv` given the same state
and actions. TorchRL's per-step cost (TensorDict plumbing, specs) is paid once per batch instead of once per ant.

Per-env auto-reset is TorchRL's: ``_reset`` reads the ``"_reset"`` mask (N, 1) that ``rollout(...,
break_when_any_done=False)`` and the collectors pass, resets those rows only and returns the observation of all N.

Seeding: env i owns ``numpy.random.default_rng(seed + i)`` and draws exactly what the gymnasium env draws from
``np_random`` after ``reset(seed=seed + i)``, in the same order, so env i of a batch seeded ``s`` replays the single
env seeded ``s + i`` (episodes after the first included, since both streams continue).

Keys (all with leading dim N): Ant Maze ``observation`` (30), ``achieved_goal`` (2), ``desired_goal`` (2),
``success`` (1, bool); Ant Gather ``observation`` (50); both ``reward`` (1), ``done``/``terminated``/``truncated`` (1).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import mujoco.batch
import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from hrlfd.envs.ant_gather import (
    ANT_GATHER_CATCH_RANGE,
    ANT_GATHER_MAX_STEPS,
    ANT_GATHER_N_BINS,
    ANT_GATHER_SENSOR_RANGE,
    ANT_GATHER_TIME_SCALE,
)
from hrlfd.envs.ant_maze import (
    ANT_MAZE_EVAL_GOAL,
    ANT_MAZE_MAX_STEPS,
    ANT_MAZE_OBS_DIM,
    ANT_MAZE_SUCCESS_DISTANCE,
    ANT_MAZE_TIME_SCALE,
    sample_maze_goal,
)
from hrlfd.envs.ant_model import (
    ANT_QPOS_DIM,
    ANT_QVEL_DIM,
    CTRL_LIMIT,
    FRAME_SKIP,
    GATHER_ACTIVITY_RANGE,
    MAZE_HEIGHT,
    MAZE_SIZE_SCALING,
    N_ACTUATORS,
    U_MAZE,
    WallBox,
    ant_arena_model,
    gather_sensor_readings,
    gather_walls,
    maze_walls,
    sample_gather_objects,
    sample_reset_state,
    torso_yaw,
)

_NO_STAGE = mujoco.mjtStage.mjSTAGE_NONE.value


class _AntBatchEnv(EnvBase):
    """Common part: the ``mujoco.batch.Batch`` of N ants, per-env generators and step counters, the specs."""

    _bind_xpos = False

    def __init__(
        self,
        walls: Sequence[WallBox],
        num_envs: int,
        obs_dim: int,
        max_episode_steps: int,
        nthread: int,
        dtype: torch.dtype,
        device: torch.device | str | None,
        seed: int | None,
    ) -> None:
        super().__init__(device=device, batch_size=torch.Size([int(num_envs)]))
        n = int(num_envs)
        self.num_envs = n
        self.obs_dim = int(obs_dim)
        self.max_episode_steps = int(max_episode_steps)
        self.dtype = dtype
        self.model = ant_arena_model(walls)
        self.sim = mujoco.batch.Batch(self.model, n, nthread=int(nthread))
        self._qpos = self.sim.bind("qpos")
        self._qvel = self.sim.bind("qvel")
        self._ctrl = self.sim.bind("ctrl")
        data0 = mujoco.MjData(self.model)
        self._qpos0, self._qvel0 = data0.qpos.copy(), data0.qvel.copy()
        self.torso_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "torso")
        self._xpos = self.sim.bind("xpos") if self._bind_xpos else None
        self._t = np.zeros(n, dtype=np.int64)
        self._obs = np.zeros((n, self.obs_dim), dtype=np.float64)
        self._rngs = [np.random.default_rng() for _ in range(n)]
        bs = self.batch_size
        self.action_spec = Bounded(
            -CTRL_LIMIT, CTRL_LIMIT, (*bs, N_ACTUATORS), dtype=dtype, device=self.device
        )
        self.reward_spec = Unbounded((*bs, 1), dtype=dtype, device=self.device)
        flag = Categorical(2, (*bs, 1), dtype=torch.bool, device=self.device)
        self.full_done_spec = Composite(
            done=flag.clone(), terminated=flag.clone(), truncated=flag.clone(), shape=bs, device=self.device
        )
        if seed is not None:
            self.set_seed(seed)

    # ---- helpers --------------------------------------------------------------------------------------------------
    def _tensor(self, array: np.ndarray) -> torch.Tensor:
        """A copy of ``array`` as a tensor of the env's dtype (never a view of the reused buffers)."""
        return torch.tensor(array, dtype=self.dtype, device=self.device)

    def _flag(self, array: np.ndarray) -> torch.Tensor:
        return torch.as_tensor(array, dtype=torch.bool, device=self.device).reshape(self.num_envs, 1)

    def _write_ant_obs(self) -> None:
        """``observation[:, :29] = [qpos[:15], qvel[:14]]`` for all N."""
        self._obs[:, :ANT_QPOS_DIM] = self._qpos[:, :ANT_QPOS_DIM]
        self._obs[:, ANT_QPOS_DIM : ANT_QPOS_DIM + ANT_QVEL_DIM] = self._qvel[:, :ANT_QVEL_DIM]

    def _reset_ids(self, tensordict: TensorDictBase | None) -> np.ndarray:
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict.get("_reset").reshape(self.num_envs).cpu().numpy()
            return np.flatnonzero(mask)
        return np.arange(self.num_envs)

    def _reset_ants(self, ids: np.ndarray) -> None:
        """``mj_resetData`` + HIRO's noisy qpos/qvel + ``mj_forward`` for the simulations ``ids``."""
        if len(ids) == 0:
            return
        self.sim.reset(ids, stage=_NO_STAGE)
        for i in ids:
            qpos, qvel = sample_reset_state(self._rngs[i], self._qpos0, self._qvel0)
            self._qpos[i] = qpos
            self._qvel[i] = qvel
        self.sim.forward(ids)
        self._t[ids] = 0

    def _simulate(self, tensordict: TensorDictBase) -> None:
        self._ctrl[:] = tensordict.get("action").detach().reshape(self.num_envs, N_ACTUATORS).cpu().numpy()
        self.sim.step(nstep=FRAME_SKIP)
        self._t += 1

    def _set_seed(self, seed: int | None) -> None:
        if seed is None:
            self._rngs = [np.random.default_rng() for _ in range(self.num_envs)]
        else:
            self._rngs = [np.random.default_rng(int(seed) + i) for i in range(self.num_envs)]

    @property
    def qpos(self) -> np.ndarray:
        """Live (N, 15) view of the simulations' ``qpos`` (read-only use; write through :meth:`place_ant`)."""
        return self._qpos

    @property
    def qvel(self) -> np.ndarray:
        """Live (N, 14) view of the simulations' ``qvel``."""
        return self._qvel

    # ---- checkpoints ----------------------------------------------------------------------------------------------
    def runtime_state(self) -> dict:
        """What a checkpoint needs to continue the N episodes exactly: the simulations' ``mjSTATE_INTEGRATION``
        rows (qpos, qvel, act, warm start, ctrl, time, …), the step counters, the generators and the task's own
        state (:meth:`_task_state`). Tensors and plain Python values (:func:`hrlfd.checkpoint.to_plain`), so a
        checkpoint loads with ``weights_only=True``."""
        from hrlfd.checkpoint import to_plain

        return to_plain(
            {
                "sim_state": np.array(self.sim.state, copy=True),
                "t": self._t.copy(),
                "rngs": [r.bit_generator.state for r in self._rngs],
                **self._task_state(),
            }
        )

    def load_runtime_state(self, state: dict) -> None:
        """Inverse of :meth:`runtime_state`; the derived fields (``xpos`` …) are recomputed by ``mj_forward``."""
        from hrlfd.checkpoint import from_plain

        state = from_plain(state)
        sim_state = np.asarray(state["sim_state"])
        if sim_state.shape != (self.num_envs, self.sim.nstate):
            raise ValueError(
                f"runtime state of shape {sim_state.shape} for {self.num_envs} simulations of "
                f"{self.sim.nstate} state entries"
            )
        self.sim.state[...] = sim_state  # in place: ``state`` is the rows array the batch steps
        self.sim.forward()
        self._t = np.array(state["t"], dtype=np.int64, copy=True)
        rngs = [np.random.default_rng() for _ in range(self.num_envs)]
        for r, st in zip(rngs, state["rngs"]):
            r.bit_generator.state = st
        self._rngs = rngs
        self._load_task_state(state)

    def _task_state(self) -> dict:
        return {}

    def _load_task_state(self, state: dict) -> None:
        pass

    def place_ant(self, env_id: int, qpos: np.ndarray, qvel: np.ndarray) -> None:
        """Write env ``env_id``'s ``qpos``/``qvel`` and run ``mj_forward`` on it (the single env's ``set_state``)."""
        self._qpos[env_id] = qpos
        self._qvel[env_id] = qvel
        self.sim.forward(np.asarray([env_id], dtype=np.int64))


class AntMazeBatchEnv(_AntBatchEnv):
    """N HIRO Ant Mazes (see :mod:`hrlfd.envs.ant_maze` for the task) as one TorchRL env, ``batch_size = [N]``.

    Args:
        num_envs: N.
        evaluate: every episode uses the evaluation goal (0, 16) (else goals ``U([−4, 20]²)``).
        goal: a fixed goal for every episode (overrides ``evaluate``).
        max_episode_steps: truncation horizon (500).
        terminate_on_success: terminate at the first step with distance < 5 (HRAC's evaluation).
        nthread: MuJoCo batch threads, the caller's included (0: all CPUs).
        dtype: dtype of observations, actions and rewards (float32; float64 reproduces the gymnasium env exactly).
        seed: env i draws from ``default_rng(seed + i)``.
    """

    def __init__(
        self,
        num_envs: int = 16,
        *,
        evaluate: bool = False,
        goal: Sequence[float] | None = None,
        max_episode_steps: int = ANT_MAZE_MAX_STEPS,
        terminate_on_success: bool = False,
        structure: Sequence[Sequence[int | str]] = U_MAZE,
        scaling: float = MAZE_SIZE_SCALING,
        height: float = MAZE_HEIGHT,
        nthread: int = 0,
        dtype: torch.dtype = torch.float32,
        device: torch.device | str | None = None,
        seed: int | None = None,
    ) -> None:
        self.evaluate = bool(evaluate)
        self.fixed_goal = None if goal is None else np.asarray(goal, dtype=np.float64).reshape(2)
        self.terminate_on_success = bool(terminate_on_success)
        super().__init__(
            maze_walls(structure, scaling, height),
            num_envs,
            ANT_MAZE_OBS_DIM,
            max_episode_steps,
            nthread,
            dtype,
            device,
            seed,
        )
        n, bs = self.num_envs, self.batch_size
        self._goal = np.tile(np.asarray(ANT_MAZE_EVAL_GOAL, dtype=np.float64), (n, 1))
        self.observation_spec = Composite(
            observation=Unbounded((*bs, ANT_MAZE_OBS_DIM), dtype=dtype, device=self.device),
            achieved_goal=Unbounded((*bs, 2), dtype=dtype, device=self.device),
            desired_goal=Unbounded((*bs, 2), dtype=dtype, device=self.device),
            success=Categorical(2, (*bs, 1), dtype=torch.bool, device=self.device),
            shape=bs,
            device=self.device,
        )

    @property
    def goal(self) -> np.ndarray:
        """The (N, 2) goals of the current episodes."""
        return self._goal

    def _task_state(self) -> dict:
        return {"goal": self._goal.copy()}

    def _load_task_state(self, state: dict) -> None:
        self._goal = np.array(state["goal"], dtype=np.float64, copy=True)

    def _observe(self) -> tuple[dict[str, torch.Tensor], np.ndarray]:
        self._write_ant_obs()
        self._obs[:, ANT_MAZE_OBS_DIM - 1] = self._t * ANT_MAZE_TIME_SCALE
        xy = self._obs[:, :2]
        diff = xy - self._goal
        dist = np.sqrt(np.sum(diff * diff, axis=-1))
        out = {
            "observation": self._tensor(self._obs),
            "achieved_goal": self._tensor(xy),
            "desired_goal": self._tensor(self._goal),
            "success": self._flag(dist < ANT_MAZE_SUCCESS_DISTANCE),
        }
        return out, dist

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        ids = self._reset_ids(tensordict)
        self._reset_ants(ids)
        for i in ids:
            if self.fixed_goal is not None:
                self._goal[i] = self.fixed_goal
            elif self.evaluate:
                self._goal[i] = ANT_MAZE_EVAL_GOAL
            else:
                self._goal[i] = sample_maze_goal(self._rngs[i])
        out, _ = self._observe()
        false = self._flag(np.zeros(self.num_envs, dtype=bool))
        return TensorDict(
            {**out, "done": false, "terminated": false.clone(), "truncated": false.clone()},
            batch_size=self.batch_size,
            device=self.device,
        )

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        self._simulate(tensordict)
        out, dist = self._observe()
        terminated = (dist < ANT_MAZE_SUCCESS_DISTANCE) & self.terminate_on_success
        truncated = self._t >= self.max_episode_steps
        return TensorDict(
            {
                **out,
                "reward": self._tensor(-dist).reshape(self.num_envs, 1),
                "done": self._flag(terminated | truncated),
                "terminated": self._flag(terminated),
                "truncated": self._flag(truncated),
            },
            batch_size=self.batch_size,
            device=self.device,
        )


class AntGatherBatchEnv(_AntBatchEnv):
    """N HRAC Ant Gathers (see :mod:`hrlfd.envs.ant_gather` for the task) as one TorchRL env, ``batch_size = [N]``.

    Catching and sensing are vectorised over the N envs and their 16 objects: per env the objects are rows of
    ``objects_xy`` (N, K, 2), ``objects_is_apple`` and ``objects_alive`` (N, K); the torso position is the batch's
    ``xpos`` of the torso, as in the single env.

    Args:
        num_envs: N.
        n_apples, n_bombs, activity_range, catch_range, n_bins, sensor_range: as :class:`AntGatherEnv`.
        max_episode_steps: truncation horizon (500).
        nthread, dtype, device, seed: as :class:`AntMazeBatchEnv`.
    """

    _bind_xpos = True

    def __init__(
        self,
        num_envs: int = 16,
        *,
        n_apples: int = 8,
        n_bombs: int = 8,
        activity_range: float = GATHER_ACTIVITY_RANGE,
        catch_range: float = ANT_GATHER_CATCH_RANGE,
        n_bins: int = ANT_GATHER_N_BINS,
        sensor_range: float = ANT_GATHER_SENSOR_RANGE,
        max_episode_steps: int = ANT_GATHER_MAX_STEPS,
        nthread: int = 0,
        dtype: torch.dtype = torch.float32,
        device: torch.device | str | None = None,
        seed: int | None = None,
    ) -> None:
        self.n_apples, self.n_bombs = int(n_apples), int(n_bombs)
        self.activity_range, self.catch_range = float(activity_range), float(catch_range)
        self.n_bins, self.sensor_range, self.sensor_span = int(n_bins), float(sensor_range), 2 * math.pi
        obs_dim = ANT_QPOS_DIM + ANT_QVEL_DIM + 2 * self.n_bins + 1
        super().__init__(
            gather_walls(activity_range), num_envs, obs_dim, max_episode_steps, nthread, dtype, device, seed
        )
        n, k, bs = self.num_envs, self.n_apples + self.n_bombs, self.batch_size
        self.objects_xy = np.zeros((n, k, 2))
        self.objects_is_apple = np.zeros((n, k), dtype=bool)
        self.objects_alive = np.zeros((n, k), dtype=bool)
        self.observation_spec = Composite(
            observation=Unbounded((*bs, obs_dim), dtype=dtype, device=self.device),
            shape=bs,
            device=self.device,
        )

    @property
    def torso_xy(self) -> np.ndarray:
        """(N, 2) torso positions that catch and sense (``xpos`` of the torso, as the single env)."""
        return self._xpos[:, self.torso_id, :2]

    def _task_state(self) -> dict:
        return {
            "objects_xy": self.objects_xy.copy(),
            "objects_is_apple": self.objects_is_apple.copy(),
            "objects_alive": self.objects_alive.copy(),
        }

    def _load_task_state(self, state: dict) -> None:
        self.objects_xy = np.array(state["objects_xy"], dtype=np.float64, copy=True)
        self.objects_is_apple = np.array(state["objects_is_apple"], dtype=bool, copy=True)
        self.objects_alive = np.array(state["objects_alive"], dtype=bool, copy=True)

    def place_objects(self, env_id: int, xy: np.ndarray, is_apple: np.ndarray) -> None:
        """Replace env ``env_id``'s objects (``n_apples + n_bombs`` of them, all alive)."""
        self.objects_xy[env_id] = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        self.objects_is_apple[env_id] = np.asarray(is_apple, dtype=bool).reshape(-1)
        self.objects_alive[env_id] = True

    def _observe(self) -> dict[str, torch.Tensor]:
        self._write_ant_obs()
        apples, bombs = gather_sensor_readings(
            self.torso_xy,
            torso_yaw(self._qpos[:, 3:7]),
            self.objects_xy,
            self.objects_is_apple,
            self.objects_alive,
            self.n_bins,
            self.sensor_range,
            self.sensor_span,
        )
        k0 = ANT_QPOS_DIM + ANT_QVEL_DIM
        self._obs[:, k0 : k0 + self.n_bins] = apples
        self._obs[:, k0 + self.n_bins : k0 + 2 * self.n_bins] = bombs
        self._obs[:, -1] = self._t * ANT_GATHER_TIME_SCALE
        return {"observation": self._tensor(self._obs)}

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        ids = self._reset_ids(tensordict)
        for i in ids:  # objects first, then the ant's noise: the single env's order
            self.place_objects(
                i, *sample_gather_objects(self._rngs[i], self.n_apples, self.n_bombs, self.activity_range)
            )
        self._reset_ants(ids)
        false = self._flag(np.zeros(self.num_envs, dtype=bool))
        return TensorDict(
            {**self._observe(), "done": false, "terminated": false.clone(), "truncated": false.clone()},
            batch_size=self.batch_size,
            device=self.device,
        )

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        self._simulate(tensordict)
        delta = self.objects_xy - self.torso_xy[:, None, :]
        caught = self.objects_alive & (np.sum(delta * delta, axis=-1) < self.catch_range**2)
        reward = np.sum(caught & self.objects_is_apple, axis=-1) - np.sum(
            caught & ~self.objects_is_apple, axis=-1
        )
        self.objects_alive &= ~caught
        terminated = ~self.objects_alive.any(axis=-1)
        truncated = self._t >= self.max_episode_steps
        return TensorDict(
            {
                **self._observe(),
                "reward": self._tensor(reward.astype(np.float64)).reshape(self.num_envs, 1),
                "done": self._flag(terminated | truncated),
                "terminated": self._flag(terminated),
                "truncated": self._flag(truncated),
            },
            batch_size=self.batch_size,
            device=self.device,
        )
