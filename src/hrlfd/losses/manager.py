r"""The manager's loss: TD3 on k-step transitions plus the two subgoal hinges (HRAC + HRLfD-RbRS).

.. math::
    L_{actor} = -\overline{Q_1(s, G, \pi_h(s, G))}
        + \eta_2\,\overline{[\lVert\psi(\phi(s)) - \psi(\hat g)\rVert - \varepsilon_k]_+}
        + \eta_1\,\overline{[\min_j \lVert\psi(\hat g) - \psi(\phi(s^D_j))\rVert/(c\,\varepsilon_k) - 1]_+}

with ĝ = φ(s) + π_h(s, G) for relative subgoals and ĝ = π_h(s, G) for absolute ones, c = m/k. The critic loss is
TorchRL's TD3 critic loss on the stored (or off-policy relabelled) subgoal. η₂ is HRAC's adjacency coefficient, η₁
the paper's reachability coefficient; either may be 0 (the ablations are these switches).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torch import nn

from hrlfd.losses.adjacency import adjacency_hinge, reachability_hinge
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
        demo_goals: (T, d) goal-space points φ(s^D_j) of the demonstration, or None.
        eta_adjacency: η₂; eta_reachability: η₁; epsilon: ε_k; reach_c: c = m/k; relative: subgoal convention.
        observation_key: where φ(s) is read (its first ``goal_dim`` entries).
    """

    out_keys = [*GoalTD3Loss.out_keys, "loss_adjacency_hinge", "loss_reachability_hinge"]

    def __init__(
        self,
        actor: nn.Module,
        critics: Sequence[nn.Module],
        *,
        adjacency_network: nn.Module,
        demo_goals: torch.Tensor | None = None,
        eta_adjacency: float = 20.0,
        eta_reachability: float = 0.0,
        epsilon: float = 1.1,
        reach_c: float = 1.0,
        relative: bool = False,
        goal_dim: int = 2,
        observation_key: NestedKey = "observation",
        **td3_kwargs,
    ) -> None:
        if eta_adjacency < 0 or eta_reachability < 0:
            raise ValueError("eta_adjacency and eta_reachability must be ≥ 0")
        if epsilon <= 0 or reach_c <= 0:
            raise ValueError("epsilon and reach_c must be > 0")
        if eta_reachability > 0 and demo_goals is None:
            raise ValueError("the reachability hinge (eta_reachability > 0) needs a demonstration")
        super().__init__(actor, critics, **td3_kwargs)
        self.__dict__["adjacency_network"] = adjacency_network  # not a parameter of this loss
        self.eta_adjacency, self.eta_reachability = float(eta_adjacency), float(eta_reachability)
        self.epsilon, self.reach_c, self.relative, self.goal_dim = epsilon, reach_c, relative, goal_dim
        self.observation_key = observation_key
        self.register_buffer("demo_goals", None if demo_goals is None else demo_goals.float())

    def subgoal_target(
        self, tensordict: TensorDictBase, subgoal: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """(φ(s), ĝ): ĝ = φ(s) + g for relative subgoals, g for absolute ones."""
        here = tensordict.get(self.observation_key)[..., : self.goal_dim]
        return here, (here + subgoal if self.relative else subgoal)

    def subgoal_hinges(self, tensordict: TensorDictBase, subgoal: torch.Tensor) -> dict[str, torch.Tensor]:
        """Per-sample adjacency and reachability hinges of ``subgoal`` (differentiable in ``subgoal``)."""
        out: dict[str, torch.Tensor] = {}
        if self.eta_adjacency == 0 and self.eta_reachability == 0:
            return out
        here, target = self.subgoal_target(tensordict, subgoal)
        psi = self.adjacency_network
        with _frozen(psi):
            psi_goal = psi(target)
            if self.eta_adjacency > 0:
                with torch.no_grad():
                    psi_here = psi(here)
                out["adjacency_hinge"] = adjacency_hinge(psi_here, psi_goal, self.epsilon)
            if self.eta_reachability > 0:
                with torch.no_grad():
                    psi_demo = psi(self.demo_goals)
                out["reachability_hinge"] = reachability_hinge(psi_goal, psi_demo, self.epsilon, self.reach_c)
        return out

    def actor_objective(self, tensordict, x, a):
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
        return loss + loss_adj + loss_reach, meta
