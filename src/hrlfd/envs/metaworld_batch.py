"""N Meta-World MT1 envs of one task as one batched TorchRL env, stepped in this process, checkpointable exactly.

Extends :class:`torchrl.envs.EnvBase` with ``batch_size = [N]``. Each sub-env is the
:class:`~hrlfd.envs.metaworld_env.MetaWorldGymAdapter` chain that :func:`~hrlfd.envs.metaworld_env.make_metaworld_env`
builds (same patches, float32 observations, ``success`` as a bool), without TorchRL's per-env wrapper; a step loops
over the N gymnasium envs and builds one ``[N]`` TensorDict.

Why not :class:`torchrl.envs.SerialEnv` / :class:`~torchrl.envs.ParallelEnv`: Meta-World has no batched physics, so
the N envs step one after another anyway; on the 2 shared cores here ParallelEnv(2) and SerialEnv(2) were both slower
than one env, SerialEnv pays TorchRL's per-step plumbing N times, and neither can save its sub-envs' MuJoCo state,
which the resumable trainer needs (``runtime_state``/``load_runtime_state``, read by
:func:`hrlfd.checkpoint.env_runtime_state`).

Seeding: sub-env i is ``make_metaworld_env(task, seed + i)``: its own 50 object/goal variations and pick order, so a
batch seeded ``s`` and one seeded ``s + 1000`` see disjoint held-out variations.

Keys (leading dim N): ``observation`` (39) float32, ``success`` (1) bool, ``reward`` (1) float32,
``done``/``terminated``/``truncated`` (1) bool. Auto-reset follows TorchRL's ``"_reset"`` mask.

Exact runtime state (checked bit-for-bit through resets in ``tests/test_metaworld_agent.py``): per sub-env the MuJoCo
``mjSTATE_INTEGRATION`` vector, the model arrays Meta-World rewrites at reset (object and goal placement), the
scalar/array attributes of the base ``SawyerXYZEnv`` (``curr_path_length``, ``_prev_obs``, ``_target_pos``, …), its
``np_random`` state (which also picks the next variation) and the step counters of both ``TimeLimit`` wrappers.
"""

from __future__ import annotations

import copy
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from hrlfd.envs.metaworld_env import (
    ACTION_DIM,
    HAND_SLICE,
    MAX_PATH_LENGTH,
    OBS_DIM,
    hand_workspace,
    make_metaworld_env,
)

_MJ_STATE = mujoco.mjtState.mjSTATE_INTEGRATION
#: Model arrays that Meta-World's ``reset_model``/``set_task`` write (object, goal and site placement).
_MODEL_FIELDS = (
    "body_pos",
    "body_quat",
    "site_pos",
    "site_quat",
    "geom_pos",
    "geom_quat",
    "eq_data",
    "qpos0",
)
_PLAIN = (np.ndarray, np.generic, int, float, bool, str, tuple, type(None))


def _chain(env: gym.Env) -> list[gym.Env]:
    """The wrapper chain from ``env`` down to the base env (last)."""
    out = [env]
    while isinstance(env, gym.Wrapper):
        env = env.env
        out.append(env)
    return out


def gym_env_state(env: gym.Env) -> dict[str, Any]:
    """The runtime state of one Meta-World gymnasium chain (see the module doc): plain arrays and dicts."""
    chain = _chain(env)
    base = chain[-1]
    buf = np.empty(mujoco.mj_stateSize(base.model, _MJ_STATE))
    mujoco.mj_getState(base.model, base.data, buf, _MJ_STATE)
    return {
        "elapsed": [getattr(w, "_elapsed_steps", None) for w in chain[:-1]],
        "attrs": {k: copy.deepcopy(v) for k, v in vars(base).items() if isinstance(v, _PLAIN)},
        "np_random": copy.deepcopy(base.np_random.bit_generator.state),
        "model": {f: getattr(base.model, f).copy() for f in _MODEL_FIELDS},
        "mj": buf,
    }


def load_gym_env_state(env: gym.Env, state: dict[str, Any]) -> None:
    """Restore :func:`gym_env_state` into a chain built with the same task and seed."""
    chain = _chain(env)
    base = chain[-1]
    for w, elapsed in zip(chain[:-1], state["elapsed"]):
        if elapsed is not None:
            w._elapsed_steps = elapsed
    for k, v in state["attrs"].items():
        setattr(base, k, copy.deepcopy(v))
    base.np_random.bit_generator.state = copy.deepcopy(state["np_random"])
    for f, v in state["model"].items():
        getattr(base.model, f)[...] = v
    mujoco.mj_setState(base.model, base.data, state["mj"], _MJ_STATE)
    mujoco.mj_forward(base.model, base.data)


class MetaWorldBatchEnv(EnvBase):
    """``num_envs`` Meta-World ``task`` envs (seeds ``seed … seed + N − 1``) as one ``[N]`` TorchRL env.

    Args:
        task: ``"door_open"`` or ``"drawer_open"``.
        num_envs: N.
        seed: sub-env i is seeded ``seed + i`` (variations and pick order).
        max_episode_steps: truncation horizon (1..500).
        terminate_on_success: end an episode at its first success (evaluation).
    """

    def __init__(
        self,
        task: str,
        num_envs: int,
        *,
        seed: int = 0,
        max_episode_steps: int = MAX_PATH_LENGTH,
        terminate_on_success: bool = False,
        device: torch.device | str | None = "cpu",
    ) -> None:
        super().__init__(device=device, batch_size=torch.Size([int(num_envs)]))
        n = int(num_envs)
        self.task, self.num_envs, self.seed = task, n, int(seed)
        self.max_episode_steps = int(max_episode_steps)
        self.envs = [
            make_metaworld_env(
                task,
                self.seed + i,
                max_episode_steps=max_episode_steps,
                terminate_on_success=terminate_on_success,
            )._env
            for i in range(n)
        ]
        self.hand_slice = HAND_SLICE
        self.hand_low, self.hand_high = hand_workspace(task)
        self._obs = np.zeros((n, OBS_DIM), dtype=np.float32)
        bs = self.batch_size
        space = self.envs[0].observation_space
        self.observation_spec = Composite(
            observation=Bounded(
                torch.as_tensor(space.low).expand(*bs, OBS_DIM).clone(),
                torch.as_tensor(space.high).expand(*bs, OBS_DIM).clone(),
                (*bs, OBS_DIM),
                dtype=torch.float32,
                device=self.device,
            ),
            success=Categorical(2, (*bs, 1), dtype=torch.bool, device=self.device),
            shape=bs,
            device=self.device,
        )
        self.action_spec = Bounded(-1.0, 1.0, (*bs, ACTION_DIM), dtype=torch.float32, device=self.device)
        self.reward_spec = Unbounded((*bs, 1), dtype=torch.float32, device=self.device)
        flag = Categorical(2, (*bs, 1), dtype=torch.bool, device=self.device)
        self.full_done_spec = Composite(
            done=flag.clone(), terminated=flag.clone(), truncated=flag.clone(), shape=bs, device=self.device
        )

    def _flags(self, values: np.ndarray) -> torch.Tensor:
        return torch.as_tensor(values, dtype=torch.bool, device=self.device).reshape(self.num_envs, 1)

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        if tensordict is not None and "_reset" in tensordict.keys():
            ids = np.flatnonzero(tensordict.get("_reset").reshape(self.num_envs).cpu().numpy())
        else:
            ids = range(self.num_envs)
        for i in ids:
            self._obs[i], _ = self.envs[i].reset()
        false = self._flags(np.zeros(self.num_envs, dtype=bool))
        return TensorDict(
            {
                "observation": torch.tensor(self._obs, device=self.device),
                "success": false,
                "done": false.clone(),
                "terminated": false.clone(),
                "truncated": false.clone(),
            },
            batch_size=self.batch_size,
            device=self.device,
        )

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        actions = tensordict.get("action").detach().reshape(self.num_envs, ACTION_DIM).cpu().numpy()
        n = self.num_envs
        reward = np.zeros(n, dtype=np.float32)
        flags = np.zeros((3, n), dtype=bool)  # terminated, truncated, success
        for i, env in enumerate(self.envs):
            self._obs[i], reward[i], flags[0, i], flags[1, i], info = env.step(actions[i])
            flags[2, i] = info["success"][0]
        return TensorDict(
            {
                "observation": torch.tensor(self._obs, device=self.device),
                "success": self._flags(flags[2]),
                "reward": torch.tensor(reward, device=self.device).reshape(n, 1),
                "done": self._flags(flags[0] | flags[1]),
                "terminated": self._flags(flags[0]),
                "truncated": self._flags(flags[1]),
            },
            batch_size=self.batch_size,
            device=self.device,
        )

    def _set_seed(self, seed: int | None) -> None:
        """Re-seed every sub-env's pick order (``seed + i``); the variations stay those of the construction seed."""
        if seed is not None:
            for i, env in enumerate(self.envs):
                env.unwrapped.seed(int(seed) + i)

    # ---- checkpoints ----------------------------------------------------------------------------------------------
    def runtime_state(self) -> dict[str, Any]:
        """Everything a resumed run needs to continue the in-flight episodes exactly (see the module doc), as
        tensors and plain Python values (:func:`hrlfd.checkpoint.to_plain`: a checkpoint loads with
        ``weights_only=True``)."""
        from hrlfd.checkpoint import to_plain

        return to_plain(
            {
                "task": self.task,
                "seed": self.seed,
                "num_envs": self.num_envs,
                "obs": self._obs.copy(),
                "envs": [gym_env_state(env) for env in self.envs],
            }
        )

    def load_runtime_state(self, state: dict[str, Any]) -> None:
        """Restore :meth:`runtime_state` into an env built with the same task, seed and size."""
        from hrlfd.checkpoint import from_plain

        state = from_plain(state)
        got = (state["task"], state["seed"], state["num_envs"])
        if got != (self.task, self.seed, self.num_envs):
            raise ValueError(f"runtime state of {got} loaded into {(self.task, self.seed, self.num_envs)}")
        self._obs[:] = state["obs"]
        for env, s in zip(self.envs, state["envs"]):
            load_gym_env_state(env, s)
