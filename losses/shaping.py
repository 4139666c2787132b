r"""HRLfD-RbRS's similarity shaping F^D of the controller's reward (paper §4.2), written once for both controllers.

With the similarity potential Φ of :class:`hrlfd.modules.SimilarityPotential` (how alike ⟨s, g, a⟩ is to the
demonstration's triplets), the shaped intrinsic reward is (Ng et al. 1999; Brys et al. 2015)

.. math::
    F^D_t = \gamma_l\,(1 - d_t)\,\Phi(s_{t+1}, g_{t+1}, a_{t+1}) - \Phi(s_t, g_t, a_t), \qquad
    \tilde r^l_t = r^l_t + \lambda F^D_t,

λ ≥ 0 the shaping's weight (the config key ``shaping``), γ_l the controller's discount, d_t the stop flag (Φ = 0
after an episode's end), so :math:`\sum_t \gamma_l^t F^D_t = -\Phi(s_0, g_0, a_0)` over an episode and the
optimal policy is unchanged while the demo's triplets become dense guidance.

Φ depends on the action, so this is Wiewiora et al.'s (2003) *look-ahead advice*: the critic learns
:math:`Q - \lambda\Phi`, which would push the policy away from the demonstrated actions; the look-ahead
correction gives the policy's objective :math:`+\lambda\Phi(s_t, g_t, a_t)` back.

The two controllers differ only in where a_{t+1} comes from: :class:`hrlfd.losses.ControllerA2CLoss` reads it from
the rollout (and takes :math:`\mathbb E_{a\sim\pi}\Phi` past a rollout's cut), :class:`hrlfd.losses.ControllerTD3Loss`
takes the target actor's :math:`\pi'_l(\bar s_{t+1}, g_{t+1})`.
"""

from __future__ import annotations

import torch

from hrlfd.modules.similarity import SimilarityPotential


def check_shaping(shaping: float, potential: SimilarityPotential | None) -> float:
    """λ as a float; a ValueError naming the problem when λ < 0, or λ > 0 without a demonstration's Φ."""
    if shaping < 0:
        raise ValueError(f"shaping (λ) must be ≥ 0, got {shaping}")
    if shaping > 0 and potential is None:
        raise ValueError("the similarity shaping (shaping = λ > 0) needs a demonstration potential Φ")
    return float(shaping)


def similarity_shaping(
    phi: torch.Tensor, phi_next: torch.Tensor, gamma: float, stop: torch.Tensor | None = None
) -> torch.Tensor:
    r"""F^D = γ_l(1 − d)Φ' − Φ, elementwise; ``stop`` = d (bool or float, broadcastable), None for d = 0."""
    if stop is not None:
        phi_next = torch.where(stop.bool(), torch.zeros_like(phi_next), phi_next)
    return gamma * phi_next - phi


__all__ = ["check_shaping", "similarity_shaping"]
