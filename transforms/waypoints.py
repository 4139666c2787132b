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

On tasks whose goal and objects move between episodes the waypoints follow them: ``anchor`` names observation
indices whose values at reset are added to every intermediate waypoint (the waypoints are then given relative to
them: Meta-World's object position), and ``final_goal`` reads the last waypoint at reset from the reset
tensordict (a key: Ant Maze's ``desired_goal``) or from observation indices (Meta-World's goal xyz), after the
listed ones. Both are carried through the episode as ``waypoint_anchor`` and ``waypoint_final``.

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

Span = str | tuple[int, int]


def waypoint_table(
    waypoints: torch.Tensor, td: TensorDictBase, *, anchored: bool, final: bool
) -> torch.Tensor:
    """Every env's absolute waypoints, (*bs, M, G): the listed (M₀, G) ``waypoints``, plus ``td``'s carried
    ``waypoint_anchor`` when ``anchored``, then its ``waypoint_final`` when ``final`` (M = M₀ + 1)."""
    bs = td.batch_size
    w = waypoints.expand(*bs, *waypoints.shape)
    if anchored:
        w = w + td.get("waypoint_anchor").unsqueeze(-2)
    if final:
        w = torch.cat([w, td.get("waypoint_final").unsqueeze(-2)], dim=-2)
    return w


def pick_waypoint(table: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    """Row ``index`` (*bs, 1) of each env's ``table`` (*bs, M, G), (*bs, G)."""
    g = table.shape[-1]
    return table.gather(-2, index.unsqueeze(-1).expand(*index.shape[:-1], 1, g)).squeeze(-2)


def waypoint_at(
    waypoints: torch.Tensor, td: TensorDictBase, index: torch.Tensor, *, anchored: bool, final: bool
) -> torch.Tensor:
    """Each env's absolute waypoint ``index`` (*bs, 1), (*bs, G): a row of ``waypoints`` when neither an anchor nor
    a final goal is carried, else of :func:`waypoint_table`."""
    w = waypoints.to(index.device)
    if not (anchored or final):
        return w[index.squeeze(-1)]
    return pick_waypoint(waypoint_table(w, td, anchored=anchored, final=final), index)


def episode_spans(
    td: TensorDictBase, anchor: Span | None, final_goal: Span | None, goal_dim: int, observation_key: str
) -> dict[str, torch.Tensor]:
    """The carried keys' values at reset: ``waypoint_anchor`` and ``waypoint_final`` where they are read."""
    spans = {"waypoint_anchor": anchor, "waypoint_final": final_goal}
    return {k: span_values(td, v, goal_dim, observation_key) for k, v in spans.items() if v is not None}


def span_values(td: TensorDictBase, span: Span, goal_dim: int, observation_key: str) -> torch.Tensor:
    """A goal-space point read at reset: a key of ``td`` (its first ``goal_dim`` entries) or observation indices."""
    if isinstance(span, str):
        return td.get(span)[..., :goal_dim].float()
    return td.get(observation_key)[..., span[0] : span[1]].float()


def carried_keys(anchor: Span | None, final_goal: Span | None) -> tuple[str, ...]:
    """The per-episode keys a waypoint transform carries from reset through the episode's steps."""
    return ("waypoint_anchor",) * (anchor is not None) + ("waypoint_final",) * (final_goal is not None)


class WaypointSchedule(Transform):
    """Writes ``subgoal``, ``waypoint``, ``sequenced`` and ``replan`` (see the module).

    Args:
        waypoints: (M, G) absolute goal-space points, the task's goal last; with ``anchor``, relative to the
            anchor; with ``final_goal``, the intermediate ones only (M ≥ 0), the goal coming from the env.
        radius: ρ, the reach radius; norm: ``"inf"`` (grid cells) or ``"l2"``.
        demo_fraction: η, the probability that an episode is sequenced (0: never, as at evaluation).
        relative: write w_j − φ(s) instead of w_j (φ(s) = s[:G]).
        anchor: (start, stop) observation indices added at reset to the listed waypoints (G wide), or None.
        final_goal: the last waypoint: a key of the reset tensordict, (start, stop) observation indices, or None
            (the last listed waypoint).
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
        anchor: tuple[int, int] | None = None,
        final_goal: Span | None = None,
    ) -> None:
        if waypoints.ndim != 2 or waypoints.shape[0] < (0 if final_goal is not None else 1):
            raise ValueError(f"need (M, G) waypoints with M ≥ 1, got shape {tuple(waypoints.shape)}")
        if norm not in ("inf", "l2") or radius < 0 or not 0 <= demo_fraction <= 1:
            raise ValueError("need norm inf|l2, radius ≥ 0 and demo_fraction in [0, 1]")
        for span in (anchor, None if isinstance(final_goal, str) else final_goal):
            if span is not None and span[1] - span[0] != waypoints.shape[1]:
                raise ValueError(f"an index span must be {waypoints.shape[1]} wide, got {span}")
        keys = ["subgoal", "waypoint", "sequenced", "replan"]
        keys += list(carried_keys(anchor, final_goal))
        super().__init__(in_keys=[observation_key], out_keys=keys)
        self.register_buffer("waypoints", waypoints.float().clone())
        self.radius, self.norm, self.relative, self.observation_key = radius, norm, relative, observation_key
        self.demo_fraction = float(demo_fraction)
        self.anchor, self.final_goal = anchor, final_goal

    @property
    def goal_dim(self) -> int:
        return int(self.waypoints.shape[-1])

    @property
    def n_waypoints(self) -> int:
        """M: the listed waypoints, and the env's goal when it comes from the env."""
        return int(self.waypoints.shape[0]) + (self.final_goal is not None)

    def _target(self, index: torch.Tensor, td: TensorDictBase) -> torch.Tensor:
        """The absolute waypoint ``index`` (*bs, 1) of each env, read from ``td``'s carried anchor and goal."""
        anchored, final = self.anchor is not None, self.final_goal is not None
        return waypoint_at(self.waypoints, td, index, anchored=anchored, final=final)

    def _goal(self, index: torch.Tensor, td: TensorDictBase) -> torch.Tensor:
        w = self._target(index, td)
        return w - td.get(self.observation_key)[..., : self.goal_dim] if self.relative else w

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        bs, dev = tensordict_reset.batch_size, tensordict_reset.device
        mask = _reset_mask(tensordict, bs)
        if self.demo_fraction > 0:
            sequenced = torch.rand(*bs, 1, device=dev) < self.demo_fraction
        else:
            sequenced = torch.zeros(*bs, 1, dtype=torch.bool, device=dev)
        last = self.n_waypoints - 1
        index = torch.where(sequenced, 0, last).to(torch.int64)
        values = {"sequenced": sequenced, "waypoint": index}
        values.update(
            episode_spans(tensordict_reset, self.anchor, self.final_goal, self.goal_dim, self.observation_key)
        )
        for key, value in values.items():
            tensordict_reset.set(key, _keep_old(value, tensordict, key, mask))
        values = {
            "subgoal": self._goal(tensordict_reset.get("waypoint"), tensordict_reset),
            "replan": torch.ones(*bs, 1, dtype=torch.bool, device=dev),
        }
        for key, value in values.items():
            tensordict_reset.set(key, _keep_old(value, tensordict, key, mask))
        return tensordict_reset

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        index = tensordict.get("waypoint")
        for key in carried_keys(self.anchor, self.final_goal):
            next_tensordict.set(key, tensordict.get(key))
        obs2 = next_tensordict.get(self.observation_key)
        target = self._target(index, next_tensordict)
        gap = obs2[..., : self.goal_dim] - target
        miss = gap.abs().amax(-1, keepdim=True) if self.norm == "inf" else gap.norm(dim=-1, keepdim=True)
        sequenced = tensordict.get("sequenced")
        switch = (miss <= self.radius) & sequenced & (index < self.n_waypoints - 1)
        index2 = torch.where(switch, index + 1, index)
        next_tensordict.set("waypoint", index2)
        next_tensordict.set("subgoal", self._goal(index2, next_tensordict))
        next_tensordict.set("sequenced", sequenced)
        next_tensordict.set("replan", switch | next_tensordict.get("done"))
        return next_tensordict

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        bs, dev = observation_spec.shape, observation_spec.device
        observation_spec["subgoal"] = Unbounded((*bs, self.goal_dim), device=dev)
        observation_spec["waypoint"] = Unbounded((*bs, 1), dtype=torch.int64, device=dev)
        observation_spec["sequenced"] = Categorical(2, (*bs, 1), dtype=torch.bool, device=dev)
        observation_spec["replan"] = Categorical(2, (*bs, 1), dtype=torch.bool, device=dev)
        for key in carried_keys(self.anchor, self.final_goal):
            observation_spec[key] = Unbounded((*bs, self.goal_dim), device=dev)
        return observation_spec


__all__ = ["WaypointSchedule"]
