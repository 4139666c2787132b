r"""UOF, a baseline of HRLfD-RbRS (Yang et al. 2021): the option values' intra-option Q-learning.

UOF's high level is a discrete twin Q over options, learnt from a transition per primitive step
(s, o, r, s', c, d) with c = 1 while option o runs on at s' and d the episode's termination:

.. math::
    y = r + \gamma(1 - d)\big[c\,\bar Q'(s', o) + (1 - c)\max_{o'}\bar Q'(s', o')\big], \qquad
    \bar Q' = \min(Q'_1, Q'_2), \qquad L = \textstyle\sum_i \ell_{\text{smooth-}L_1}(Q_i(s, o), y),

y clipped to [``target_low``, ``target_high``] when given (UOF: [−50, 0], its rewards being −1/0). The targets move
by Polyak averaging. Ours: r is the task's own reward (UOF's: −1/0 on the final goal).
"""

from __future__ import annotations

import copy
import math

import torch
from tensordict import TensorDict, TensorDictBase
from torch import nn
from torch.nn import functional as F
from torchrl.objectives import LossModule

from hrlfd.modules.options import option_inputs


class UOFOptionLoss(LossModule):
    """Extends :class:`torchrl.objectives.LossModule`: the intra-option target above, for two option-value nets.

    Args:
        q_nets: two modules mapping an input (B, D) to (B, M) option values.
        gamma: γ per primitive step; input_dim: D, the observation's entries the nets read, then
            ``goal_key``'s (the task's goal, where the nets read it: Ant Maze).
        target_low, target_high: the clip of y (None: none).
    """

    out_keys = ["loss_options", "option_value"]

    def __init__(
        self,
        q_nets,
        *,
        gamma: float = 0.98,
        input_dim: int,
        target_low: float | None = None,
        target_high: float | None = None,
        goal_key: str | None = None,
    ) -> None:
        super().__init__()
        if len(q_nets) != 2 or not 0 <= gamma <= 1:
            raise ValueError("need two option-value nets and gamma in [0, 1]")
        self.q_nets = nn.ModuleList(q_nets)
        self.q_targets = copy.deepcopy(self.q_nets).requires_grad_(False)
        self.gamma, self.input_dim, self.goal_key = gamma, input_dim, goal_key
        self.target_low, self.target_high = target_low, target_high

    def _forward_value_estimator_keys(self, **kwargs) -> None:
        pass

    def _x(self, tensordict: TensorDictBase) -> torch.Tensor:
        return option_inputs(tensordict, self.input_dim, self.goal_key)

    @torch.no_grad()
    def target(self, tensordict: TensorDictBase) -> torch.Tensor:
        """y per sample, (B, 1)."""
        nxt = tensordict.get("next")
        x2 = self._x(nxt)
        q2 = torch.minimum(self.q_targets[0](x2), self.q_targets[1](x2))
        option = tensordict.get("option")
        cont = (~nxt.get("replan")).to(q2.dtype)
        stay = q2.gather(-1, option)
        switch = q2.amax(-1, keepdim=True)
        term = nxt.get("terminated").to(q2.dtype)
        y = nxt.get("reward").float() + self.gamma * (1 - term) * (cont * stay + (1 - cont) * switch)
        if self.target_low is not None or self.target_high is not None:
            y = y.clamp(self.target_low, self.target_high)
        return y

    def forward(self, tensordict: TensorDictBase) -> TensorDict:
        y = self.target(tensordict)
        x, option = self._x(tensordict), tensordict.get("option")
        qs = [net(x).gather(-1, option) for net in self.q_nets]
        loss = sum(F.smooth_l1_loss(q, y) for q in qs)
        return TensorDict({"loss_options": loss, "option_value": qs[0].detach().mean()}, batch_size=[])

    @torch.no_grad()
    def update_targets(self, tau: float) -> None:
        """θ' ← (1 − τ)θ' + τθ."""
        torch._foreach_lerp_(list(self.q_targets.parameters()), list(self.q_nets.parameters()), tau)


def option_epsilon(episodes: int, start: float, end: float, decay_episodes: float) -> float:
    """UOF's ε-greedy schedule over options, :math:`\\varepsilon = e_{end} + (e_{start} - e_{end})\\exp(-n/N)`."""
    if decay_episodes <= 0:
        return end
    return end + (start - end) * math.exp(-episodes / decay_episodes)


__all__ = ["UOFOptionLoss", "option_epsilon"]
