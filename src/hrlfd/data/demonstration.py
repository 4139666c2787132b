"""The in-memory demonstration type and the one error every demo problem is reported as.

A demonstration is the HRLfD-RbRS paper's (Gao et al., Neural Processing Letters 56:184, 2024) single
(suboptimal) trajectory ``D = {⟨s_t, g_t, a_t⟩}``: the state before each action, the subgoal actually used at that
step and the action taken (optional), and optionally the env reward r_t that action earned (what methods learning
from the demo's own transitions, such as ForgER, need).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import torch
from tensordict import TensorDict

from hrlfd.errors import DemoError

SUBGOAL_KINDS = ("absolute", "relative")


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
        rewards: (T,) float32 or None: r_t, the env reward received for taking a_t in s_t (the reward of the
            transition s_t → s_{t+1}, as the env returned it; its sum is the episode return). None when the maker
            did not record them; :meth:`env_rewards` recomputes them where the env allows.
    """

    states: torch.Tensor
    subgoals: torch.Tensor
    actions: torch.Tensor | None
    env_id: str
    subgoal_kind: str = "absolute"
    metadata: dict[str, Any] = field(default_factory=dict)
    rewards: torch.Tensor | None = None

    def __len__(self) -> int:
        """Number of steps T."""
        return int(self.states.shape[0])

    def absolute_subgoals(self) -> torch.Tensor:
        """(T, G) subgoal targets in φ-space: φ(s_t) + g_t for relative subgoals (φ(s) = s[:, :G]), else g_t."""
        if self.subgoal_kind == "relative":
            return self.states[:, : self.subgoals.shape[-1]] + self.subgoals
        return self.subgoals

    def env_rewards(self, needed_by: str, source: str | None = None) -> torch.Tensor:
        """(T,) float32 per-step env rewards r_t (the reward for a_t at s_t): the recorded ones, else recomputed
        from the states where the env's reward is a function of them (the Maze:
        :func:`~hrlfd.data.demo_maze.maze_step_rewards`).

        Args:
            needed_by: the method that asks (named in the error), e.g. ``"ForgER"``.
            source: how to name the demo in the error (e.g. its file); default: its env id and maker.

        Raises:
            DemoError: one line naming the demo and ``needed_by`` when the demo holds no rewards and they cannot
                be recomputed.
        """
        if self.rewards is not None:
            return self.rewards
        from hrlfd.data.demo_maze import recompute_step_rewards  # demo_maze imports this module

        rewards = recompute_step_rewards(self)
        if rewards is None:
            name = source or f"{self.env_id} ({self.metadata.get('source', 'unknown maker')})"
            raise _err(
                name,
                f"{needed_by} needs the per-step env rewards, which this demo does not hold; "
                "re-make it with hrlfd demo make / hrlfd demo extract",
            )
        return rewards

    def to_tensordict(self) -> TensorDict:
        """The demo as a TensorDict of batch [T] with keys ``observation``, ``subgoal``, ``action`` and (if the
        demo holds rewards) ``("next", "reward")`` of shape (T, 1), TorchRL's place for r_t."""
        data: dict[str, Any] = {"observation": self.states, "subgoal": self.subgoals}
        if self.actions is not None:
            data["action"] = self.actions
        if self.rewards is not None:
            data["next"] = {"reward": self.rewards.unsqueeze(-1)}
        return TensorDict(data, batch_size=[len(self)])
