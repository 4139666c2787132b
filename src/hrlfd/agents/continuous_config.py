"""The continuous two-level agent's config (the Ant and Meta-World recipes' schema): its keys, their documents and
ranges; a task derives the keys its file leaves null (:meth:`hrlfd.tasks.Task.resolve`).

Apart from :mod:`hrlfd.agents.continuous` (the networks) so that reading and checking a config imports no torch.
"""

from __future__ import annotations

from dataclasses import dataclass

from hrlfd.config import DEVICES, AgentConfig, knob, require, validate_common
from hrlfd.run.logging import LOGGERS
from hrlfd.tasks import TASK_NAMES, Task, get_task

_ = "???"


@dataclass
class ContinuousConfig(AgentConfig):
    """The continuous agent's keys: the shared sections (:mod:`hrlfd.config`) and the family's own. Keys a task's
    file leaves null are derived by its task (:meth:`hrlfd.tasks.Task.resolve`); ``algo`` fills η₂, η₁, λ."""

    protocol: str | None = knob(
        _,
        "Meta-World: paper (25-step episodes) | standard (500); picks the file; null on Ant",
        choices=("paper", "standard"),
    )
    nthread: int = knob(_, "MuJoCo batch threads (the caller's included)", "at_least_one")
    eval_max_steps: int | None = knob(_, "steps of an evaluation episode (null: max_steps)", "at_least_one")
    sim_sigma_a: float = knob(_, "σ_a, the similarity kernel's width on the actions", "positive")
    sim_use_actions: bool = knob(_, "false: Φ ignores actions (also when the demo has none)")
    subgoal_scale: float | None = knob(
        _, "σ: subgoals lie in [−σ, σ]^d (null: Meta-World's min(k · 1 cm, ½ workspace))", "positive"
    )
    man_weight_decay: float = knob(_, "weight decay of the manager's critics (HRAC)", "non_negative")
    waypoint_radius: float = knob(
        _, "ρ: a demo waypoint (A², UOF) counts as reached within this goal-space distance", "positive"
    )
    uof_aaes_sigma: float = knob(
        _, "AAES σ_max: Gaussian noise σ_max(1 − sr_o) of the action range (UOF: 0.05)", "non_negative"
    )
    uof_her_ratio: float = knob(
        _, "share of the controller's sampled rows relabelled by hindsight (UOF: 4 of 5)", "unit_interval"
    )
    man_policy_noise: float | None = knob(
        _, "TD3 target-smoothing noise of the manager (null: 0.02 σ)", "non_negative"
    )
    man_noise_clip: float | None = knob(_, "its clip (null: 0.05 σ)", "non_negative")
    man_rew_scale: float = knob(_, "manager reward: scale · Σ r_env over the segment", "non_negative")
    man_updates_per_frame: float = knob(
        _, "manager iterations per frame (1 / train_manager_freq)", "non_negative"
    )
    man_candidates: int = knob(
        _, "Gaussian candidates of the off-policy correction (+ stored g + Δ)", "non_negative"
    )
    correction_precision: str = knob(
        _,
        "the candidates' controller forward (bfloat16: for hardware with bfloat16 units; "
        "timings: docs/results/micro_benchmarks.md)",
        choices=("float32", "bfloat16"),
    )
    compile: bool = knob(
        _, "torch.compile both levels' TD3 losses (inductor; timings: docs/results/micro_benchmarks.md)"
    )
    cudagraphs: bool = knob(
        _, "on CUDA: compiled (implies compile) and replayed as CUDA graphs, mode reduce-overhead"
    )
    ctrl_lr_actor: float = knob(_, "controller actor's learning rate", "positive")
    ctrl_lr_critic: float = knob(_, "controller critics' learning rate", "positive")
    ctrl_weight_decay: float = knob(_, "weight decay of the controller's critics (HRAC)", "non_negative")
    ctrl_gamma: float = knob(_, "the controller's discount", "unit_interval")
    ctrl_tau: float = knob(_, "Polyak rate of the controller's target networks", "unit_interval")
    ctrl_batch: int = knob(_, "controller batch", "at_least_one")
    ctrl_buffer: int = knob(_, "low-level replay buffer capacity", "at_least_one")
    ctrl_noise: float = knob(_, "std of the controller's exploration noise", "non_negative")
    ctrl_policy_noise: float = knob(_, "TD3 target-smoothing noise of the controller", "non_negative")
    ctrl_noise_clip: float = knob(_, "its clip", "non_negative")
    ctrl_rew_scale: float = knob(_, "intrinsic reward −scale · ‖φ(s) + g − φ(s')‖", "non_negative")
    ctrl_updates_per_frame: float = knob(_, "controller iterations per frame", "non_negative")
    inner_dones: bool = knob(_, "the controller stops bootstrapping at each segment's end (HRAC's Gather)")
    time_limit_terminal: bool = knob(_, "the time-out is terminal in both buffers (HRAC's Q3)")
    learning_starts: int = knob(
        _, "frames before the first update (HRAC: after the first episode)", "non_negative"
    )
    adj_first_frames: int = knob(
        _, "> 0: an extra first ψ round once the run passes this frame (0: none, HRAC)", "non_negative"
    )
    adj_capacity: int = knob(_, "cells the adjacency graph holds (HRAC: 1500)", "at_least_one")
    adj_max_pairs: int | None = knob(_, "pairs per ψ epoch (null: all of them, HRAC)", "at_least_one")
    subgoal_input_norm: bool = knob(_, "networks read g/σ instead of g (false: raw, as HRAC)")
    ctrl_critic_layer_norm: bool = knob(_, "LayerNorm in the controller's critics (false: HRAC's plain MLPs)")
    video: bool = knob(_, "render one evaluation episode per evaluation (MUJOCO_GL=egl): a GIF + W&B")
    video_camera: str = knob(
        _,
        "its camera: track (Ant: follows the torso) | free (MuJoCo's) | a model camera (Meta-World: corner, …)",
    )

    @property
    def task(self) -> Task:
        return get_task(self.recipe)

    @property
    def eval_steps(self) -> int:
        """Length of an evaluation episode: ``eval_max_steps``, or the training horizon when null."""
        return self.max_steps if self.eval_max_steps is None else self.eval_max_steps

    def validate(self) -> None:
        require(
            self.recipe in TASK_NAMES,
            f"unknown recipe {self.recipe!r}; expected one of {', '.join(TASK_NAMES)}",
        )
        self.task.resolve(self)
        validate_common(self, LOGGERS, DEVICES)
        require(
            not self.cudagraphs or self.device != "cpu",
            "cudagraphs=true needs a CUDA device; device=cpu has none",
        )
        require(
            not (self.waypoint_sequenced or self.option_manager) or self.task.waypoint_final is not None,
            f"algo={self.algo}'s demo waypoints end at the task's goal; {self.recipe} has none",
        )
        if self.video:
            from hrlfd.rendering import check_rendering

            check_rendering()
