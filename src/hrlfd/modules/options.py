r"""UOF's high-level policy over options (Yang et al. 2021): a policy module that picks an option wherever
``replan`` is set (:class:`hrlfd.transforms.options.OptionTermination`) and writes its waypoint as ``subgoal``.

In an episode that follows the demonstration (``sequenced``) the next option is the demonstrated one, o ← o + 1
(UOF's abstract demonstration is the ordered option list 0, 1, …, M − 1; the last one repeats); otherwise
ε-greedy on the option values, :math:`o = \arg\max_o Q_1(s, o)` with probability 1 − ε, uniform with ε. ε is a
buffer, so the collector's weight sync carries each new value to its workers and a checkpoint keeps it.

On the continuous tasks the option values also read the task's goal (``goal_key``: Ant Maze's G; UOF's
high level sees state ⊕ desired goal), the waypoints are placed per episode from the anchor and final goal the
env transform carries (:func:`hrlfd.transforms.waypoints.waypoint_table`), and the subgoal is written relative,
w_o − φ(s).
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import nn

from hrlfd.transforms.waypoints import waypoint_at


class OptionStep(TensorDictModuleBase):
    """Writes ``option`` and ``subgoal`` where ``replan`` is set; keeps both elsewhere.

    Args:
        q_net: maps the observation's first ``input_dim`` entries (then ``goal_key``'s) to M option values
            (shared with the loss).
        waypoints: (M, G) absolute goal-space points, option o's target w_o; with ``anchored`` relative to the
            episode's anchor, with ``final`` the listed ones only (the episode's goal is option M − 1).
        greedy: no ε and no demonstrated order (evaluation).
        relative: write w_o − φ(s) (φ(s) = s[:G]).
    """

    def __init__(
        self,
        q_net: nn.Module,
        waypoints: torch.Tensor,
        *,
        input_dim: int,
        greedy: bool = False,
        relative: bool = False,
        anchored: bool = False,
        final: bool = False,
        goal_key: str | None = None,
    ) -> None:
        super().__init__()
        self.q_net, self.input_dim, self.greedy = q_net, input_dim, greedy
        self.relative, self.anchored, self.final, self.goal_key = relative, anchored, final, goal_key
        self.register_buffer("waypoints", waypoints.float().clone())
        self.register_buffer("epsilon", torch.ones(()))
        self.in_keys = ["observation", "option", "subgoal", "replan", "sequenced"]
        self.in_keys += (
            ["waypoint_anchor"] * anchored + ["waypoint_final"] * final + [goal_key] * bool(goal_key)
        )
        self.out_keys = ["option", "subgoal"]

    @property
    def n_options(self) -> int:
        return int(self.waypoints.shape[0]) + self.final

    def targets(self, tensordict: TensorDictBase, option: torch.Tensor) -> torch.Tensor:
        """The subgoal of ``option`` (*bs, 1) in every env: w_o, or w_o − φ(s) when ``relative``."""
        w = waypoint_at(
            self.waypoints, tensordict, option.clamp_min(0), anchored=self.anchored, final=self.final
        )
        if self.relative:
            w = w - tensordict.get("observation")[..., : w.shape[-1]]
        return w

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        replan = tensordict.get("replan")
        prev = tensordict.get("option")
        with torch.no_grad():
            q = self.q_net(option_inputs(tensordict, self.input_dim, self.goal_key))
        choice = q.argmax(-1, keepdim=True)
        if not self.greedy:
            explore = torch.rand(choice.shape, device=q.device) < self.epsilon
            uniform = torch.randint(0, self.n_options, choice.shape, device=q.device)
            choice = torch.where(explore, uniform, choice)
            demo = (prev + 1).clamp(0, self.n_options - 1)
            choice = torch.where(tensordict.get("sequenced"), demo, choice)
        option = torch.where(replan, choice, prev)
        subgoal = torch.where(replan, self.targets(tensordict, option), tensordict.get("subgoal"))
        tensordict.set("option", option)
        tensordict.set("subgoal", subgoal)
        return tensordict


def option_inputs(td: TensorDictBase, input_dim: int, goal_key: str | None = None) -> torch.Tensor:
    """What the option values read: the observation's first ``input_dim`` entries, then ``goal_key``'s."""
    x = td.get("observation")[..., :input_dim]
    return x if goal_key is None else torch.cat([x, td.get(goal_key).to(x)], dim=-1)


__all__ = ["OptionStep", "option_inputs"]
