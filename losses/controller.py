r"""The discrete controller's loss: HRAC's A2C on k-segments plus HRLfD-RbRS's similarity shaping λF^D.

:class:`ControllerA2CLoss` (the Maze, HRAC's A2C controller) adds λF^D (:mod:`hrlfd.losses.shaping`) to the
intrinsic rewards before the k-segment advantages are computed (GAE inside a segment, no bootstrap where the
segment ends; λ_GAE = 1 gives HRAC's Monte-Carlo segment returns). A rollout cut inside a segment bootstraps with
V(s_T, g_T) and uses :math:`\mathbb E_{a\sim\pi}\Phi(s_T, g_T, a)` for the unknown next action.

With ``lookahead_correction`` (default) the policy's advantage gets +λΦ(s_t, g_t, a_t) back (Wiewiora et al.
2003, see :mod:`hrlfd.losses.shaping`); the critic learns the shaped value. With Monte-Carlo returns the shaping
then telescopes to the segment's end term, so its guidance comes through bootstrapping: λ_GAE < 1, or ``nstep``
= n > 0 for the n-step target :math:`G^{(n)}_t = \sum_{i<n}\gamma^i r_{t+i} + \gamma^n V(s_{t+n}, g_{t+n})`,
cut at the segment's end.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.utils import NestedKey
from torchrl.objectives import A2CLoss

from hrlfd.losses.shaping import check_shaping, similarity_shaping
from hrlfd.modules.similarity import SimilarityPotential


class ControllerA2CLoss(A2CLoss):
    """Extends TorchRL's :class:`~torchrl.objectives.A2CLoss`: segment-truncated returns of the intrinsic reward
    plus λ·F^D. Works on collector batches ``[..., T]`` (time last). Extra outputs: ``shaping_reward`` (mean λF),
    ``demo_potential`` (mean Φ), ``intrinsic_return`` (mean G_t).
    """

    @dataclass
    class _AcceptedKeys(A2CLoss._AcceptedKeys):
        observation: NestedKey = "observation"
        subgoal: NestedKey = "subgoal"
        segment_end: NestedKey = "replan"
        intrinsic_reward: NestedKey = "intrinsic_reward"

    default_keys = _AcceptedKeys

    def __init__(
        self,
        actor_network,
        critic_network,
        *,
        gamma: float = 0.99,
        potential: SimilarityPotential | None = None,
        shaping: float = 0.0,
        gae_lambda: float = 1.0,
        lookahead_correction: bool = True,
        nstep: int = 0,
        **a2c_kwargs,
    ) -> None:
        if not 0.0 <= gamma <= 1.0:
            raise ValueError(f"gamma must lie in [0, 1], got {gamma}")
        shaping = check_shaping(shaping, potential)
        a2c_kwargs.setdefault("entropy_coeff", 0.01)
        a2c_kwargs.setdefault("critic_coeff", 1.0)
        a2c_kwargs.setdefault("loss_critic_type", "l2")
        super().__init__(actor_network, critic_network, **a2c_kwargs)
        if not 0.0 <= gae_lambda <= 1.0:
            raise ValueError(f"gae_lambda must lie in [0, 1], got {gae_lambda}")
        self.gamma, self.shaping, self.gae_lambda = gamma, shaping, gae_lambda
        if nstep < 0:
            raise ValueError(f"nstep must be ≥ 0 (0: GAE), got {nstep}")
        self.lookahead_correction, self.nstep = lookahead_correction, int(nstep)
        self.potential = potential

    def _critic_value(self, observation: torch.Tensor, subgoal: torch.Tensor) -> torch.Tensor:
        keys = self.tensor_keys
        td = self._bare(observation, subgoal)
        with torch.no_grad(), self.critic_network_params.to_module(self.critic_network):
            return self.critic_network(td).get(keys.value)

    def _bare(self, observation: torch.Tensor, subgoal: torch.Tensor) -> TensorDictBase:
        keys = self.tensor_keys
        return TensorDict(
            {keys.observation: observation, keys.subgoal: subgoal}, batch_size=observation.shape[:-1]
        )

    def _action_probs(self, observation: torch.Tensor, subgoal: torch.Tensor) -> torch.Tensor:
        td = self._bare(observation, subgoal)
        with torch.no_grad(), self.actor_network_params.to_module(self.actor_network):
            dist = self.actor_network.get_dist(td)
        return dist.probs

    def demo_potential(self, tensordict: TensorDictBase) -> torch.Tensor:
        """Φ(s_t, g_t, a_t) for every row, shape ``[..., T]``."""
        keys = self.tensor_keys
        return self.potential(
            tensordict.get(keys.observation), tensordict.get(keys.subgoal), tensordict.get(keys.action)
        )

    def shaping_reward(self, tensordict: TensorDictBase) -> torch.Tensor:
        """F^D_t = γΦ(s_{t+1}, g_{t+1}, a_{t+1}) − Φ(s_t, g_t, a_t), shape ``[..., T, 1]`` (unweighted)."""
        keys = self.tensor_keys
        phi = self.demo_potential(tensordict)
        nxt = tensordict.get("next")
        s_T, g_T = nxt.get(keys.observation)[..., -1, :], nxt.get(keys.subgoal)[..., -1, :]
        if self.potential.discrete:
            phi_T = self.potential.expected(s_T, g_T, self._action_probs(s_T, g_T))
        else:
            phi_T = torch.zeros_like(phi[..., -1])
        phi_next = torch.cat([phi[..., 1:], phi_T.unsqueeze(-1)], dim=-1)
        return similarity_shaping(phi, phi_next, self.gamma, nxt.get(keys.done).squeeze(-1)).unsqueeze(-1)

    def segment_returns(self, tensordict: TensorDictBase, rewards: torch.Tensor) -> torch.Tensor:
        """G_t = r_t + γ(1 − end_t)G_{t+1} over the time dim; a cut inside a segment bootstraps with V."""
        adv, value = self.segment_advantages(tensordict, rewards, gae_lambda=1.0)
        return adv + value

    def segment_advantages(
        self, tensordict: TensorDictBase, rewards: torch.Tensor, gae_lambda: float | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        r"""GAE inside k-segments: :math:`\delta_t = r_t + \gamma(1-e_t)V(s_{t+1}, g_{t+1}) - V(s_t, g_t)`,
        :math:`\hat A_t = \delta_t + \gamma\lambda_{GAE}(1-e_t)\hat A_{t+1}`, e_t = segment end. With
        λ_GAE = 1 this is HRAC's segment-truncated Monte-Carlo return minus V. Returns (Â, V), shape ``[..., T, 1]``.
        """
        lam = self.gae_lambda if gae_lambda is None else gae_lambda
        keys = self.tensor_keys
        nxt = tensordict.get("next")
        end = nxt.get(keys.segment_end).to(rewards.dtype)
        value = self._critic_value(tensordict.get(keys.observation), tensordict.get(keys.subgoal))
        v_T = self._critic_value(nxt.get(keys.observation)[..., -1:, :], nxt.get(keys.subgoal)[..., -1:, :])
        v_next = torch.cat([value[..., 1:, :], v_T], dim=-2) * (1 - end)
        delta = rewards + self.gamma * v_next - value
        carry = (1 - end) * self.gamma * lam
        adv = torch.empty_like(rewards)
        a = torch.zeros_like(rewards[..., -1, :])
        for t in range(rewards.shape[-2] - 1, -1, -1):  # over time only
            a = delta[..., t, :] + carry[..., t, :] * a
            adv[..., t, :] = a
        return adv, value

    def segment_nstep_returns(
        self, tensordict: TensorDictBase, rewards: torch.Tensor, n: int
    ) -> tuple[torch.Tensor, torch.Tensor]:
        r"""n-step targets inside k-segments and V, shape ``[..., T, 1]`` each: :math:`G^{(j)}_t = r_t +
        \gamma(1 - e_t)\,G^{(j-1)}_{t+1}` with :math:`G^{(0)} = V` and V(s_T, g_T) past the rollout's cut."""
        keys = self.tensor_keys
        nxt = tensordict.get("next")
        keep = self.gamma * (1 - nxt.get(keys.segment_end).to(rewards.dtype))
        value = self._critic_value(tensordict.get(keys.observation), tensordict.get(keys.subgoal))
        v_T = self._critic_value(nxt.get(keys.observation)[..., -1:, :], nxt.get(keys.subgoal)[..., -1:, :])
        g = value
        for _ in range(n):
            g = rewards + keep * torch.cat([g[..., 1:, :], v_T], dim=-2)
        return g, value

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        keys = self.tensor_keys
        td = tensordict.clone(False)
        r = td.get(("next", keys.intrinsic_reward)).float()
        shaped = torch.zeros_like(r)
        bias = torch.zeros_like(r)
        phi_mean = r.new_zeros(())
        if self.shaping > 0:
            phi = self.demo_potential(td).unsqueeze(-1)
            shaped = self.shaping * self.shaping_reward(td)
            phi_mean = phi.mean()
            if self.lookahead_correction:
                bias = self.shaping * phi
        if self.nstep > 0:
            target, value = self.segment_nstep_returns(td, r + shaped, self.nstep)
            adv = target - value
        else:
            adv, value = self.segment_advantages(td, r + shaped)
        td.set(keys.value_target, adv + value)
        td.set(keys.advantage, adv + bias)
        out = super().forward(td)
        out.set("shaping_reward", shaped.mean().detach())
        out.set("demo_potential", phi_mean.detach())
        out.set("intrinsic_return", (adv + value).mean().detach())
        return out
