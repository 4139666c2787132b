"""Meta-World door-open and drawer-open (MT1, v3) as TorchRL environments.

Built as ``gymnasium.make("Meta-World/MT1", env_name=..., seed=...)`` (metaworld 3.0.0, patched for mujoco 4 by
:mod:`hrlfd.envs.metaworld_compat`), then wrapped in

1. :class:`MetaWorldGymAdapter`, a thin :class:`gymnasium.Wrapper`: float32 observations, ``info["success"]`` as a
   ``(1,)`` numpy bool (Meta-World returns a Python float, which TorchRL's info reader cannot read), and
   ``reset(seed=s)`` that really re-seeds (Meta-World's own ``reset`` ignores its seed);
2. :class:`MetaWorldEnv`, a :class:`torchrl.envs.GymWrapper` with a :class:`SuccessInfoReader` (a
   :class:`torchrl.envs.default_info_dict_reader`) installed through ``set_info_dict_reader``, so ``success``
   appears at ``("next", "success")`` (bool, shape ``(1,)`` like ``done``) and, zero, at the root after reset.

Facts (metaworld 3.0.0): obs (39,) = hand xyz ``[0:3]``, gripper opening ``[3]``, object 1 pos+quat ``[4:11]``,
object 2 ``[11:18]`` (zeros here), the previous frame's 18 values ``[18:36]`` and the goal xyz ``[36:39]``;
action (4,) in [-1, 1] = mocap dx, dy, dz (×1 cm) and gripper effort; a step is 5 × 2.5 ms of physics; episodes
are truncated at 500 steps and never terminate unless ``terminate_on_success``.

Importing this module applies :func:`hrlfd.envs.metaworld_compat.apply_metaworld_compat` (only the patches the
installed metaworld and mujoco versions need; none outside the metaworld 3.0.x line), so a Meta-World env made
by any route after the import runs on mujoco 4.

Seeding: ``seed`` fixes both the 50 object/goal variations MT1 draws for the task (``MT1(env_name, seed)``) and
the order in which a variation is picked at every reset, so two seeds are two held-out sets of variations and one
seed replays the same episodes. ``env.set_seed(s)`` (→ ``reset(seed=s)``) re-seeds the pick order only.

Drawing the 50 variations costs MT1 100 env resets (≈ 0.5 s, most of an env's construction), and a run builds
envs of the same seeds again (its evaluation env, a resume, a video). :func:`memoize_mt1` keeps each
``MT1(env_name, seed)`` once per process; the benchmark is read-only after construction (``make_mt_envs`` copies
its task list), and MT1 restores numpy's global random state after drawing, so a memoized one gives the same env.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any, NamedTuple, TypeVar

import gymnasium as gym
import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Categorical
from torchrl.envs import GymWrapper, default_info_dict_reader

from hrlfd.envs.metaworld_compat import apply_metaworld_compat
from hrlfd.envs.metaworld_facts import ACTION_DIM as ACTION_DIM
from hrlfd.envs.metaworld_facts import GOAL_SLICE as GOAL_SLICE
from hrlfd.envs.metaworld_facts import HAND_INDICES as HAND_INDICES
from hrlfd.envs.metaworld_facts import HAND_SLICE as HAND_SLICE
from hrlfd.envs.metaworld_facts import HAND_WORKSPACE as HAND_WORKSPACE
from hrlfd.envs.metaworld_facts import MAX_PATH_LENGTH as MAX_PATH_LENGTH
from hrlfd.envs.metaworld_facts import (  # re-exported: the facts a config reads without torch
    METAWORLD_TASKS as METAWORLD_TASKS,
)
from hrlfd.envs.metaworld_facts import OBJECT_RANGE as OBJECT_RANGE
from hrlfd.envs.metaworld_facts import OBJECT_SLICE as OBJECT_SLICE
from hrlfd.envs.metaworld_facts import OBS_DIM as OBS_DIM
from hrlfd.errors import HrlfdError

apply_metaworld_compat()


def memoize_mt1() -> None:
    """Make ``metaworld.MT1(env_name, seed=...)``, which ``gymnasium.make("Meta-World/MT1", ...)`` calls, return
    one benchmark per (env_name, seed) in this process (see the module's doc). Idempotent."""
    import functools

    import metaworld

    if getattr(metaworld.MT1, "_hrlfd_memo", False):
        return
    build = metaworld.MT1

    @functools.lru_cache(maxsize=64)
    def mt1(env_name: str, seed: int | None = None):
        return build(env_name, seed=seed)

    mt1._hrlfd_memo, mt1.unmemoized = True, build
    metaworld.MT1 = mt1


_T = TypeVar("_T", np.ndarray, torch.Tensor)


def metaworld_env_name(task: str) -> str:
    """``"door_open"`` → ``"door-open-v3"``; an unknown task raises :class:`~hrlfd.errors.HrlfdError`."""
    try:
        return METAWORLD_TASKS[task]
    except KeyError:
        raise HrlfdError(
            f"unknown Meta-World task {task!r}; expected one of {sorted(METAWORLD_TASKS)}"
        ) from None


def hand_workspace(task: str) -> tuple[torch.Tensor, torch.Tensor]:
    """``(low, high)`` float32 (3,) bounds of the hand position, i.e. of hand subgoals, for ``task``."""
    metaworld_env_name(task)
    low, high = HAND_WORKSPACE[task]
    return torch.tensor(low, dtype=torch.float32), torch.tensor(high, dtype=torch.float32)


def hand_position(observation: _T) -> _T:
    """The achieved goal: the hand xyz ``observation[..., 0:3]`` (numpy or torch, any leading shape)."""
    return observation[..., HAND_SLICE]


class MetaWorldGymAdapter(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Extends :class:`gymnasium.Wrapper` to give a Meta-World MT1 env what TorchRL's GymWrapper expects.

    * observations cast to float32, with the observation space cast alike. The space is read after setting the
      first MT1 variation, since before any task is set Meta-World's space has the hidden-goal bounds [0, 0];
    * ``info == {"success": np.array([bool])}`` on every step and reset (Meta-World's float ``0.0``/``1.0``, read
      as ``>= 1``); the other Meta-World info entries are dropped;
    * ``reset(seed=s)`` re-seeds the base env (``SawyerXYZEnv.seed``), and with it the RNG that
      ``RandomTaskSelectWrapper`` uses to pick the next variation. Meta-World's ``reset`` ignores ``seed``.
    """

    def __init__(self, env: gym.Env) -> None:
        gym.utils.RecordConstructorArgs.__init__(self)
        super().__init__(env)
        # MT1 sets its (fully observable) task only at reset; set one now so that the space read below is final.
        # Side-effect free: every reset picks and sets a variation again.
        env.unwrapped.set_task(env.get_wrapper_attr("tasks")[0])
        space = env.observation_space
        self.observation_space = gym.spaces.Box(
            space.low.astype(np.float32), space.high.astype(np.float32), dtype=np.float32
        )
        self._not_success = np.zeros(1, dtype=bool)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if seed is not None:
            self.env.unwrapped.seed(seed)
        obs, _ = self.env.reset(options=options)
        return obs.astype(np.float32), {"success": self._not_success.copy()}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        success = np.array([info["success"] >= 1.0])
        return obs.astype(np.float32), float(reward), bool(terminated), bool(truncated), {"success": success}


class SuccessInfoReader(default_info_dict_reader):
    """TorchRL's :class:`~torchrl.envs.default_info_dict_reader` for ``success`` with a fast path.

    Spec: ``Categorical(2, (1,), dtype=torch.bool)``, the same as ``done``. When the info value is already a
    ``(1,)`` numpy bool (what :class:`MetaWorldGymAdapter` returns) it is written without the generic conversion
    and validation; anything else goes through the default reader.
    """

    def __init__(self) -> None:
        super().__init__(["success"], spec=[Categorical(2, (1,), dtype=torch.bool)])

    def __call__(self, info_dict: dict[str, Any], tensordict: TensorDictBase) -> TensorDictBase:
        value = info_dict.get("success")
        if isinstance(value, np.ndarray) and value.dtype == np.bool_ and value.shape == (1,):
            tensordict._set_str("success", torch.from_numpy(value), validated=True, inplace=False)
            return tensordict
        return super().__call__(info_dict, tensordict)


class MetaWorldEnv(GymWrapper):
    """Extends :class:`torchrl.envs.GymWrapper` for a :class:`MetaWorldGymAdapter`-wrapped MT1 env.

    Same specs and semantics as the plain GymWrapper (``check_env_specs`` passes on both); the per-step path is
    trimmed because TorchRL's generic one costs more than Meta-World's physics:

    * ``_step`` builds the output TensorDict directly (the obs is already float32, the done flags are bools) and
      then runs the info readers; ``_step_proc_data`` is skipped since that output is complete and shaped
      (it still runs when ``run_type_checks`` is set);
    * ``read_action`` is ``Tensor.numpy`` (Meta-World clips actions to [-1, 1] itself);
    * ``rand_action`` samples the (4,) uniform action directly: ``Composite.rand`` goes through
      ``TensorDict.from_dict``, which looks up ``pandas`` with ``importlib`` on every call.

    Attributes: ``task`` (``"door_open"``/``"drawer_open"``), ``hand_slice`` (observation indices of the achieved
    goal) and ``hand_low``/``hand_high`` (float32 (3,) workspace bounds for hand subgoals).
    """

    _has_frame_skip = False  # our _step has no frame-skip loop; a frame_skip > 1 gets TorchRL's transform

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        obs, reward, terminated, truncated, info = self._env.step(self.read_action(tensordict.get("action")))
        on_cpu = self.device is None or self.device.type == "cpu"
        out = TensorDict._new_unsafe(
            {
                "observation": torch.from_numpy(obs),
                "reward": torch.tensor([reward], dtype=torch.float32),
                "terminated": torch.tensor([terminated]),
                "truncated": torch.tensor([truncated]),
                "done": torch.tensor([terminated or truncated]),
            },
            batch_size=self.batch_size,
            device=self.device if on_cpu else None,  # the env's device: no TensorDict.to in EnvBase.step
        )
        for reader in self.info_dict_reader:
            out = reader(info, out)
        return out if on_cpu else out.to(self.device)

    def _step_proc_data(self, next_tensordict_out: TensorDictBase) -> TensorDictBase:
        if self.run_type_checks:
            return super()._step_proc_data(next_tensordict_out)
        return next_tensordict_out

    def read_action(self, action: torch.Tensor) -> np.ndarray:
        return action.numpy(force=True)

    def rand_action(self, tensordict: TensorDictBase | None = None) -> TensorDictBase:
        action = torch.empty(ACTION_DIM, dtype=torch.float32).uniform_(-1.0, 1.0).to(self.device)
        if tensordict is None:
            return TensorDict({"action": action}, batch_size=self.batch_size, device=self.device)
        tensordict.set("action", action)
        return tensordict


def make_metaworld_env(
    task: str,
    seed: int,
    *,
    max_episode_steps: int = MAX_PATH_LENGTH,
    terminate_on_success: bool = False,
    device: str | torch.device = "cpu",
) -> MetaWorldEnv:
    """Meta-World ``task`` (``"door_open"`` or ``"drawer_open"``) as a TorchRL env.

    Args:
        task: our task name; see :data:`METAWORLD_TASKS`.
        seed: fixes the task's 50 object/goal variations and the order they are picked in (see the module doc).
        max_episode_steps: truncation horizon, 1..500 (Meta-World's own limit is 500).
        terminate_on_success: if True an episode terminates at its first success (Meta-World's
            ``AutoTerminateOnSuccessWrapper``), e.g. for evaluation; by default it only truncates.
        device: device of the output TensorDicts.

    Returns:
        A :class:`MetaWorldEnv` (``observation`` float32 (39,), ``action`` (4,) in [-1, 1], ``reward`` float32,
        ``done``/``terminated``/``truncated`` and ``success`` bool (1,)).
    """
    env_name = metaworld_env_name(task)
    if not 1 <= max_episode_steps <= MAX_PATH_LENGTH:
        raise HrlfdError(
            f"max_episode_steps must be in 1..{MAX_PATH_LENGTH} (Meta-World's horizon), got {max_episode_steps}"
        )
    apply_metaworld_compat()
    memoize_mt1()  # imports metaworld, which registers "Meta-World/MT1"

    with warnings.catch_warnings():
        # gymnasium's checker sees the pre-task space (goal bounds [0, 0]); the adapter reads the final one.
        warnings.filterwarnings("ignore", message=".*maximum and minimum values are equal")
        gym_env = gym.make(
            "Meta-World/MT1",
            env_name=env_name,
            seed=seed,
            max_episode_steps=max_episode_steps,
            terminate_on_success=terminate_on_success,
        )
    env = MetaWorldEnv(MetaWorldGymAdapter(gym_env), device=device)
    env.set_info_dict_reader(SuccessInfoReader())
    env.task = task
    env.hand_slice = HAND_SLICE
    env.hand_low, env.hand_high = (b.to(env.device) for b in hand_workspace(task))
    return env


class ScriptedExpert:
    """Meta-World's own scripted policy (``metaworld.policies``) as a callable ``observation → action``.

    Accepts a numpy array or a torch tensor with trailing size 39 (any leading shape) and returns the same kind
    (torch: float32 on the input's device; numpy: float32), clipped to the action box [-1, 1] that the env
    applies anyway. The policy reads a float64 copy (Meta-World's policies edit their input in place).
    """

    def __init__(self, task: str) -> None:
        from metaworld import policies

        self.task = task
        self.policy = {
            "door_open": policies.SawyerDoorOpenV3Policy,
            "drawer_open": policies.SawyerDrawerOpenV3Policy,
        }[task]()

    def _act(self, obs: np.ndarray) -> np.ndarray:
        flat = obs.reshape(-1, OBS_DIM)
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="Constant\\(s\\) may be too high")
            actions = [self.policy.get_action(o.copy()) for o in flat]
        return np.clip(np.stack(actions), -1.0, 1.0).astype(np.float32).reshape(*obs.shape[:-1], ACTION_DIM)

    def __call__(self, observation: _T) -> _T:
        if isinstance(observation, torch.Tensor):
            action = self._act(observation.detach().cpu().numpy().astype(np.float64))
            return torch.from_numpy(action).to(observation.device)
        return self._act(np.asarray(observation, dtype=np.float64))


class ExpertPhases(NamedTuple):
    """One scripted expert's phase logic (``metaworld.policies``): a base point b = object (obs[4:7]) + ``base``;
    away from b by more than ``r_xy`` in xy the hand goes to b + ``targets[0]`` (above it), else off b's height by
    more than ``r_z`` to b + ``targets[1]`` (level with it), else to b + ``targets[2]`` (the final pull or push);
    phase i moves with gain ``gains[i]``."""

    base: tuple[float, float, float]
    r_xy: float
    r_z: float
    targets: tuple[tuple[float, float, float], ...]
    gains: tuple[float, float, float]


EXPERT_PHASES: dict[str, ExpertPhases] = {
    "drawer_open": ExpertPhases(
        base=(0.0, 0.0, -0.02),
        r_xy=0.06,
        r_z=0.04,
        targets=((0.0, 0.0, 0.3), (0.0, 0.0, 0.0), (0.0, -0.06, 0.0)),
        gains=(4.0, 4.0, 50.0),
    ),
    "door_open": ExpertPhases(
        base=(-0.05, 0.0, 0.0),
        r_xy=0.12,
        r_z=0.04,
        targets=((0.06, 0.02, 0.2), (0.06, 0.02, 0.0), (0.0, 0.0, 0.0)),
        gains=(25.0, 25.0, 25.0),
    ),
}


def expert_hand_targets(task: str, observation: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    r"""Where Meta-World's scripted expert sends the hand, batched: ``(target xyz, gain p)`` per row.

    The expert's move is :math:`a_{xyz} = \mathrm{clip}(p\,(x^\star - x_{hand}), -1, 1)`; this returns
    :math:`x^\star` and :math:`p` for every observation (any leading shape, trailing 39). Both experts
    (``SawyerDrawerOpenV3Policy`` / ``SawyerDoorOpenV3Policy``, which step one observation at a time in numpy)
    share one phase logic (:class:`ExpertPhases`), written here as tensor ops over :data:`EXPERT_PHASES`. Used as
    an oracle manager, g = clip(x* − x_hand, ±σ), to test a controller apart from its manager
    (``benchmarks/diagnostics/metaworld_oracle_manager.py``).
    """
    metaworld_env_name(task)
    spec = EXPERT_PHASES[task]
    hand = observation[..., 0:3]
    base = observation[..., 4:7] + observation.new_tensor(spec.base)
    far = (hand[..., :2] - base[..., :2]).norm(dim=-1) > spec.r_xy
    off_level = (hand[..., 2] - base[..., 2]).abs() > spec.r_z
    phase = torch.where(far, 0, torch.where(off_level, 1, 2))
    return base + observation.new_tensor(spec.targets)[phase], observation.new_tensor(spec.gains)[phase]


def scripted_expert(task: str) -> Callable[[Any], Any]:
    """Meta-World's scripted expert for ``task`` (SawyerDoorOpenV3Policy / SawyerDrawerOpenV3Policy)."""
    metaworld_env_name(task)
    return ScriptedExpert(task)
