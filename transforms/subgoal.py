"""Environment transforms of the two-level agent: subgoal transition, intrinsic reward, segment aggregation.

All three extend :class:`torchrl.envs.Transform` and are module-free (no network inside an env transform), so they
work unchanged in multiprocess collectors. The manager's proposal is written into ``subgoal`` by the policy
(:class:`hrlfd.modules.ManagerStep`) whenever ``replan`` is set; these transforms only read it.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.data import Categorical, Composite, Unbounded
from torchrl.envs import Transform


def _reset_mask(tensordict: TensorDictBase | None, batch_size: torch.Size) -> torch.Tensor | None:
    if tensordict is None or "_reset" not in tensordict.keys():
        return None
    return tensordict["_reset"].reshape(*batch_size, 1)


def _keep_old(new: torch.Tensor, tensordict: TensorDictBase | None, key, mask: torch.Tensor | None):
    """On a partial reset keep the old value of ``key`` for the envs that are not reset."""
    if mask is None or tensordict is None or key not in tensordict.keys(True):
        return new
    old = tensordict.get(key)
    m = mask.reshape(*mask.shape[:-1], *([1] * (new.ndim - mask.ndim + 1)))
    return torch.where(m, new, old)


class SubgoalTransition(Transform):
    r"""Emits ``("next", "subgoal")`` = h(s, g, s') and ``("next", "replan")``.

    h is HIRO's goal transition, :math:`h(s_t, g_t, s_{t+1}) = \phi(s_t) + g_t - \phi(s_{t+1})` for relative
    subgoals and the identity for absolute ones; :math:`\phi(s) = s_{[:d]}` (``goal_dim`` = d). ``replan`` is set at
    reset and after every k-th step of a segment (or when the episode ends), which is when the manager proposes.
    ``subgoal_step`` counts the steps since the last proposal.
    """

    def __init__(
        self,
        k: int,
        goal_dim: int = 2,
        *,
        relative: bool = False,
        observation_key: str = "observation",
        subgoal_key: str = "subgoal",
    ) -> None:
        if k < 1:
            raise ValueError(f"k must be ≥ 1, got {k}")
        super().__init__(
            in_keys=[observation_key, subgoal_key], out_keys=[subgoal_key, "replan", "subgoal_step"]
        )
        self.k, self.goal_dim, self.relative = k, goal_dim, relative
        self.observation_key, self.subgoal_key = observation_key, subgoal_key

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        bs = tensordict_reset.batch_size
        dev = tensordict_reset.device
        mask = _reset_mask(tensordict, bs)
        g = torch.zeros(*bs, self.goal_dim, device=dev)
        replan = torch.ones(*bs, 1, dtype=torch.bool, device=dev)
        count = torch.zeros(*bs, 1, dtype=torch.int64, device=dev)
        tensordict_reset.set(self.subgoal_key, _keep_old(g, tensordict, self.subgoal_key, mask))
        tensordict_reset.set("replan", _keep_old(replan, tensordict, "replan", mask))
        tensordict_reset.set("subgoal_step", _keep_old(count, tensordict, "subgoal_step", mask))
        return tensordict_reset

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        d = self.goal_dim
        g = tensordict.get(self.subgoal_key)
        if self.relative:
            s = tensordict.get(self.observation_key)[..., :d]
            s2 = next_tensordict.get(self.observation_key)[..., :d]
            g = s + g - s2
        count = tensordict.get("subgoal_step") + 1
        done = next_tensordict.get("done")
        replan = (count % self.k == 0) | done
        next_tensordict.set(self.subgoal_key, g)
        next_tensordict.set("replan", replan)
        next_tensordict.set("subgoal_step", torch.where(replan, torch.zeros_like(count), count))
        return next_tensordict

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        bs = observation_spec.shape
        dev = observation_spec.device
        observation_spec[self.subgoal_key] = Unbounded((*bs, self.goal_dim), device=dev)
        observation_spec["replan"] = Categorical(2, (*bs, 1), dtype=torch.bool, device=dev)
        observation_spec["subgoal_step"] = Unbounded((*bs, 1), dtype=torch.int64, device=dev)
        return observation_spec


class IntrinsicReward(Transform):
    r"""Emits the controller's reward ``("next", "intrinsic_reward")``.

    * ``kind="distance"`` (HRAC, relative subgoals): :math:`r^l_t = -\lVert \phi(s_t) + g_t - \phi(s_{t+1}) \rVert_2`.
    * ``kind="reached"`` (HRAC's discrete Maze, absolute subgoals):
      :math:`r^l_t = 1[\lVert \phi(s_{t+1}) - g_t \rVert_\infty \le 0.5]`.
    """

    KINDS = ("distance", "reached")

    def __init__(
        self,
        kind: str = "distance",
        goal_dim: int = 2,
        *,
        relative: bool = True,
        scale: float = 1.0,
        observation_key: str = "observation",
        subgoal_key: str = "subgoal",
    ) -> None:
        if kind not in self.KINDS:
            raise ValueError(f"unknown intrinsic reward kind {kind!r}; expected one of {self.KINDS}")
        super().__init__(in_keys=[observation_key, subgoal_key], out_keys=["intrinsic_reward"])
        self.kind, self.goal_dim, self.relative, self.scale = kind, goal_dim, relative, scale
        self.observation_key, self.subgoal_key = observation_key, subgoal_key

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        d = self.goal_dim
        g = tensordict.get(self.subgoal_key)
        s = tensordict.get(self.observation_key)[..., :d]
        s2 = next_tensordict.get(self.observation_key)[..., :d]
        target = s + g if self.relative else g
        if self.kind == "distance":
            r = -(target - s2).norm(dim=-1, keepdim=True)
        else:
            r = ((s2 - target).abs().amax(-1, keepdim=True) <= 0.5).to(torch.float32)
        next_tensordict.set("intrinsic_reward", self.scale * r)
        return next_tensordict

    def transform_reward_spec(self, reward_spec: Composite) -> Composite:
        reward_spec["intrinsic_reward"] = Unbounded((*reward_spec.shape, 1), device=reward_spec.device)
        return reward_spec


class SegmentAggregator(Transform):
    r"""Builds the manager's k-step transitions inside the env: ``("next", "segment", ...)``.

    A segment starts whenever ``replan`` is set at time t (the manager has just proposed g_{kt}). The transform
    carries the segment's start observation, its subgoal (as executed), the summed env reward
    :math:`R_{kt} = \sum_{i=kt}^{kt+k-1} r_i` (paper Eq. 1), the k+1 observations and the k actions needed by
    off-policy subgoal correction, and the segment length. On the row where ``("next", "replan")`` is set the
    segment is complete: ``("next", "segment")`` together with ``("next", "observation")`` and the done flags is
    one high-level transition (see :func:`hrlfd.data.buffers.high_level_transitions`).
    """

    def __init__(
        self,
        k: int,
        observation_dim: int,
        action_shape: tuple[int, ...] = (),
        *,
        action_dtype: torch.dtype = torch.int64,
        goal_dim: int = 2,
        observation_key: str = "observation",
        subgoal_key: str = "subgoal",
    ) -> None:
        super().__init__(in_keys=[observation_key, subgoal_key, "action"], out_keys=["segment"])
        self.k, self.observation_dim, self.goal_dim = k, observation_dim, goal_dim
        self.action_shape, self.action_dtype = tuple(action_shape), action_dtype
        self.observation_key, self.subgoal_key = observation_key, subgoal_key

    def _zeros(self, bs: torch.Size, device) -> dict[str, torch.Tensor]:
        k = self.k
        return {
            "observation": torch.zeros(*bs, self.observation_dim, device=device),
            "subgoal": torch.zeros(*bs, self.goal_dim, device=device),
            "reward": torch.zeros(*bs, 1, device=device),
            "obs_seq": torch.zeros(*bs, k + 1, self.observation_dim, device=device),
            "action_seq": torch.zeros(*bs, k, *self.action_shape, dtype=self.action_dtype, device=device),
            "length": torch.zeros(*bs, 1, dtype=torch.int64, device=device),
        }

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        bs = tensordict_reset.batch_size
        mask = _reset_mask(tensordict, bs)
        for name, value in self._zeros(bs, tensordict_reset.device).items():
            tensordict_reset.set(("segment", name), _keep_old(value, tensordict, ("segment", name), mask))
        return tensordict_reset

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        k = self.k
        start = tensordict.get("replan")  # (*bs, 1)
        s = tensordict.get(self.observation_key)
        bs = s.shape[:-1]
        seg = tensordict.get("segment")
        st = start
        obs0 = torch.where(st, s, seg.get("observation"))
        g0 = torch.where(st, tensordict.get(self.subgoal_key), seg.get("subgoal"))
        length = torch.where(st, torch.zeros_like(seg.get("length")), seg.get("length"))
        reward = torch.where(st, torch.zeros_like(seg.get("reward")), seg.get("reward"))
        obs_seq = torch.where(
            st.unsqueeze(-1), s.unsqueeze(-2).expand(*bs, k + 1, s.shape[-1]), seg.get("obs_seq")
        )
        action_seq = seg.get("action_seq")
        if start.any():
            action_seq = torch.where(
                st.reshape(*bs, 1, *([1] * len(self.action_shape))), torch.zeros_like(action_seq), action_seq
            )
        reward = reward + next_tensordict.get("reward")
        a = tensordict.get("action").to(self.action_dtype)
        slot_a = (torch.arange(k, device=s.device) == length).reshape(*bs, k, *([1] * len(self.action_shape)))
        action_seq = torch.where(slot_a, a.unsqueeze(len(bs)), action_seq)
        slot_s = (torch.arange(k + 1, device=s.device) == length + 1).unsqueeze(-1)
        obs_seq = torch.where(slot_s, next_tensordict.get(self.observation_key).unsqueeze(-2), obs_seq)
        length = length + 1
        next_tensordict.set(("segment", "observation"), obs0)
        next_tensordict.set(("segment", "subgoal"), g0)
        next_tensordict.set(("segment", "reward"), reward)
        next_tensordict.set(("segment", "obs_seq"), obs_seq)
        next_tensordict.set(("segment", "action_seq"), action_seq)
        next_tensordict.set(("segment", "length"), length)
        return next_tensordict

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        bs = observation_spec.shape
        dev = observation_spec.device
        k, d = self.k, self.observation_dim
        observation_spec["segment"] = Composite(
            observation=Unbounded((*bs, d), device=dev),
            subgoal=Unbounded((*bs, self.goal_dim), device=dev),
            reward=Unbounded((*bs, 1), device=dev),
            obs_seq=Unbounded((*bs, k + 1, d), device=dev),
            action_seq=Unbounded((*bs, k, *self.action_shape), dtype=self.action_dtype, device=dev),
            length=Unbounded((*bs, 1), dtype=torch.int64, device=dev),
            shape=bs,
            device=dev,
        )
        return observation_spec
