r"""A²'s abstract demonstration as an environment transform (Yang, Ji, Wu, Lai, "Abstract Demonstrations and
Adaptive Exploration for Efficient and Stable Multi-step Sparse Reward Reinforcement Learning", ICAC 2022).

A² sequences the goal of a universal goal-conditioned policy: in a share η of the episodes (A²: the last 12 of
every 16, η = 0.75) the goal is the first subtask's, and whenever it is reached the next one's, up to the task's
own goal; the other episodes pursue the task's goal from the start. Here the subtasks are waypoints
W = (w_0, …, w_{M−1}), w_{M−1} the task's goal (:func:`hrlfd.data.waypoints.demo_waypoints`), and the transform
writes the goal in force as ``subgoal`` (absolute w_j, or w_j − φ(s) for relative subgoals), its index as
``waypoint``, and ``replan`` where a subtask ends (reached and switched, or the episode over), which is where the
controller's segment returns are cut. Reaching w_j: :math:`\lVert\phi(s_{t+1}) - w_j\rVert \le \rho` (∞-norm for
grid cells, else 2-norm).

Each episode is sequenced with probability η, drawn at its reset from torch's global generator (ours: the same
share as A²'s fixed cycle; the draw needs no state of its own, so the collector's and the checkpoint's RNG
states make it reproducible and a resumed run exact).
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.data import Categorical, Composite, Unbounded
from torchrl.envs import Transform

from hrlfd.transforms.subgoal import _keep_old, _reset_mask


class WaypointSchedule(Transform):
    """Writes ``subgoal``, ``waypoint``, ``sequenced`` and ``replan`` (see the module).

    Args:
        waypoints: (M, G) absolute goal-space points, the task's goal last.
        radius: ρ, the reach radius; norm: ``"inf"`` (grid cells) or ``"l2"``.
        demo_fraction: η, the probability that an episode is sequenced (0: never, as at evaluation).
        relative: write w_j − φ(s) instead of w_j (φ(s) = s[:G]).
    """

    def __init__(
        self,
        waypoints: torch.Tensor,
        *,
        radius: float,
        norm: str = "l2",
        demo_fraction: float = 0.75,
        relative: bool = False,
        observation_key: str = "observation",
    ) -> None:
        if waypoints.ndim != 2 or waypoints.shape[0] < 1:
            raise ValueError(f"need (M, G) waypoints with M ≥ 1, got shape {tuple(waypoints.shape)}")
        if norm not in ("inf", "l2") or radius < 0 or not 0 <= demo_fraction <= 1:
            raise ValueError("need norm inf|l2, radius ≥ 0 and demo_fraction in [0, 1]")
        keys = ["subgoal", "waypoint", "sequenced", "replan"]
        super().__init__(in_keys=[observation_key], out_keys=keys)
        self.register_buffer("waypoints", waypoints.float().clone())
        self.radius, self.norm, self.relative, self.observation_key = radius, norm, relative, observation_key
        self.demo_fraction = float(demo_fraction)

    @property
    def goal_dim(self) -> int:
        return int(self.waypoints.shape[-1])

    def _goal(self, index: torch.Tensor, observation: torch.Tensor) -> torch.Tensor:
        w = self.waypoints.to(observation.device)[index.squeeze(-1)]
        return w - observation[..., : self.goal_dim] if self.relative else w

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        bs, dev = tensordict_reset.batch_size, tensordict_reset.device
        mask = _reset_mask(tensordict, bs)
        if self.demo_fraction > 0:
            sequenced = torch.rand(*bs, 1, device=dev) < self.demo_fraction
        else:
            sequenced = torch.zeros(*bs, 1, dtype=torch.bool, device=dev)
        last = self.waypoints.shape[0] - 1
        index = torch.where(sequenced, 0, last).to(torch.int64)
        obs = tensordict_reset.get(self.observation_key)
        values = {
            "sequenced": sequenced,
            "waypoint": index,
            "subgoal": self._goal(index, obs),
            "replan": torch.ones(*bs, 1, dtype=torch.bool, device=dev),
        }
        for key, value in values.items():
            tensordict_reset.set(key, _keep_old(value, tensordict, key, mask))
        return tensordict_reset

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        index = tensordict.get("waypoint")
        obs2 = next_tensordict.get(self.observation_key)
        target = self.waypoints.to(obs2.device)[index.squeeze(-1)]
        gap = obs2[..., : self.goal_dim] - target
        miss = gap.abs().amax(-1, keepdim=True) if self.norm == "inf" else gap.norm(dim=-1, keepdim=True)
        sequenced = tensordict.get("sequenced")
        switch = (miss <= self.radius) & sequenced & (index < self.waypoints.shape[0] - 1)
        index2 = torch.where(switch, index + 1, index)
        next_tensordict.set("waypoint", index2)
        next_tensordict.set("subgoal", self._goal(index2, obs2))
        next_tensordict.set("sequenced", sequenced)
        next_tensordict.set("replan", switch | next_tensordict.get("done"))
        return next_tensordict

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        bs, dev = observation_spec.shape, observation_spec.device
        observation_spec["subgoal"] = Unbounded((*bs, self.goal_dim), device=dev)
        observation_spec["waypoint"] = Unbounded((*bs, 1), dtype=torch.int64, device=dev)
        observation_spec["sequenced"] = Categorical(2, (*bs, 1), dtype=torch.bool, device=dev)
        observation_spec["replan"] = Categorical(2, (*bs, 1), dtype=torch.bool, device=dev)
        return observation_spec


__all__ = ["WaypointSchedule"]
