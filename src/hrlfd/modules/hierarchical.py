"""The hierarchical policy: a manager that proposes a subgoal every k steps, and a controller that acts every step.

TorchRL has no HRL abstraction; :class:`ManagerStep` extends :class:`tensordict.nn.TensorDictModuleBase` so that
``TensorDictSequential(ManagerStep(...), controller)`` is an ordinary TorchRL policy that collectors (single and
multiprocess) can run and whose weights they sync. The timing of proposals is owned by the env transform
:class:`hrlfd.transforms.SubgoalTransition`, which sets ``replan``.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictModuleBase

#: Exploration modes of the manager (stored in a buffer so multiprocess weight sync carries them).
DETERMINISTIC, NOISY, UNIFORM = 0, 1, 2
MODES = {"deterministic": DETERMINISTIC, "noisy": NOISY, "uniform": UNIFORM}


class ManagerStep(TensorDictModuleBase):
    r"""Writes ``subgoal`` where ``replan`` is set; keeps the transitioned subgoal elsewhere.

    Modes (``set_mode``):

    * ``"deterministic"``: g = π_h(s, G) (evaluation);
    * ``"noisy"``: g = clip(π_h(s, G) + N(0, σ²)); with an adjacency network and ``n_candidates`` > 0, HRAC's
      adjacent-subgoal exploration: draw ``n_candidates`` noisy goals and pick one uniformly among those with
      :math:`\lVert\psi(\phi(s)) - \psi(\hat g)\rVert < \varepsilon_k` (ĝ the absolute target), falling back to
      the noise-free goal when none qualifies;
    * ``"uniform"``: g ~ U(low, high) (warm-up and adjacency pre-training).
    """

    def __init__(
        self,
        manager: TensorDictModule,
        *,
        low: Sequence[float] | torch.Tensor,
        high: Sequence[float] | torch.Tensor,
        relative: bool,
        noise_std: float = 1.0,
        adjacency: torch.nn.Module | None = None,
        n_candidates: int = 0,
        adjacency_threshold: float = 1.1,
        mode: str = "noisy",
        manager_out_key: str = "action",
        observation_key: str = "observation",
        subgoal_key: str = "subgoal",
    ) -> None:
        super().__init__()
        self.manager = manager
        self.adjacency = adjacency
        self.relative = relative
        self.noise_std = noise_std
        self.n_candidates = n_candidates
        self.adjacency_threshold = adjacency_threshold
        self.manager_out_key = manager_out_key
        self.observation_key, self.subgoal_key = observation_key, subgoal_key
        self.register_buffer("low", torch.as_tensor(low, dtype=torch.float32))
        self.register_buffer("high", torch.as_tensor(high, dtype=torch.float32))
        self.register_buffer("_mode", torch.tensor(MODES[mode]))
        self.goal_dim = int(self.low.numel())
        self.in_keys = list(dict.fromkeys([*manager.in_keys, observation_key, subgoal_key, "replan"]))
        self.out_keys = [subgoal_key]

    @property
    def mode(self) -> str:
        return {v: k for k, v in MODES.items()}[int(self._mode)]

    def set_mode(self, mode: str) -> ManagerStep:
        if mode not in MODES:
            raise ValueError(f"unknown manager mode {mode!r}; expected one of {sorted(MODES)}")
        self._mode.fill_(MODES[mode])
        return self

    def _clip(self, g: torch.Tensor) -> torch.Tensor:
        return torch.maximum(torch.minimum(g, self.high), self.low)

    def propose(self, tensordict: TensorDictBase) -> torch.Tensor:
        """The manager's subgoal for every row of ``tensordict`` under the current mode."""
        mode = int(self._mode)
        s = tensordict.get(self.observation_key)
        shape = (*s.shape[:-1], self.goal_dim)
        if mode == UNIFORM:
            return self.low + (self.high - self.low) * torch.rand(shape, device=s.device)
        g = self.manager(tensordict.select(*self.manager.in_keys).clone(False)).get(self.manager_out_key)
        if mode == DETERMINISTIC or self.noise_std <= 0:
            return g
        if self.adjacency is None or self.n_candidates <= 0:
            return self._clip(g + self.noise_std * torch.randn_like(g))
        n = self.n_candidates
        cand = self._clip(
            g.unsqueeze(-2) + self.noise_std * torch.randn(*shape[:-1], n, self.goal_dim, device=g.device)
        )
        here = s[..., : self.goal_dim]
        target = here.unsqueeze(-2) + cand if self.relative else cand
        with torch.no_grad():
            dist = (self.adjacency(here).unsqueeze(-2) - self.adjacency(target)).norm(dim=-1)
        ok = dist < self.adjacency_threshold
        any_ok = ok.any(-1, keepdim=True)
        weights = torch.where(any_ok, ok.float(), torch.ones_like(dist)).reshape(-1, n)
        idx = torch.multinomial(weights, 1).reshape(*shape[:-1], 1, 1).expand(*shape[:-1], 1, self.goal_dim)
        chosen = cand.gather(-2, idx).squeeze(-2)
        return torch.where(any_ok, chosen, g)

    @torch.no_grad()
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        replan = tensordict.get("replan")
        if replan.any():
            g = self.propose(tensordict)
            tensordict.set(self.subgoal_key, torch.where(replan, g, tensordict.get(self.subgoal_key)))
        return tensordict
