r"""The manager's loss: TD3 on k-step transitions plus the two subgoal terms (HRAC + HRLfD-RbRS).

.. math::
    L_{actor} = -w_Q\,\overline{Q_1(s, G, \pi_h(s, G))}
        + \eta_2\,\overline{[\lVert\psi(\phi(s)) - \psi(\hat g)\rVert - \varepsilon_k]_+}
        + \eta_1\,\overline{H(d_{st}(\mathcal T, \hat g), m)}

with ĝ = φ(s) + π_h(s, G) for relative subgoals and ĝ = π_h(s, G) for absolute ones, and H the reachability term
of :class:`hrlfd.losses.reachability.ReachabilityTerm`. w_Q ∈ {0, 1} lets a caller step the actor without the −Q
term (HRAC's policy delay, which still moves the actor by its hinges and Adam's moments). With
``reach_form="reward"`` the reachability term leaves the actor's loss and shapes the critic's reward instead:
:math:`y = r^h - \eta_1 H(d_{st}(\mathcal T, \hat g), m) + \gamma(1 - \mathrm{term})\min_i Q'_i`, with ĝ from the
stored (or off-policy relabelled) subgoal. The critic loss is otherwise TorchRL's TD3 critic loss. η₂ is HRAC's
adjacency coefficient, η₁ the paper's reachability coefficient; either may be 0 (the ablations are these switches).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torch import nn

from hrlfd.losses.adjacency import adjacency_hinge
from hrlfd.losses.reachability import ReachabilityTerm
from hrlfd.losses.td3 import GoalTD3Loss, _frozen


class ManagerLoss(GoalTD3Loss):
    """TD3 for the manager (extends :class:`GoalTD3Loss`) with the adjacency and reachability hinges.

    ``actor_loss`` returns ``-Q + η₂·adjacency + η₁·reachability`` and reports each term (``adjacency_hinge``,
    ``reachability_hinge`` unweighted; ``loss_adjacency_hinge``, ``loss_reachability_hinge`` weighted), so an
    ablation is visible in the logs.

    Args:
        actor, critics, input_keys, action_low, action_high, gamma, …: as for :class:`GoalTD3Loss`; the manager's
            action is its subgoal.
        adjacency_network: ψ; held fixed here (trained by :class:`AdjacencyLoss`).
        reachability: the reachability term H (any reading); or ``demo_goals`` and ``reach_c`` = m/k, which build
            the nearest-of-all-demo-states ψ reading.
        reach_form: ``actor`` (a penalty on the actor's proposal) or ``reward`` (subtracted from r^h in the
            critic's target).
        eta_adjacency: η₂; eta_reachability: η₁; epsilon: ε_k; relative: subgoal convention.
        observation_key: where φ(s) is read (its first ``goal_dim`` entries); time_key: the segment's start time
            (read by the ``time`` reading only).
    """

    out_keys = [*GoalTD3Loss.out_keys, "loss_adjacency_hinge", "loss_reachability_hinge"]

    def __init__(
        self,
        actor: nn.Module,
        critics: Sequence[nn.Module],
        *,
        adjacency_network: nn.Module,
        demo_goals: torch.Tensor | None = None,
        reachability: ReachabilityTerm | None = None,
        reach_form: str = "actor",
        eta_adjacency: float = 20.0,
        eta_reachability: float = 0.0,
        epsilon: float = 1.1,
        reach_c: float = 1.0,
        relative: bool = False,
        goal_dim: int = 2,
        observation_key: NestedKey = "observation",
        time_key: NestedKey = "step",
        **td3_kwargs,
    ) -> None:
        if eta_adjacency < 0 or eta_reachability < 0:
            raise ValueError("eta_adjacency and eta_reachability must be ≥ 0")
        if epsilon <= 0 or reach_c <= 0:
            raise ValueError("epsilon and reach_c must be > 0")
        if reach_form not in ("actor", "reward"):
            raise ValueError(f"unknown reach_form {reach_form!r}; expected actor or reward")
        if reachability is None and demo_goals is not None:
            reachability = ReachabilityTerm(demo_goals, m=reach_c, k=1.0, epsilon=epsilon)
        if eta_reachability > 0 and reachability is None:
            raise ValueError("the reachability hinge (eta_reachability > 0) needs a demonstration")
        if reachability is not None and reach_form == "actor" and not reachability.differentiable:
            raise ValueError("a table distance has no gradient in the subgoal: use reach_form='reward'")
        super().__init__(actor, critics, **td3_kwargs)
        self.__dict__["adjacency_network"] = adjacency_network  # not a parameter of this loss
        self.eta_adjacency, self.eta_reachability = float(eta_adjacency), float(eta_reachability)
        self.epsilon, self.reach_c, self.relative, self.goal_dim = epsilon, reach_c, relative, goal_dim
        self.observation_key, self.time_key, self.reach_form = observation_key, time_key, reach_form
        self.reachability = reachability if eta_reachability > 0 else None

    def subgoal_target(
        self, tensordict: TensorDictBase, subgoal: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """(φ(s), ĝ): ĝ = φ(s) + g for relative subgoals, g for absolute ones."""
        here = tensordict.get(self.observation_key)[..., : self.goal_dim]
        return here, (here + subgoal if self.relative else subgoal)

    def reachability_hinge(
        self, tensordict: TensorDictBase, subgoal: torch.Tensor, psi_target: torch.Tensor | None = None
    ) -> torch.Tensor:
        """Per-sample H(d_st(𝒯, ĝ), m) of ``subgoal`` (differentiable in it for ψ distances)."""
        here, target = self.subgoal_target(tensordict, subgoal)
        t = tensordict.get(self.time_key, None) if self.reachability.demo_set == "time" else None
        with _frozen(self.adjacency_network):
            return self.reachability(here, target, self.adjacency_network, t, psi_target)

    def subgoal_hinges(self, tensordict: TensorDictBase, subgoal: torch.Tensor) -> dict[str, torch.Tensor]:
        """Per-sample adjacency and (actor-form) reachability hinges of ``subgoal`` (differentiable in it)."""
        out: dict[str, torch.Tensor] = {}
        reach = self.reachability is not None and self.reach_form == "actor"
        if self.eta_adjacency == 0 and not reach:
            return out
        here, target = self.subgoal_target(tensordict, subgoal)
        psi = self.adjacency_network
        psi_goal = None
        with _frozen(psi):
            if self.eta_adjacency > 0:
                psi_goal = psi(target)
                with torch.no_grad():
                    psi_here = psi(here)
                out["adjacency_hinge"] = adjacency_hinge(psi_here, psi_goal, self.epsilon)
        if reach:
            out["reachability_hinge"] = self.reachability_hinge(tensordict, subgoal, psi_goal)
        return out

    def value_loss(
        self, tensordict: TensorDictBase, next_action: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, dict]:
        """TD3's critic loss; with ``reach_form="reward"`` on r^h − η₁·H(d_st(𝒯, g), m) for the stored g."""
        if self.reachability is None or self.reach_form != "reward":
            return super().value_loss(tensordict, next_action)
        with torch.no_grad():
            hinge = self.reachability_hinge(tensordict, tensordict.get(self.tensor_keys.action))
        key = ("next", self.tensor_keys.reward)
        td = tensordict.clone(False)
        reward = td.get(key).float()
        td.set(key, reward - self.eta_reachability * hinge.reshape(reward.shape))
        loss, meta = super().value_loss(td, next_action)
        meta["reachability_hinge"] = hinge.mean()
        return loss, meta

    def actor_loss(self, tensordict: TensorDictBase, q_weight: float = 1.0) -> tuple[torch.Tensor, dict]:
        """L_actor with the −Q term weighted by ``q_weight`` (0 steps the actor on its hinges alone)."""
        x = self.inputs(tensordict)
        a = self.actor(*x)
        return self.actor_objective(tensordict, x, a, q_weight)

    def actor_objective(self, tensordict, x, a, q_weight: float = 1.0):
        if q_weight == 0:  # the −Q term's gradient is exactly zero: skip the critic, keep zero gradients
            loss, meta = (a * 0).sum(), {}
        else:
            loss, meta = super().actor_objective(tensordict, x, a)
        hinges = self.subgoal_hinges(tensordict, a)
        zero = loss.detach() * 0
        adj = hinges["adjacency_hinge"].mean() if "adjacency_hinge" in hinges else zero
        reach = hinges["reachability_hinge"].mean() if "reachability_hinge" in hinges else zero
        loss_adj, loss_reach = self.eta_adjacency * adj, self.eta_reachability * reach
        meta.update(
            adjacency_hinge=adj.detach(),
            reachability_hinge=reach.detach(),
            loss_adjacency_hinge=loss_adj.detach(),
            loss_reachability_hinge=loss_reach.detach(),
        )
        return q_weight * loss + loss_adj + loss_reach, meta
