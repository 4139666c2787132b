r"""The demonstration similarity potential Φ of HRLfD-RbRS (paper §4.2, after Brys et al. 2015).

For an agent triplet x = ⟨s, g, a⟩ and a demo triplet x^D = ⟨s^D, g^D, a^D⟩:

.. math::
    h(x, x^D) = \kappa_a(a, a^D)\,\exp\!\Big(-\tfrac12\Big[\tfrac{\lVert f(s) - f(s^D)\rVert^2}{\sigma_s^2}
                + w\,\tfrac{\lVert g - g^D\rVert^2}{\sigma_g^2}\Big]\Big),
    \qquad \Phi(s, g, a) = \max_{x^D \in \mathrm{Lo}_{demo}} h(x, x^D),

with κ_a = 1[a = a^D] for discrete actions, a Gaussian kernel exp(−½‖a − a^D‖²/σ_a²) for continuous ones, and
κ_a = 1 for a demo without actions. f selects the state features compared (the goal-space coordinates φ(s) by
default). The shaping reward is F = γΦ(s′, g′, a′) − Φ(s, g, a) (:mod:`hrlfd.losses.controller`).

Everything is one ``torch.cdist`` against all demo rows: no loop over batch or demo rows.
"""

from __future__ import annotations

import torch
from torch import nn


class SimilarityPotential(nn.Module):
    """Φ(s, g, a) against a fixed demonstration (held in buffers, so it moves with ``.to(device)``).

    Args:
        demo_states: (T, S) demo states.
        demo_subgoals: (T, G) demo subgoals, in the same convention (absolute/relative) as the agent's.
        demo_actions: (T,) int64, (T, A) float, or None.
        state_dims: indices of the state features compared (default: the first G, i.e. φ(s)).
        sigma_s, sigma_g, sigma_a: kernel widths; ``subgoal_weight`` is w (> 1 weighs the subgoal more).
    """

    def __init__(
        self,
        demo_states: torch.Tensor,
        demo_subgoals: torch.Tensor,
        demo_actions: torch.Tensor | None = None,
        *,
        state_dims: list[int] | None = None,
        sigma_s: float = 1.0,
        sigma_g: float = 1.0,
        sigma_a: float = 1.0,
        subgoal_weight: float = 2.0,
    ) -> None:
        super().__init__()
        for name, v in (("sigma_s", sigma_s), ("sigma_g", sigma_g), ("sigma_a", sigma_a)):
            if v <= 0:
                raise ValueError(f"{name} must be > 0, got {v}")
        if subgoal_weight < 0:
            raise ValueError(f"subgoal_weight must be ≥ 0, got {subgoal_weight}")
        g_dim = demo_subgoals.shape[-1]
        dims = list(range(g_dim)) if state_dims is None else list(state_dims)
        self.register_buffer("state_dims", torch.tensor(dims, dtype=torch.long))
        self.sigma_s, self.sigma_g, self.sigma_a, self.w = sigma_s, sigma_g, sigma_a, subgoal_weight
        self.register_buffer("demo_features", self.features(demo_states.float(), demo_subgoals.float()))
        self.discrete = demo_actions is not None and not torch.is_floating_point(demo_actions)
        if demo_actions is None:
            self.register_buffer("demo_actions", None)
        else:
            a = demo_actions.long() if self.discrete else demo_actions.float() / sigma_a
            self.register_buffer("demo_actions", a)

    def features(self, states: torch.Tensor, subgoals: torch.Tensor) -> torch.Tensor:
        """[f(s)/σ_s, √w·g/σ_g]: squared Euclidean distances of these are the kernel's exponent."""
        f = states.index_select(-1, self.state_dims) / self.sigma_s
        return torch.cat([f, (self.w**0.5 / self.sigma_g) * subgoals], dim=-1)

    def forward(
        self, states: torch.Tensor, subgoals: torch.Tensor, actions: torch.Tensor | None
    ) -> torch.Tensor:
        """Φ for a batch of any leading shape; returns the leading shape (no trailing 1)."""
        lead = states.shape[:-1]
        x = self.features(states.float(), subgoals.float()).reshape(-1, self.demo_features.shape[-1])
        sq = torch.cdist(x, self.demo_features).square()  # (N, T)
        if self.demo_actions is not None and actions is not None:
            if self.discrete:
                a = actions.reshape(-1).long()
                log_k = torch.where(a[:, None] == self.demo_actions[None, :], 0.0, float("-inf"))
            else:
                a = actions.reshape(-1, self.demo_actions.shape[-1]).float() / self.sigma_a
                log_k = -0.5 * torch.cdist(a, self.demo_actions).square()
            sq_total = -0.5 * sq + log_k
        else:
            sq_total = -0.5 * sq
        return sq_total.amax(-1).exp().reshape(lead)

    def expected(self, states: torch.Tensor, subgoals: torch.Tensor, probs: torch.Tensor) -> torch.Tensor:
        """E_{a∼π}[Φ(s, g, a)] for discrete actions with probabilities ``probs`` (..., n_actions)."""
        n = probs.shape[-1]
        lead = states.shape[:-1]
        s = states.unsqueeze(-2).expand(*lead, n, states.shape[-1])
        g = subgoals.unsqueeze(-2).expand(*lead, n, subgoals.shape[-1])
        a = torch.arange(n, device=states.device).expand(*lead, n)
        return (self.forward(s, g, a) * probs).sum(-1)
