r"""Success-driven exploration per subtask: A²'s adaptive exploration and UOF's AAES (Yang et al. 2022, 2021).

Each subtask (waypoint) j keeps a success rate :math:`sr_j`, moved after each measurement by
:math:`sr_j \leftarrow (1 - \tau)\,sr_j + \tau\,\widehat{sr}_j`, and the policy explores it with

.. math::
    \varepsilon_j = \varepsilon_{\max}(1 - sr_j) \ \text{(a uniform random action)}, \qquad
    \sigma_j = \sigma_{\max}(1 - sr_j) \ \text{(Gaussian noise on the others, continuous actions)},

A²'s and UOF's DDPG rule (ε_max = 0.2, σ_max = 0.05 of the action range), so a mastered subtask is acted on
almost deterministically and an ill-learnt one stochastically. A² measures :math:`\widehat{sr}_j` by 30 test
episodes per subtask after each epoch; here it is the share of the attempts at j that reached it in the last
collector batch (ours: no extra episodes), with τ = ``tau``.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase


class AdaptiveExploration(TensorDictModuleBase):
    """A policy module after the actor: replaces ``action`` by a uniform one with probability ε_j (discrete:
    ``n_actions`` choices; continuous: uniform in ±``action_limit``) and adds N(0, (σ_j·limit)²) otherwise
    (continuous only, clipped to the limit), j = ``waypoint``. ``success`` is a buffer, so a collector's weight
    sync and a checkpoint carry it.

    Args:
        n_subtasks: M; eps_max, sigma_max: ε_max and σ_max; tau: τ.
        n_actions: the number of discrete actions, or None for continuous ones within ±``action_limit``.
    """

    def __init__(
        self,
        n_subtasks: int,
        *,
        eps_max: float = 0.2,
        sigma_max: float = 0.05,
        tau: float = 0.3,
        n_actions: int | None = None,
        action_limit: float = 1.0,
        index_key: str = "waypoint",
        action_key: str = "action",
    ) -> None:
        super().__init__()
        if n_subtasks < 1 or not 0 <= eps_max <= 1 or sigma_max < 0 or not 0 < tau <= 1:
            raise ValueError("need n_subtasks ≥ 1, eps_max in [0, 1], sigma_max ≥ 0 and tau in (0, 1]")
        self.in_keys, self.out_keys = [index_key, action_key], [action_key]
        self.index_key, self.action_key = index_key, action_key
        self.eps_max, self.sigma_max, self.tau = eps_max, sigma_max, tau
        self.n_actions, self.action_limit = n_actions, action_limit
        self.register_buffer("success", torch.zeros(n_subtasks))

    def epsilon(self, index: torch.Tensor) -> torch.Tensor:
        return self.eps_max * (1 - self.success[index])

    def sigma(self, index: torch.Tensor) -> torch.Tensor:
        return self.sigma_max * (1 - self.success[index])

    @torch.no_grad()
    def update(self, index: torch.Tensor, reached: torch.Tensor) -> None:
        """Move sr_j towards the success share of the attempts at j in ``index``/``reached`` (1-d, same length);
        subtasks without an attempt keep their rate."""
        index = index.reshape(-1).long().to(self.success.device)
        reached = reached.reshape(-1).to(self.success)
        tries = torch.zeros_like(self.success).index_add_(0, index, torch.ones_like(reached))
        hits = torch.zeros_like(self.success).index_add_(0, index, reached)
        tried = tries > 0
        rate = hits / tries.clamp_min(1)
        self.success.copy_(torch.where(tried, (1 - self.tau) * self.success + self.tau * rate, self.success))

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        index = tensordict.get(self.index_key).squeeze(-1).long()
        action = tensordict.get(self.action_key)
        eps = self.epsilon(index)
        explore = torch.rand(eps.shape, device=eps.device) < eps
        if self.n_actions is not None:
            uniform = torch.randint(0, self.n_actions, action.shape, device=action.device)
            action = torch.where(explore.reshape(action.shape), uniform, action)
        else:
            lim = self.action_limit
            noisy = action + torch.randn_like(action) * (self.sigma(index) * lim).unsqueeze(-1)
            uniform = (torch.rand_like(action) * 2 - 1) * lim
            action = torch.where(explore.unsqueeze(-1), uniform, noisy.clamp(-lim, lim))
        tensordict.set(self.action_key, action)
        return tensordict


__all__ = ["AdaptiveExploration"]
