r"""UOF's high-level policy over options (Yang et al. 2021): a policy module that picks an option wherever
``replan`` is set (:class:`hrlfd.transforms.options.OptionTermination`) and writes its waypoint as ``subgoal``.

In an episode that follows the demonstration (``sequenced``) the next option is the demonstrated one, o ← o + 1
(UOF's abstract demonstration is the ordered option list 0, 1, …, M − 1; the last one repeats); otherwise
ε-greedy on the option values, :math:`o = \arg\max_o Q_1(s, o)` with probability 1 − ε, uniform with ε. ε is a
buffer, so the collector's weight sync carries each new value to its workers and a checkpoint keeps it.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import nn


class OptionStep(TensorDictModuleBase):
    """Writes ``option`` and ``subgoal`` where ``replan`` is set; keeps both elsewhere.

    Args:
        q_net: maps the observation's first ``input_dim`` entries to M option values (shared with the loss).
        waypoints: (M, G) absolute goal-space points, option o's target w_o.
        greedy: no ε and no demonstrated order (evaluation).
    """

    def __init__(
        self, q_net: nn.Module, waypoints: torch.Tensor, *, input_dim: int, greedy: bool = False
    ) -> None:
        super().__init__()
        self.q_net, self.input_dim, self.greedy = q_net, input_dim, greedy
        self.register_buffer("waypoints", waypoints.float().clone())
        self.register_buffer("epsilon", torch.ones(()))
        self.in_keys = ["observation", "option", "subgoal", "replan", "sequenced"]
        self.out_keys = ["option", "subgoal"]

    @property
    def n_options(self) -> int:
        return int(self.waypoints.shape[0])

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        replan = tensordict.get("replan")
        prev = tensordict.get("option")
        with torch.no_grad():
            q = self.q_net(tensordict.get("observation")[..., : self.input_dim])
        choice = q.argmax(-1, keepdim=True)
        if not self.greedy:
            explore = torch.rand(choice.shape, device=q.device) < self.epsilon
            uniform = torch.randint(0, self.n_options, choice.shape, device=q.device)
            choice = torch.where(explore, uniform, choice)
            demo = (prev + 1).clamp(0, self.n_options - 1)
            choice = torch.where(tensordict.get("sequenced"), demo, choice)
        option = torch.where(replan, choice, prev)
        subgoal = torch.where(
            replan, self.waypoints[option.clamp_min(0).squeeze(-1)], tensordict.get("subgoal")
        )
        tensordict.set("option", option)
        tensordict.set("subgoal", subgoal)
        return tensordict


__all__ = ["OptionStep"]
