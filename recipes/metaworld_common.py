"""The continuous two-level agent of :mod:`hrlfd.recipes.ant_common` on Meta-World door-open / drawer-open.

``recipes/door_open.py`` and ``recipes/drawer_open.py`` are this module with their task. What changes from the Ant
recipes (everything else — TD3 on both levels, HIRO's off-policy correction, the adjacency and reachability hinges,
the similarity shaping in the controller's TD target, the resumable :class:`~hrlfd.recipes.ant_common.AntTrainer` —
is the Ant agent as it is):

* goal space: the hand position φ(s) = s[0:3] (metres); relative subgoals g ∈ [−σ, σ]³ every k = 5 steps, with
  σ = min(k · 1 cm, ½ · the workspace's smallest extent) = 5 cm — Meta-World moves the mocap target by at most
  ``action_scale`` = 1 cm per axis and step, so σ is what k steps can reach, and it fits the workspace
  (:data:`hrlfd.envs.metaworld_env.HAND_WORKSPACE`);
* the manager sees the full 39-d observation (the task goal is observable in MT1, obs[36:39]); the controller sees
  (s, g) with nothing masked; its actions are Meta-World's 4 in [−1, 1]; the subgoal enters the controller and the
  manager's critics as g/σ (``subgoal_input_norm``): in metres it would be ~0.01 beside a state of order 0.1–1, and
  with it raw, a 140k-frame drawer run's controller ended its segments 1.2 cm from 1.3 cm targets (it barely moved);
* the controller's critics have LayerNorm hidden layers (``ctrl_critic_layer_norm``): with HRAC's plain MLPs
  they diverged in every Meta-World run — Q ≈ −1.4·10⁶ on a 236k-frame drawer run's own rollouts, whose
  discounted intrinsic return is ≈ −60 (the reward is ≥ −34 per step, γ_l = 0.95) — and the controller's
  actor chased that surface into the workspace corner. Re-fitting fresh critics to that run's saved buffer
  (``benchmarks/controller_critic_check.py``) reproduces the drift without and stops it with LayerNorm;
* intrinsic reward −100 · ‖φ(s) + g − φ(s')‖ (centimetres), manager reward 0.1 · Σ r_env over the segment;
* the adjacency graph on 2 cm hand cells (ψ reads φ / 2 cm), each ψ epoch on a fresh sample of 131 072 cell pairs
  (``adj_max_pairs``; the visited 3-D cells soon fill HRAC's 1500-cell capacity, and all 1.1M pairs would take
  ≈ 8 min per round); the similarity kernels in metres and action units;
* ψ's first round at 10k frames (``adj_first_frames``, standard protocol), then every 50k: with HRAC's schedule the
  hinges act through an untrained ψ (≈ 0) until 50k and then switch on at once; in the first seed-0 runs the eval
  return halved at that switch on both tasks and did not come back by 270k;
* the reachability radius m = k + the object's range in hand steps (:func:`reach_radius`: drawer 25, door 15), so
  that the single demo's region G_R contains the object of every held-out variation (with m = 10 the drawer's
  handle lay up to 17 cm from the demo's in evaluation rollouts, outside the region);
* the manager explores with N(0, (0.6 σ)²) = 3 cm (``man_noise``), six times HRAC's 0.1 σ: with 0.5 cm a seed-0
  drawer run held the handle for 185k frames and never opened it, while its controller opened 19 of 20 held-out
  variations when given the scripted expert's hand targets as subgoals; its manager's critic was flat over every
  ±5 cm subgoal at the handle, having seen a pull of more than 2 cm in at most 0.7 % of its segments
  (``benchmarks/metaworld_oracle_manager.py --buffer``). From scratch with 3 cm, seed 0 opened 86 % of held-out
  drawer variations at 100k and 84 % of the door's at 210k (``docs/results/``). The target-smoothing noises keep
  HRAC's 0.02 σ and 0.05 σ;
* time-outs are not terminal (``time_limit_terminal`` false): Meta-World's observation has no clock, so a state at
  step 500 looks like any other and HRAC's Q3 convention would bias its value;
* success from the env's ``("next", "success")``: the evaluation env stops an episode at its first success, so
  ``eval_success`` is the success rate over ``eval_episodes`` = 50 held-out variations (``seed + 1000 + i``).

Two protocols (``protocol=``):

* ``paper`` (default): 500 training episodes of 25 steps (12 500 frames), evaluation episodes of 50 steps;
* ``standard``: Meta-World's 500-step episodes for training and evaluation (1 M frames by default).

Keys left as None take the protocol's value (:data:`PROTOCOLS`); explicit values win.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hrlfd.config import require
from hrlfd.envs.metaworld_env import ACTION_DIM, HAND_WORKSPACE, OBJECT_RANGE, OBS_DIM
from hrlfd.recipes.ant_common import AntConfig, AntTask

#: Meta-World's ``action_scale``: the largest mocap move per axis and step (metres).
HAND_STEP = 0.01
#: The defaults each protocol gives to the keys left as None.
PROTOCOLS: dict[str, dict[str, int]] = {
    "paper": {
        "max_steps": 25,
        "eval_max_steps": 50,
        "frames": 12_500,
        "eval_every": 500,
        "learning_starts": 250,
        "adj_retrain_frames": 2_500,
        "adj_first_frames": 0,  # the 2 500-frame rounds are early already
        "ctrl_buffer": 12_500,  # every frame of the run
        "man_buffer": 2_500,
    },
    "standard": {
        "max_steps": 500,
        "eval_max_steps": 500,
        "frames": 1_000_000,
        "eval_every": 10_000,
        "learning_starts": 2_500,
        "adj_retrain_frames": 50_000,
        "adj_first_frames": 10_000,
        "ctrl_buffer": 200_000,
        "man_buffer": 200_000,
    },
}


@dataclass(frozen=True)
class MetaWorldTask(AntTask):
    """A Meta-World MT1 task for the continuous agent: hand xyz goals, 4 actions in ±1, success from the env."""

    @property
    def has_success(self) -> bool:
        return True

    def register_validators(self) -> None:
        from hrlfd.data.metaworld_demos import register_metaworld_validators

        register_metaworld_validators()

    def video_frames(self, env, cfg: AntConfig):
        """A :class:`hrlfd.video.MujocoFrames` on the one sub-env of ``env`` (Meta-World's cameras are upside
        down, hence the flip)."""
        from hrlfd.video import MujocoFrames

        base = env.base_env.envs[0].unwrapped
        return MujocoFrames(base.model, base.data, camera=cfg.video_camera, flip=True)

    def base_env(self, cfg: AntConfig, batch: int, seed: int, evaluate: bool = False):
        from hrlfd.envs.metaworld_batch import MetaWorldBatchEnv

        return MetaWorldBatchEnv(
            self.name,
            batch,
            seed=seed,
            max_episode_steps=cfg.eval_steps if evaluate else cfg.max_steps,
            terminate_on_success=evaluate,
        )


def reach_radius(task: str, k: int) -> int:
    """The reachability radius m (steps) that keeps every task variation's object inside the demo's region G_R.

    The hand moves ≤ ``HAND_STEP`` per axis and step, so d_st between two hand positions is at least their
    Chebyshev distance over ``HAND_STEP``. One demo shows one variation; another variation's object can lie the
    widest side of :data:`~hrlfd.envs.metaworld_env.OBJECT_RANGE` away. m = k + ⌈that side / HAND_STEP⌉ keeps
    it within m steps of the demo's states, with one segment to spare: drawer 5 + 20 = 25, door 5 + 10 = 15.
    Unknown tasks get the widest range of the two.
    """
    ranges = [OBJECT_RANGE[task]] if task in OBJECT_RANGE else list(OBJECT_RANGE.values())
    side = max(h - lo for low, high in ranges for lo, h in zip(low, high))
    return k + math.ceil(round(side / HAND_STEP, 6))


def _task(name: str) -> MetaWorldTask:
    from hrlfd.data.metaworld_demos import METAWORLD_DEMO_ENV_IDS

    return MetaWorldTask(
        name,
        METAWORLD_DEMO_ENV_IDS[name],
        OBS_DIM,
        has_goal=False,  # the goal is inside the observation: the manager reads "observation" only
        goal_dim=3,
        action_dim=ACTION_DIM,
        action_limit=1.0,
        n_masked=0,
        cell_size=0.02,
        eval_seed_offset=1000,
    )


TASKS: dict[str, MetaWorldTask] = {name: _task(name) for name in ("door_open", "drawer_open")}


@dataclass
class MetaWorldConfig(AntConfig):
    """The Ant recipes' knobs (:class:`~hrlfd.recipes.ant_common.AntConfig`) with Meta-World's defaults.

    None: from ``protocol`` (:data:`PROTOCOLS`), or — ``subgoal_scale`` and the manager's noises — from k and the
    workspace (module doc; exploration 0.6 σ, six times HRAC's ratio; target smoothing HRAC's 0.02 σ, clipped at 0.05 σ).
    """

    recipe: str = "door_open"
    protocol: str = "paper"  # paper | standard
    frames: int | None = None
    max_steps: int | None = None
    eval_max_steps: int | None = None
    eval_every: int | None = None
    learning_starts: int | None = None
    adj_retrain_frames: int | None = None
    adj_first_frames: int | None = None
    ctrl_buffer: int | None = None
    man_buffer: int | None = None
    eval_episodes: int = 50
    num_envs: int = 1
    rollout_len: int = 25
    k: int = 5
    m: float | None = None  # None: k + the task's object range in hand steps (module doc)
    time_limit_terminal: bool = False  # the observation has no clock: a time-out is not a terminal state
    subgoal_scale: float | None = None
    man_noise: float | None = None
    man_policy_noise: float | None = None
    man_noise_clip: float | None = None
    man_updates_per_frame: float = 0.2  # one manager update per k-step segment, as HRAC
    man_rew_scale: float = 0.1
    ctrl_noise: float = 0.1
    ctrl_policy_noise: float = 0.2
    ctrl_noise_clip: float = 0.5
    ctrl_rew_scale: float = 100.0  # the intrinsic distance in centimetres
    sim_sigma_s: float = 0.05  # metres, on the hand position
    sim_sigma_g: float = 0.02  # metres, on the relative subgoal
    sim_sigma_a: float = 0.5  # on the ±1 actions
    checkpoint_every: int = 5_000
    # ψ on 2 cm cells of a 3-D workspace fills HRAC's 1500-cell capacity (1.1M pairs): sample pairs per epoch
    adj_max_pairs: int | None = 131_072
    # subgoals of ≤ 5 cm in metres are ~0.01 beside the state: the controller and the manager's critics read g/σ
    subgoal_input_norm: bool = True
    # without it the controller's TD3 critic diverges on Meta-World (module doc)
    ctrl_critic_layer_norm: bool = True
    # videos: one evaluation episode per evaluation, rendered offscreen (MUJOCO_GL=egl), GIF + W&B
    video: bool = False
    video_camera: str = "corner"  # a Meta-World camera: corner, corner2, corner3, topview, behindGripper, …

    def known_tasks(self) -> dict[str, AntTask]:
        return TASKS

    @property
    def eval_steps(self) -> int:
        return self.eval_max_steps

    def validate(self) -> None:
        require(
            self.protocol in PROTOCOLS,
            f"unknown protocol {self.protocol!r}; expected one of {', '.join(PROTOCOLS)}",
        )
        for key, value in PROTOCOLS[self.protocol].items():
            if getattr(self, key) is None:
                setattr(self, key, value)
        require(
            1 <= self.max_steps <= 500 and 1 <= self.eval_max_steps <= 500,
            f"max_steps and eval_max_steps must lie in 1..500 (Meta-World's horizon), "
            f"got {self.max_steps} and {self.eval_max_steps}",
        )
        require(self.k >= 1, f"k must be ≥ 1, got {self.k}")
        if self.m is None:
            self.m = float(reach_radius(self.recipe, self.k))
        if self.subgoal_scale is None:
            low, high = HAND_WORKSPACE.get(self.recipe, HAND_WORKSPACE["door_open"])
            half = min(h - lo for lo, h in zip(low, high)) / 2
            self.subgoal_scale = round(min(self.k * HAND_STEP, half), 6)
        for key, ratio in (("man_noise", 0.6), ("man_policy_noise", 0.02), ("man_noise_clip", 0.05)):
            if getattr(self, key) is None and self.subgoal_scale is not None:
                setattr(self, key, ratio * self.subgoal_scale)
        super().validate()
        if self.video:
            from hrlfd.video import check_rendering

            check_rendering()
