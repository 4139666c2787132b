"""The in-memory demonstration type and the one error every demo problem is reported as.

A demonstration is the HRLfD-RbRS paper's (Gao et al., Neural Processing Letters 56:184, 2024) single
(suboptimal) trajectory ``D = {⟨s_t, g_t, a_t⟩}``: the state before each action, the subgoal actually used at that
step and the action taken (optional).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import torch
from tensordict import TensorDict

SUBGOAL_KINDS = ("absolute", "relative")


class DemoError(ValueError):
    """A demonstration that cannot be used; the message is one line naming the demo and the problem."""


def _err(source: str, problem: str) -> DemoError:
    """A DemoError ``demo '<source>': <problem>`` squeezed onto one line."""
    return DemoError(" ".join(f"demo '{source}': {problem}".split()))


@dataclass
class Demonstration:
    """One demonstration ``D = {⟨s_t, g_t, a_t⟩}_{t<T}``.

    Attributes:
        states: (T, S) float32, the state s_t before each action (Maze: (row, col)).
        subgoals: (T, G) float32, the subgoal g_t actually used at step t.
        actions: (T,) int64 (discrete) or (T, A) float32 (continuous) actions a_t; None for a state/subgoal demo.
        env_id: id of the task the demo was recorded in (e.g. ``"hrlfd/Maze-v0"``).
        subgoal_kind: ``"absolute"`` (g is a target φ-point) or ``"relative"`` (target is φ(s) + g).
        metadata: plain-Python facts about the demo (quality, return, steps, reached_goal, source, ...).
    """

    states: torch.Tensor
    subgoals: torch.Tensor
    actions: torch.Tensor | None
    env_id: str
    subgoal_kind: str = "absolute"
    metadata: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        """Number of steps T."""
        return int(self.states.shape[0])

    def absolute_subgoals(self) -> torch.Tensor:
        """(T, G) subgoal targets in φ-space: φ(s_t) + g_t for relative subgoals (φ(s) = s[:, :G]), else g_t."""
        if self.subgoal_kind == "relative":
            return self.states[:, : self.subgoals.shape[-1]] + self.subgoals
        return self.subgoals

    def to_tensordict(self) -> TensorDict:
        """The demo as a TensorDict of batch [T] with keys ``observation``, ``subgoal`` and ``action``."""
        data: dict[str, torch.Tensor] = {"observation": self.states, "subgoal": self.subgoals}
        if self.actions is not None:
            data["action"] = self.actions
        return TensorDict(data, batch_size=[len(self)])
