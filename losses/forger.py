r"""ForgER, a baseline of HRLfD-RbRS (Skrynnik et al. 2021): the loss terms on the demonstration's rows.

ForgER trains DQfD-style agents on batches that mix the demo's transitions with the agent's
(:class:`hrlfd.data.forger.ForgERReplay`): a TD loss weighted by the prioritized replay's importance weights w on
every row, and on the demo rows a large-margin term :math:`\max_a[Q(s, a) + \ell(a_E, a)] - Q(s, a_E)`. Our levels
have continuous actions (the manager's subgoal, Ant's and Meta-World's torques) or an on-policy controller (the
Maze's A2C), where the margin has no form, so the demo rows get a behaviour-cloning term instead (Nair et al.
2018), weighted λ_BC (``forger_bc``):

.. math::
    L_{TD} = \overline{w\,\textstyle\sum_i \ell(Q_i(s, a), y)}, \qquad
    L^{h}_{BC} = \lambda_{BC}\,\overline{\lVert \mu_h(s) - g^D \rVert^2}_{\,D}, \qquad
    L^{l}_{BC} = \lambda_{BC}\,\overline{\lVert \pi_l(s, g) - a^D \rVert^2}_{\,D},

the bar with D the mean over the batch's demo rows (zero without one). The Maze's A2C controller learns on-policy
from its own rollouts, so there it is the cross-entropy on the whole demo, with a weight that follows the demo's
share of the batches, :math:`L^{l}_{CE} = \lambda_{BC}(1 - p)\,\overline{-\log\pi_l(a^D \mid s^D, g^D)}`.
Ours (ForgER has neither continuous actions nor an A2C level): the BC terms in place of the margin, the CE on
the A2C controller, and λ_BC = 1.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase

from hrlfd.data.forger import DEMO_KEY
from hrlfd.losses.controller import ControllerA2CLoss
from hrlfd.losses.controller_td3 import ControllerTD3Loss
from hrlfd.losses.lfd_hrl import LfDHRLManagerLoss

#: The importance weights TorchRL's prioritized buffers write into a sample.
PRIORITY_WEIGHT_KEY = "priority_weight"


def demo_rows_mse(
    prediction: torch.Tensor, target: torch.Tensor, is_demo: torch.Tensor | None
) -> torch.Tensor:
    """Mean over the demo rows of ‖prediction − target‖² (0, with a gradient path, when there is none)."""
    if is_demo is None:
        return prediction.sum() * 0
    mask = is_demo.reshape(-1).to(prediction.dtype)
    per_row = (prediction - target.to(prediction.dtype)).pow(2).sum(-1).reshape(-1)
    return (per_row * mask).sum() / mask.sum().clamp_min(1.0)


def _check_bc(bc: float) -> float:
    if bc < 0:
        raise ValueError(f"the behaviour-cloning weight must be ≥ 0, got {bc}")
    return float(bc)


class ForgERManagerLoss(LfDHRLManagerLoss):
    """The manager's loss (its hinges, and LfD-HRL's shaping when λ_h > 0, unchanged) on ForgER's mixed batches:
    the critic's TD loss weighted by w (``td_error`` back for the priorities), and λ_BC·L^h_BC on the demo rows
    of the actor's step.

    Args:
        bc: λ_BC ≥ 0; manager_kwargs: as :class:`~hrlfd.losses.lfd_hrl.LfDHRLManagerLoss`.
    """

    out_keys = [*LfDHRLManagerLoss.out_keys, "loss_bc"]
    weight_key = PRIORITY_WEIGHT_KEY

    def __init__(self, *args, bc: float = 1.0, **manager_kwargs) -> None:
        super().__init__(*args, **manager_kwargs)
        self.bc = _check_bc(bc)

    def actor_objective(self, tensordict, x, a, q_weight: float = 1.0):
        loss, meta = super().actor_objective(tensordict, x, a, q_weight)
        bc = demo_rows_mse(a, tensordict.get(self.tensor_keys.action), tensordict.get(DEMO_KEY, None))
        meta["loss_bc"] = (self.bc * bc).detach()
        return loss + self.bc * bc, meta


class ForgERControllerTD3Loss(ControllerTD3Loss):
    """The continuous controller's loss (its shaping unchanged) on ForgER's mixed batches: the TD loss weighted
    by w, and λ_BC·L^l_BC on the demo rows of the actor's step.

    Args:
        bc: λ_BC ≥ 0; controller_kwargs: as :class:`~hrlfd.losses.controller_td3.ControllerTD3Loss`.
    """

    out_keys = [*ControllerTD3Loss.out_keys, "loss_bc"]
    weight_key = PRIORITY_WEIGHT_KEY

    def __init__(self, *args, bc: float = 1.0, **controller_kwargs) -> None:
        super().__init__(*args, **controller_kwargs)
        self.bc = _check_bc(bc)

    def actor_objective(self, tensordict, x, a):
        loss, meta = super().actor_objective(tensordict, x, a)
        bc = demo_rows_mse(a, tensordict.get(self.tensor_keys.action), tensordict.get(DEMO_KEY, None))
        meta["loss_bc"] = (self.bc * bc).detach()
        return loss + self.bc * bc, meta


class ForgERControllerA2CLoss(ControllerA2CLoss):
    """The Maze's A2C controller (its shaping unchanged) with ``loss_bc`` = λ_BC(1 − p)·L^l_CE over the demo's
    (s, g, a) rows; :attr:`demo_weight` (1 − p) is set by the recipe as the demo's share decays.

    Args:
        demo_states, demo_subgoals, demo_actions: the demo's rows (T, S), (T, G), (T,) int64.
        bc: λ_BC ≥ 0; a2c_kwargs: as :class:`~hrlfd.losses.controller.ControllerA2CLoss`.
    """

    def __init__(
        self,
        *args,
        demo_states: torch.Tensor,
        demo_subgoals: torch.Tensor,
        demo_actions: torch.Tensor,
        bc: float = 1.0,
        **a2c_kwargs,
    ) -> None:
        super().__init__(*args, **a2c_kwargs)
        self.bc, self.demo_weight = _check_bc(bc), 1.0
        self.register_buffer("demo_states", demo_states.float())
        self.register_buffer("demo_subgoals", demo_subgoals.float())
        self.register_buffer("demo_actions", demo_actions.long())

    def imitation_loss(self) -> torch.Tensor:
        """λ_BC·mean −log π_l(a^D | s^D, g^D) over the demo (differentiable in the actor's parameters)."""
        td = self._bare(self.demo_states, self.demo_subgoals)
        with self.actor_network_params.to_module(self.actor_network):
            dist = self.actor_network.get_dist(td)
        return -self.bc * dist.log_prob(self.demo_actions).mean()

    def forward(self, tensordict: TensorDictBase) -> TensorDict:
        out = super().forward(tensordict)
        weight = self.demo_weight
        out.set("loss_bc", weight * self.imitation_loss() if weight > 0 else out["loss_objective"] * 0)
        return out


__all__ = [
    "PRIORITY_WEIGHT_KEY",
    "ForgERControllerA2CLoss",
    "ForgERControllerTD3Loss",
    "ForgERManagerLoss",
    "demo_rows_mse",
]
