r"""The controller's view of the state: blind to the goal-space coordinates (HRAC's ``no_xy``).

With relative subgoals HRAC multiplies the first two state dims (x, y) by 0 before every controller actor and
critic call (``Controller.clean_obs`` in HRAC's code): the controller sees :math:`[\bar s, g]` with
:math:`\bar s = (0, 0, s_{[2:]})`, so that what it learns depends on the displacement g only, not on where the ant
stands. :class:`MaskedObservation` wraps a network so that the masking cannot be forgotten by any caller
(collector, TD3 targets, off-policy correction).
"""

from __future__ import annotations

import torch
from torch import nn


def mask_goal_dims(observation: torch.Tensor, n_masked: int = 2) -> torch.Tensor:
    r""":math:`\bar s = (0, \dots, 0, s_{[n:]})`: the first ``n_masked`` entries zeroed (a new tensor)."""
    keep = torch.ones(observation.shape[-1], dtype=observation.dtype, device=observation.device)
    keep[:n_masked] = 0
    return observation * keep


class MaskedObservation(nn.Module):
    r"""``net(s̄, *rest)`` with :math:`\bar s` = :func:`mask_goal_dims` of the first input.

    Args:
        net: the wrapped network (e.g. the controller's actor or one of its critics).
        n_masked: how many leading state dims to zero (2: x, y).
    """

    def __init__(self, net: nn.Module, n_masked: int = 2) -> None:
        super().__init__()
        if n_masked < 0:
            raise ValueError(f"n_masked must be ≥ 0, got {n_masked}")
        self.net, self.n_masked = net, n_masked

    def forward(self, observation: torch.Tensor, *rest: torch.Tensor) -> torch.Tensor:
        return self.net(mask_goal_dims(observation, self.n_masked), *rest)
