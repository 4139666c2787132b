r"""The continuous controller's loss: TD3 on the intrinsic reward plus HRLfD-RbRS's similarity shaping λF^D.

HRAC's continuous controller (Zhang et al. 2020) is TD3 on (s̄, g), s̄ the state with x, y masked (see
:mod:`hrlfd.modules.masking`), with the intrinsic reward :math:`r^l_t = -\lVert\phi(s_t) + g_t - \phi(s_{t+1})\rVert_2`
and the next subgoal :math:`g_{t+1} = h(s_t, g_t, s_{t+1})`, both written by the env transforms. The similarity
shaping F^D (:mod:`hrlfd.losses.shaping`) enters the TD target, the next action being the target actor's:

.. math::
    y = r^l_t + \lambda\big(\gamma_l (1 - d)\,\Phi(s_{t+1}, g_{t+1}, a') - \Phi(s_t, g_t, a_t)\big)
        + \gamma_l (1 - d) \min_{i=1,2} Q'_i(\bar s_{t+1}, g_{t+1}, a' + \epsilon),
    \qquad a' = \pi'_l(\bar s_{t+1}, g_{t+1}),

Φ = 0 after a terminal transition. d is the env's done flag, or with ``inner_dones`` (HRAC on Ant Gather) also
the end of the k-step segment (``("next", "replan")``): the intended form of HRAC's flag, which HRAC's code sets
on the first step of a segment instead.

With ``lookahead_correction`` the actor maximises :math:`Q_1(\bar s, g, \pi) + \lambda\Phi(s, g, \pi)`, the greedy
action of the unshaped problem (Wiewiora et al. 2003); without it the actor loss is TD3's.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey

from hrlfd.losses.shaping import check_shaping, similarity_shaping
from hrlfd.losses.td3 import GoalTD3Loss
from hrlfd.modules.similarity import SimilarityPotential


class ControllerTD3Loss(GoalTD3Loss):
    """Extends :class:`GoalTD3Loss` (``input_keys = [observation, subgoal]``) with λ·F^D in the TD target.

    Args:
        actor, critics: π_l and Q_{1,2}; they mask x, y themselves (:class:`~hrlfd.modules.MaskedObservation`).
        potential: Φ, or None (then λ must be 0 or the shaping is off).
        shaping: λ ≥ 0, the shaping's weight.
        inner_dones: also stop bootstrapping (and zero Φ') where a k-step segment ends.
        lookahead_correction: add λΦ(s, g, π(s, g)) to the actor's objective.
        td3_kwargs: as :class:`GoalTD3Loss` (gamma = γ_l, policy_noise, noise_clip, action bounds, …).

    Keys (``set_keys``): ``reward`` (default ``"intrinsic_reward"``), ``terminated``, ``replan``, ``action``,
    ``observation``, ``subgoal``, ``potential`` (Φ(s_t, g_t, a_t) stored by :meth:`store_potential`).
    """

    @dataclass
    class _AcceptedKeys(GoalTD3Loss._AcceptedKeys):
        reward: NestedKey = "intrinsic_reward"
        replan: NestedKey = "replan"
        observation: NestedKey = "observation"
        subgoal: NestedKey = "subgoal"
        potential: NestedKey = "potential"

    default_keys = _AcceptedKeys
    out_keys = [*GoalTD3Loss.out_keys, "shaping_reward", "demo_potential"]

    def __init__(
        self,
        actor: torch.nn.Module,
        critics,
        *,
        potential: SimilarityPotential | None = None,
        shaping: float = 0.0,
        inner_dones: bool = False,
        lookahead_correction: bool = True,
        **td3_kwargs,
    ) -> None:
        shaping = check_shaping(shaping, potential)
        td3_kwargs.setdefault("input_keys", ["observation", "subgoal"])
        super().__init__(actor, critics, **td3_kwargs)
        self.potential = potential
        self.shaping = shaping
        self.inner_dones = bool(inner_dones)
        self.lookahead_correction = bool(lookahead_correction)

    @property
    def shaping_on(self) -> bool:
        return self.potential is not None and self.shaping > 0

    def stop_flag(self, tensordict: TensorDictBase) -> torch.Tensor:
        """d: the terminal flag, or'ed with the segment end under ``inner_dones``; float (B, 1)."""
        d = tensordict.get(("next", self.tensor_keys.terminated)).bool()
        if self.inner_dones:
            d = d | tensordict.get(("next", self.tensor_keys.replan)).bool()
        return d.float()

    def demo_potential(
        self, observation: torch.Tensor, subgoal: torch.Tensor, action: torch.Tensor | None
    ) -> torch.Tensor:
        """Φ(s, g, a) with a trailing 1 (zeros when the shaping is off)."""
        if not self.shaping_on:
            return torch.zeros(*observation.shape[:-1], 1, device=observation.device)
        return self.potential(observation, subgoal, action).unsqueeze(-1)

    @torch.no_grad()
    def store_potential(self, rows: TensorDictBase) -> TensorDictBase:
        """Φ(s_t, g_t, a_t) of transitions entering the replay buffer, written as ``potential``: a write-time
        transform of TorchRL's replay buffer (``append_transform(loss.store_potential, invert=True)``). Φ is fixed
        by the demonstration and the stored (s_t, g_t, a_t) are never relabelled, so each row's Φ is computed
        once instead of at every sample of it; :meth:`shaping_reward` reads it where present."""
        if self.shaping_on:
            s, g = rows.get(self.tensor_keys.observation), rows.get(self.tensor_keys.subgoal)
            rows.set(self.tensor_keys.potential, self.demo_potential(s, g, rows.get(self.tensor_keys.action)))
        return rows

    @torch.no_grad()
    def shaping_reward(
        self, tensordict: TensorDictBase, next_action: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        r"""(λF^D, Φ(s, g, a)) per sample, F^D = γ_l(1 − d)Φ(s', g', a') − Φ(s, g, a), a' = π'(s̄', g')
        (``next_action`` when the caller has it)."""
        phi = tensordict.get(
            self.tensor_keys.potential, None
        )  # stored at insertion (:meth:`store_potential`)
        if phi is None:
            s, g = tensordict.get(self.tensor_keys.observation), tensordict.get(self.tensor_keys.subgoal)
            phi = self.demo_potential(s, g, tensordict.get(self.tensor_keys.action))
        if not self.shaping_on:
            return torch.zeros_like(phi), phi
        nxt = self.next_inputs(tensordict)
        a2 = self.actor_target(*nxt) if next_action is None else next_action
        phi2 = self.demo_potential(nxt[0], nxt[1], a2)
        f = similarity_shaping(phi, phi2, self.gamma, self.stop_flag(tensordict))
        return self.shaping * f, phi

    def target_value(
        self, tensordict: TensorDictBase, reward: torch.Tensor, next_action: torch.Tensor | None = None
    ) -> torch.Tensor:
        """y = reward + γ_l(1 − d)·min Q'(s̄', g', a' + ε) (``reward`` already shaped; a' = π'(s̄', g'), or
        ``next_action``)."""
        with torch.no_grad():
            nxt = self.next_inputs(tensordict)
            a2 = self.actor_target(*nxt) if next_action is None else next_action
            if self.policy_noise > 0:
                noise = (torch.randn_like(a2) * self.policy_noise).clamp(-self.noise_clip, self.noise_clip)
                a2 = a2 + noise
            a2 = torch.maximum(torch.minimum(a2, self.action_high), self.action_low)
            q2 = torch.minimum(self.critics_target[0](*nxt, a2), self.critics_target[1](*nxt, a2))
            return reward + self.gamma * (1 - self.stop_flag(tensordict)) * q2

    def value_loss(
        self, tensordict: TensorDictBase, next_action: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, dict]:
        """Σ_i ℓ(Q_i(s̄, g, a), y) with y = r^l + λF^D + γ_l(1 − d)·min Q'; one forward of the target actor at
        (s̄', g') serves F^D and the TD target."""
        reward = tensordict.get(("next", self.tensor_keys.reward)).float()
        if next_action is None and self.shaping_on:
            with torch.no_grad():
                next_action = self.actor_target(*self.next_inputs(tensordict))
        shaped, phi = self.shaping_reward(tensordict, next_action)
        y = self.target_value(tensordict, reward + shaped, next_action)
        x = self.inputs(tensordict)
        a = tensordict.get(self.tensor_keys.action)
        q1, q2 = self.critics[0](*x, a), self.critics[1](*x, a)
        loss, extra = self.critic_loss(tensordict, q1, q2, y)
        return loss, {
            "pred_value": q1.detach().mean(),
            "target_value": y.mean(),
            "shaping_reward": shaped.mean(),
            "demo_potential": phi.mean(),
            **extra,
        }

    def actor_objective(self, tensordict, x, a):
        loss, meta = super().actor_objective(tensordict, x, a)
        if self.shaping_on and self.lookahead_correction:
            phi = self.potential(x[0], x[1], a)
            loss = loss - self.shaping * phi.mean()
            meta["lookahead_potential"] = phi.detach().mean()
        return loss, meta
