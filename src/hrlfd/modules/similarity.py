r"""The demonstration similarity potential Φ of HRLfD-RbRS (paper §4.2, after Brys et al. 2015).

For an agent triplet x = ⟨s, g, a⟩ and a demo triplet x^D = ⟨s^D, g^D, a^D⟩:

.. math::
    h(x, x^D) = \kappa_a(a, a^D)\,\exp\!\Big(-\tfrac12\Big[\tfrac{\lVert f(s) - f(s^D)\rVert^2}{\sigma_s^2}
                + w\,\tfrac{\lVert g - g^D\rVert^2}{\sigma_g^2}\Big]\Big),
    \qquad \Phi(s, g, a) = \max_{x^D \in \mathrm{Lo}_{demo}} h(x, x^D),

with κ_a = 1[a = a^D] for discrete actions, a Gaussian kernel exp(−½‖a − a^D‖²/σ_a²) for continuous ones, and
κ_a = 1 for a demo without actions. f selects the state features compared (the goal-space coordinates φ(s) by
default). The shaping reward is F = γΦ(s′, g′, a′) − Φ(s, g, a) (:mod:`hrlfd.losses.controller`).

The exponent is one matmul against all demo rows, no loop over batch or demo rows: with the features
u = [f(s)/σ_s, √w·g/σ_g] (and a/σ_a appended for continuous actions, so the action kernel joins the same
product), ‖u − u^D‖² = ‖u − c‖² + ‖u^D − c‖² − 2(u − c)·(u^D − c), each term centred at the demo's mean c so
that the cancellation error scales with the demo's spread rather than with the coordinates' magnitude; the demo's
side is computed once.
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
        self._demo_side("plain", self.demo_features)
        if demo_actions is not None and not self.discrete:
            self._demo_side("joint", torch.cat([self.demo_features, self.demo_actions], -1))

    def _demo_side(self, name: str, demo: torch.Tensor) -> None:
        """The demo's centred rows, their squared norms and the centre, as non-persistent buffers (derived from
        the saved ones, so a state dict holds what it held before)."""
        centre = demo.mean(0)
        rows = demo - centre
        self.register_buffer(f"_{name}_centre", centre, persistent=False)
        self.register_buffer(f"_{name}_rows", rows, persistent=False)
        self.register_buffer(f"_{name}_sq", rows.square().sum(-1), persistent=False)

    def _load_from_state_dict(self, state_dict, prefix, *args, **kwargs) -> None:
        super()._load_from_state_dict(state_dict, prefix, *args, **kwargs)
        self._demo_side("plain", self.demo_features)
        if self.demo_actions is not None and not self.discrete:
            self._demo_side("joint", torch.cat([self.demo_features, self.demo_actions], -1))

    def squared_distances(self, x: torch.Tensor, side: str = "plain") -> torch.Tensor:
        """(N, T) ‖x − u^D‖² of features x (N, D) to every demo row, by one centred matmul."""
        centre, rows, sq = (getattr(self, f"_{side}_{k}") for k in ("centre", "rows", "sq"))
        xc = x - centre
        return (xc.square().sum(-1, keepdim=True) + sq - 2 * xc @ rows.T).clamp_min(0)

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
        with_actions = self.demo_actions is not None and actions is not None
        if with_actions and not self.discrete:
            a = actions.reshape(-1, self.demo_actions.shape[-1]).float() / self.sigma_a
            exponent = -0.5 * self.squared_distances(torch.cat([x, a], -1), "joint")
        else:
            exponent = -0.5 * self.squared_distances(x)
            if with_actions:  # κ_a = 1[a = a^D]
                same = actions.reshape(-1, 1).long() == self.demo_actions[None, :]
                exponent = exponent.masked_fill(~same, float("-inf"))
        return exponent.amax(-1).exp().reshape(lead)

    def expected(self, states: torch.Tensor, subgoals: torch.Tensor, probs: torch.Tensor) -> torch.Tensor:
        """E_{a∼π}[Φ(s, g, a)] for discrete actions with probabilities ``probs`` (..., n_actions)."""
        n = probs.shape[-1]
        lead = states.shape[:-1]
        s = states.unsqueeze(-2).expand(*lead, n, states.shape[-1])
        g = subgoals.unsqueeze(-2).expand(*lead, n, subgoals.shape[-1])
        a = torch.arange(n, device=states.device).expand(*lead, n)
        return (self.forward(s, g, a) * probs).sum(-1)
