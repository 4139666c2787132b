"""The discrete two-level agent's config (the Maze recipe's schema): its keys, their documents and ranges.

Apart from :mod:`hrlfd.agents.discrete` (the networks) so that reading and checking a config imports no torch: a
bad ``hrlfd train maze …`` line is answered before any network library loads.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

from hrlfd.config import DEVICES, AgentConfig, knob, require, validate_common
from hrlfd.registry import RECIPE_CONFIGS
from hrlfd.run.logging import LOGGERS

_ = "???"

#: ``reach_lead`` where the config leaves it null, per ``algo``: the lead picked for that variant on the tuning
#: seeds 0–4 (``rbrs_forger``: 5, ``docs/results/maze_screen/lead5_table_300k.md``) under ``reach_demo=ahead``, the
#: only window a lead shifts; 0 for every other variant, whose reading was picked without a lead.
REACH_LEAD_BY_ALGO: dict[str, int] = {"rbrs_forger": 5}


@dataclass
class DiscreteConfig(AgentConfig):
    """The Maze agent's keys: the shared sections (:mod:`hrlfd.config`) and the discrete family's own, with the
    values of ``recipes/configs/maze.yaml``."""

    CONFIG_FILE: ClassVar[Path] = RECIPE_CONFIGS / "maze.yaml"

    ctrl_layout: str = knob(
        _, "episode: one A2C update per env's episode (HRAC) | batch", choices=("episode", "batch")
    )
    man_actor_schedule: str = knob(
        _, "hrac: actor steps every iteration, −Q every man_actor_delay-th | td3", choices=("hrac", "td3")
    )
    man_actor_delay: int = knob(_, "TD3's policy delay", "at_least_one")
    man_candidates: int = knob(_, "noisy subgoal candidates ψ filters when exploring (HRAC)", "non_negative")
    man_timeout_terminal: bool = knob(_, "the time-out ends the manager's TD target (HRAC)")
    man_updates_per_transition: float = knob(_, "manager iterations per stored segment", "non_negative")
    correction_refresh: int = knob(
        _, "controller updates between rebuilds of the correction's log π table", "at_least_one"
    )
    warmup_transitions: int = knob(
        _, "uniform subgoals, no training, until the HL buffer holds this many", "non_negative"
    )
    reach_form: str = knob(
        _, "actor: η₁H on the actor's proposal | reward: subtracted from r^h", choices=("actor", "reward")
    )
    reach_demo: str = knob(
        _,
        "demo states d runs over: all | time (|j − t| ≤ W) | ahead (j* … j* + W)",
        choices=("all", "time", "ahead"),
    )
    reach_window: int = knob(_, "W, in demo steps", "non_negative")
    reach_lead: int | None = knob(
        _,
        "ahead: the window starts L demo steps past the nearest one (ours; 0: at it; null: the algo's)",
        "non_negative",
    )
    reach_distance: str = knob(_, "d: psi, ψ's estimate | bfs, exact on the grid", choices=("psi", "bfs"))
    reach_until_frames: int = knob(
        _, "> 0: η₁ drops to 0 from this frame on (ours; 0: throughout, the paper)", "non_negative"
    )
    reach_walls_unreachable: bool = knob(
        _, "bfs: a wall subgoal is farther than any cell (else: as its neighbours)"
    )
    demo_append_goal: bool = knob(_, "an incomplete demo gets the goal appended to its states (paper §5.1)")
    reach_goal_radius: str = knob(
        _,
        "the appended goal's radius: m | half_gap (ours: max(m, half the BFS steps from the demo's end to G))",
        choices=("m", "half_gap"),
    )
    ctrl_lr: float = knob(_, "controller's learning rate", "positive")
    ctrl_gamma: float = knob(_, "controller's discount", "unit_interval")
    ctrl_entropy: float = knob(_, "entropy bonus", "non_negative")
    ctrl_updates_per_batch: int = knob(
        _, "A2C updates per batch (per env row with ctrl_layout=episode)", "at_least_one"
    )
    ctrl_gae_lambda: float = knob(
        _, "1: Monte-Carlo segment returns (HRAC); < 1: GAE inside segments", "unit_interval"
    )
    ctrl_nstep: int = knob(_, "> 0: n-step targets inside segments instead of GAE", "non_negative")
    ctrl_max_grad_norm: float = knob(
        _, "> 0: the A2C step's gradient norm is clipped to it (ours; 0: HRAC, unclipped)", "non_negative"
    )
    adj_init_frames: int = knob(_, "exploration frames ψ is pre-trained on", "non_negative")
    adj_init_epochs: int = knob(_, "epochs of ψ's pre-training", "non_negative")
    scaled_inputs: bool = knob(_, "networks see coordinates / (grid size / 2) (HRAC: raw)")
    ctrl_goal_offset: bool = knob(_, "the controller sees g − s instead of g (HRAC: g)")
    eval_every_episodes: int = knob(
        _, "> 0: evaluate every that many training episodes (HRAC: 50)", "non_negative"
    )

    @property
    def frames_per_batch(self) -> int:
        """num_envs · max_steps (``ctrl_layout=episode``) or num_envs · rollout_len (``batch``)."""
        return self.num_envs * (self.max_steps if self.ctrl_layout == "episode" else self.rollout_len)

    def validate(self) -> None:
        if self.reach_lead is None:
            self.reach_lead = REACH_LEAD_BY_ALGO.get(self.algo, 0) if self.reach_demo == "ahead" else 0
        validate_common(self, LOGGERS, DEVICES)
        require(self.man_noise is not None, "man_noise must be set")
        require(self.warmup_transitions <= self.man_buffer, "warmup_transitions cannot exceed man_buffer")
        require(
            self.reach_lead == 0 or self.reach_demo == "ahead",
            f"reach_lead={self.reach_lead} needs reach_demo=ahead (it shifts that window)",
        )
        require(
            self.reach_goal_radius == "m" or self.reach_distance == "bfs",
            "reach_goal_radius=half_gap needs reach_distance=bfs (the gap in exact steps)",
        )
