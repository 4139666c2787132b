r"""The adjacency network's contrastive loss and HRAC's adjacency hinge on its embedding ψ.

* :class:`AdjacencyLoss` (HRAC §2.4) trains ψ on pairs of visited cells labelled l = 1 when they are k-step
  adjacent: :math:`L = \overline{l\,[d - \delta_+]_+} + \overline{(1-l)\,[\delta_- - d]_+}` with
  :math:`d = \sqrt{\lVert\psi(x) - \psi(y)\rVert^2 + 10^{-12}}`, δ₊ = 1.0, δ₋ = 1.2.
* :func:`adjacency_hinge`: HRAC's constraint on the manager, :math:`[\lVert\psi(\phi(s)) - \psi(\hat g)\rVert - \varepsilon_k]_+`.

HRLfD-RbRS's reachability term, also read through ψ, is :class:`hrlfd.losses.ReachabilityTerm`.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.utils import NestedKey
from torch import nn
from torchrl.objectives import LossModule


def embedding_distance(psi_a: torch.Tensor, psi_b: torch.Tensor) -> torch.Tensor:
    """:math:`\\sqrt{\\lVert\\psi_a - \\psi_b\\rVert^2 + 10^{-12}}` (differentiable at 0)."""
    return ((psi_a - psi_b).square().sum(-1) + 1e-12).sqrt()


def adjacency_hinge(psi_here: torch.Tensor, psi_goal: torch.Tensor, epsilon: float) -> torch.Tensor:
    """Per-sample HRAC hinge [‖ψ(φ(s)) − ψ(ĝ)‖ − ε_k]₊ (zero for subgoals within k steps)."""
    return torch.relu(embedding_distance(psi_here, psi_goal) - epsilon)


class AdjacencyLoss(LossModule):
    """Contrastive loss of the adjacency network on labelled pairs (extends TorchRL's ``LossModule``).

    Input keys (renamable with ``set_keys``): ``cell_a``, ``cell_b`` (goal-space points) and ``label`` (1 if the
    two are k-step adjacent). Output: ``loss_adjacency`` and the mean embedding distance of positive and
    negative pairs.
    """

    @dataclass
    class _AcceptedKeys:
        cell_a: NestedKey = "cell_a"
        cell_b: NestedKey = "cell_b"
        label: NestedKey = "label"

    default_keys = _AcceptedKeys
    out_keys = ["loss_adjacency", "adjacency_pos_dist", "adjacency_neg_dist"]

    def __init__(
        self, adjacency_network: nn.Module, *, margin_pos: float = 1.0, margin_neg: float = 1.2
    ) -> None:
        if margin_pos < 0 or margin_neg < margin_pos:
            raise ValueError(f"need 0 ≤ margin_pos ≤ margin_neg, got {margin_pos}, {margin_neg}")
        super().__init__()
        self.adjacency_network = adjacency_network
        self.margin_pos, self.margin_neg = margin_pos, margin_neg

    def _forward_value_estimator_keys(self, **kwargs) -> None:
        pass

    def contrastive(
        self, a: torch.Tensor, b: torch.Tensor, label: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """(loss, embedding distances) for goal-space points ``a``, ``b`` (N, d) and labels (N,); one ψ pass."""
        psi = self.adjacency_network(torch.cat([a, b]).float())
        d = embedding_distance(psi[: len(a)], psi[len(a) :])
        loss = (label * torch.relu(d - self.margin_pos)).mean() + (
            (1 - label) * torch.relu(self.margin_neg - d)
        ).mean()
        return loss, d

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        keys = self.tensor_keys
        label = tensordict.get(keys.label).float().reshape(-1)
        a, b = tensordict.get(keys.cell_a), tensordict.get(keys.cell_b)
        loss, d = self.contrastive(a.reshape(-1, a.shape[-1]), b.reshape(-1, b.shape[-1]), label)
        dd = d.detach()
        pos = (dd * label).sum() / label.sum().clamp_min(1)
        neg = (dd * (1 - label)).sum() / (1 - label).sum().clamp_min(1)
        return TensorDict(loss_adjacency=loss, adjacency_pos_dist=pos, adjacency_neg_dist=neg)
