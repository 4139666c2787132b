"""N HIRO ants stepped closed-loop on MuJoCo's thread pool, as the common base of the batched TorchRL ant envs.

:class:`AntBatchEnvBase` extends :class:`torchrl.envs.EnvBase` with ``batch_size = [N]``. The N simulations share
one ``MjModel`` and are held by :class:`mujoco.batch.Batch` (MuJoCo ≥ 4): each is one ``mjSTATE_INTEGRATION`` row, a
step writes the N control rows and runs ``mj_step`` × 5 per simulation on ``nthread`` threads, and MuJoCo documents
(and ``tests/test_ant_envs.py`` checks) that the result is bit-identical to a loop over one ``MjData`` per
simulation — i.e. to :class:`~hrlfd.envs.ant_maze.AntMazeEnv` / :class:`~hrlfd.envs.ant_gather.AntGatherEnv` given
the same state and actions. TorchRL's per-step cost (TensorDict plumbing, specs) is paid once per batch instead of
once per ant.

Per-env auto-reset is TorchRL's: a task's ``_reset`` reads the ``"_reset"`` mask (N, 1) that ``rollout(...,
break_when_any_done=False)`` and the collectors pass (:meth:`AntBatchEnvBase._reset_ids`), resets those rows only
and returns the observation of all N.

Seeding: env i owns ``numpy.random.default_rng(seed + i)`` and draws exactly what the gymnasium env draws from
``np_random`` after ``reset(seed=seed + i)``, in the same order, so env i of a batch seeded ``s`` replays the single
env seeded ``s + i`` (episodes after the first included, since both streams continue).
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import mujoco.batch
import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from hrlfd.envs.ant_model import (
    ANT_QPOS_DIM,
    ANT_QVEL_DIM,
    CTRL_LIMIT,
    FRAME_SKIP,
    N_ACTUATORS,
    WallBox,
    ant_arena_model,
    sample_reset_state,
)

_NO_STAGE = mujoco.mjtStage.mjSTAGE_NONE.value


class AntBatchEnvBase(EnvBase):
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
