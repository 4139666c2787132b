r"""LfD-HRL, a baseline of HRLfD-RbRS: Brys et al.'s (2015) demonstration shaping at both levels of the hierarchy.

The controller keeps HRLfD-RbRS's similarity shaping λF^D (:mod:`hrlfd.losses.shaping`). The manager gets its own
potential over the demonstration's (state, subgoal) pairs at the segment starts t = 0, k, 2k, …,

.. math::
    \Phi_h(s, g) = \max_j \exp\!\Big(-\tfrac12\Big[\frac{\lVert\phi(s) - \phi(s^D_{jk})\rVert^2}{\sigma_s^2}
        + \frac{\lVert g - g^D_{jk}\rVert^2}{\sigma_g^2}\Big]\Big),

(a subgoal kernel in place of Brys's "same action", the manager's action being continuous) and its k-step TD
target becomes

.. math::
    y = r^h + \lambda_h\big(\gamma_h(1 - d)\,\Phi_h(s_{t+k}, g') - \Phi_h(s_t, g_t)\big)
        + \gamma_h(1 - d)\min_i Q'_i(s_{t+k}, g'), \qquad g' = \pi'_h(s_{t+k}),

with λ_h the config key ``manager_shaping``. Φ_h depends on the subgoal, the manager's action, so this is
look-ahead advice too: the actor maximises :math:`Q_1 + \lambda_h\Phi_h(s, \pi_h(s))` (Wiewiora et al. 2003).
``lfd_hrl`` puts both terms on HRL-0 (η₁ = η₂ = 0), ``lfd_hrl_ac`` on HRAC (η₂ = 20), which HRLfD-RbRS builds on.
Ours, as the published LfD-HRL has no hierarchy: the subgoal kernel, the segment-start pairs, σ_s and σ_g shared with
the controller's kernel, and no extra weight on the subgoal (w = 1).
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase

from hrlfd.losses.manager import ManagerLoss
from hrlfd.losses.shaping import check_shaping, similarity_shaping
from hrlfd.modules.similarity import SimilarityPotential


def manager_potential(
    demo_states: torch.Tensor, demo_subgoals: torch.Tensor, k: int, sigma_s: float, sigma_g: float
) -> SimilarityPotential:
    """Φ_h over the demo's segment starts (rows 0, k, 2k, …): a :class:`SimilarityPotential` without actions."""
    if k < 1:
        raise ValueError(f"k must be ≥ 1, got {k}")
    return SimilarityPotential(
        demo_states[::k], demo_subgoals[::k], None, sigma_s=sigma_s, sigma_g=sigma_g, subgoal_weight=1.0
    )


def manager_loss_choice(
    demo, manager_shaping: float, k: int, sigma_s: float, sigma_g: float
) -> tuple[type[ManagerLoss], dict]:
    """The manager's loss class and its extra arguments: :class:`LfDHRLManagerLoss` with Φ_h when λ_h > 0 and a
    demonstration is given, else :class:`ManagerLoss` with none."""
    if demo is None or not manager_shaping:
        return ManagerLoss, {}
    phi_h = manager_potential(demo.states, demo.subgoals, k, sigma_s, sigma_g)
    return LfDHRLManagerLoss, {"manager_potential": phi_h, "manager_shaping": manager_shaping}


class LfDHRLManagerLoss(ManagerLoss):
    """:class:`ManagerLoss` (its hinges unchanged) with LfD-HRL's λ_h·F_h in the critic's target and λ_h·Φ_h in
    the actor's objective.

    Args:
        manager_potential: Φ_h (:func:`manager_potential`); manager_shaping: λ_h ≥ 0.
        manager_kwargs: as :class:`ManagerLoss`.
    """

    out_keys = [*ManagerLoss.out_keys, "manager_shaping_reward"]

    def __init__(
        self,
        *args,
        manager_potential: SimilarityPotential | None = None,
        manager_shaping: float = 0.0,
        **manager_kwargs,
    ) -> None:
        manager_shaping = check_shaping(manager_shaping, manager_potential)
        super().__init__(*args, **manager_kwargs)
        self.manager_potential, self.manager_shaping = manager_potential, manager_shaping

    def _phi(self, observation: torch.Tensor, subgoal: torch.Tensor) -> torch.Tensor:
        return self.manager_potential(observation, subgoal, None).unsqueeze(-1)

    @torch.no_grad()
    def manager_shaping_reward(
        self, tensordict: TensorDictBase, g_next: torch.Tensor | None = None
    ) -> torch.Tensor:
        """λ_h·F_h per sample, (B, 1): F_h = γ_h(1 − d)Φ_h(s', g') − Φ_h(s, g), g' = π'_h(s') (``g_next`` when
        the caller has it)."""
        phi = self._phi(tensordict.get(self.observation_key), tensordict.get(self.tensor_keys.action))
        if g_next is None:
            g_next = self.actor_target(*self.next_inputs(tensordict))
        phi_next = self._phi(tensordict.get(("next", self.observation_key)), g_next)
        stop = tensordict.get(("next", self.tensor_keys.terminated))
        return self.manager_shaping * similarity_shaping(phi, phi_next, self.gamma, stop.reshape(phi.shape))

    def value_loss(
        self, tensordict: TensorDictBase, next_action: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, dict]:
        """The manager's critic loss on r^h + λ_h·F_h (and the reward-form reachability term, if on); one
        forward of the target actor at s' serves F_h and the TD target."""
        if self.manager_shaping == 0:
            return super().value_loss(tensordict, next_action)
        if next_action is None:
            with torch.no_grad():
                next_action = self.actor_target(*self.next_inputs(tensordict))
        shaped = self.manager_shaping_reward(tensordict, next_action)
        key = ("next", self.tensor_keys.reward)
        td = tensordict.clone(False)
        reward = td.get(key).float()
        td.set(key, reward + shaped.reshape(reward.shape))
        loss, meta = super().value_loss(td, next_action)
        meta["manager_shaping_reward"] = shaped.mean()
        return loss, meta

    def actor_objective(self, tensordict, x, a, q_weight: float = 1.0):
        loss, meta = super().actor_objective(tensordict, x, a, q_weight)
        if self.manager_shaping > 0 and q_weight != 0:
            phi = self._phi(tensordict.get(self.observation_key), a)
            loss = loss - q_weight * self.manager_shaping * phi.mean()
            meta["manager_lookahead_potential"] = phi.detach().mean()
        return loss, meta


__all__ = ["LfDHRLManagerLoss", "manager_loss_choice", "manager_potential"]
