r"""UOF's option termination as an environment transform (Yang et al., "Hierarchical Reinforcement Learning With
Universal Policies for Multistep Robotic Manipulation", IEEE TNNLS 2021).

An option o is "reach waypoint w_o". It ends when :math:`\lVert\phi(s_{t+1}) - w_o\rVert \le \rho` (∞-norm for
grid cells, else 2-norm), after ``max_steps`` steps, or with the episode; ``replan`` marks that step, where the
option policy (:class:`hrlfd.modules.options.OptionStep`) picks the next option and the controller's segment
returns are cut. The transform carries ``option`` and its absolute ``subgoal`` w_o between steps, counts
``option_steps``, and draws at each reset whether the episode follows the demonstrated option order
(``sequenced``, probability η; UOF: 12 of every 16 episodes).

With ``relative`` the carried ``subgoal`` is w_o − φ(s), moved by HIRO's goal transition at every step. On tasks
whose goal and objects move between episodes the transform also carries each episode's ``waypoint_anchor`` and
``waypoint_final`` from its reset (as :class:`~hrlfd.transforms.WaypointSchedule` does), from which the option
policy places its waypoints.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.data import Categorical, Composite, Unbounded
from torchrl.envs import Transform

from hrlfd.transforms.subgoal import _keep_old, _reset_mask
from hrlfd.transforms.waypoints import Span, carried_keys, episode_spans


class OptionTermination(Transform):
    """Emits ``option``, ``subgoal``, ``option_steps``, ``option_reached``, ``sequenced`` and ``replan``.

    Args:
        goal_dim: G, the goal space's width (φ(s) = s[:G]); radius: ρ; norm: ``"inf"`` or ``"l2"``.
        max_steps: the steps after which an option times out; demo_fraction: η (0: never sequenced).
        relative: ``subgoal`` is w_o − φ(s) (else w_o).
        anchor, final_goal: where each episode's waypoint anchor and final waypoint are read at reset (see
            :class:`~hrlfd.transforms.WaypointSchedule`), or None.
    """

    def __init__(
        self,
        goal_dim: int,
        *,
        radius: float,
        max_steps: int,
        norm: str = "l2",
        demo_fraction: float = 0.75,
        observation_key: str = "observation",
        relative: bool = False,
        anchor: tuple[int, int] | None = None,
        final_goal: Span | None = None,
    ) -> None:
        if norm not in ("inf", "l2") or radius < 0 or max_steps < 1 or not 0 <= demo_fraction <= 1:
            raise ValueError("need norm inf|l2, radius ≥ 0, max_steps ≥ 1 and demo_fraction in [0, 1]")
        keys = ["option", "subgoal", "option_steps", "option_reached", "sequenced", "replan"]
        super().__init__(in_keys=[observation_key], out_keys=[*keys, *carried_keys(anchor, final_goal)])
        self.goal_dim, self.radius, self.norm, self.max_steps = goal_dim, radius, norm, max_steps
        self.demo_fraction, self.observation_key = float(demo_fraction), observation_key
        self.relative, self.anchor, self.final_goal = relative, anchor, final_goal

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        bs, dev = tensordict_reset.batch_size, tensordict_reset.device
        mask = _reset_mask(tensordict, bs)
        if self.demo_fraction > 0:
            sequenced = torch.rand(*bs, 1, device=dev) < self.demo_fraction
        else:
            sequenced = torch.zeros(*bs, 1, dtype=torch.bool, device=dev)
        false = torch.zeros(*bs, 1, dtype=torch.bool, device=dev)
        values = {
            "option": torch.full((*bs, 1), -1, dtype=torch.int64, device=dev),  # none yet: the policy picks
            "subgoal": torch.zeros(*bs, self.goal_dim, device=dev),
            "option_steps": torch.zeros(*bs, 1, dtype=torch.int64, device=dev),
            "option_reached": false,
            "sequenced": sequenced,
            "replan": ~false,
        }
        values.update(
            episode_spans(tensordict_reset, self.anchor, self.final_goal, self.goal_dim, self.observation_key)
        )
        for key, value in values.items():
            tensordict_reset.set(key, _keep_old(value, tensordict, key, mask))
        return tensordict_reset

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        target = tensordict.get("subgoal")
        if self.relative:
            target = tensordict.get(self.observation_key)[..., : self.goal_dim] + target
        obs2 = next_tensordict.get(self.observation_key)
        gap = obs2[..., : self.goal_dim] - target
        miss = gap.abs().amax(-1, keepdim=True) if self.norm == "inf" else gap.norm(dim=-1, keepdim=True)
        reached = miss <= self.radius
        steps = tensordict.get("option_steps") + 1
        replan = reached | (steps >= self.max_steps) | next_tensordict.get("done")
        next_tensordict.set("option", tensordict.get("option"))
        next_tensordict.set("subgoal", -gap if self.relative else target)
        for key in carried_keys(self.anchor, self.final_goal):
            next_tensordict.set(key, tensordict.get(key))
        next_tensordict.set("option_steps", torch.where(replan, torch.zeros_like(steps), steps))
        next_tensordict.set("option_reached", reached)
        next_tensordict.set("sequenced", tensordict.get("sequenced"))
        next_tensordict.set("replan", replan)
        return next_tensordict

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        bs, dev = observation_spec.shape, observation_spec.device
        observation_spec["option"] = Unbounded((*bs, 1), dtype=torch.int64, device=dev)
        observation_spec["subgoal"] = Unbounded((*bs, self.goal_dim), device=dev)
        observation_spec["option_steps"] = Unbounded((*bs, 1), dtype=torch.int64, device=dev)
        for key in ("option_reached", "sequenced", "replan"):
            observation_spec[key] = Categorical(2, (*bs, 1), dtype=torch.bool, device=dev)
        for key in carried_keys(self.anchor, self.final_goal):
            observation_spec[key] = Unbounded((*bs, self.goal_dim), device=dev)
        return observation_spec


__all__ = ["OptionTermination"]
