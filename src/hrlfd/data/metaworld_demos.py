r"""Demonstrations of Meta-World door-open / drawer-open from Meta-World's scripted expert, graded by noise and delays.

A demo of quality q is one successful but suboptimal episode of the *noisy expert* of level q: at every step the
expert's action :math:`a^E_t` is corrupted as

.. math::
    \tilde a_t = \begin{cases} \tilde a_{t-1} & \text{with probability } p_q \text{ (a delay: the previous command
    is held)}\\ \mathrm{clip}(a^E_t + \sigma_q\,\epsilon_t,\,-1,\,1),\ \epsilon_t\sim\mathcal N(0, I) &
    \text{otherwise}\end{cases}

with (σ_q, p_q) from :data:`TASK_QUALITY_LEVELS` (q = 5 is the clean expert). The quality is *measured*: before the demo
is recorded, the noisy expert runs ``eval_episodes`` episodes (500 steps, stopped at the first success) and the
metadata stores its success rate and mean steps to success; the demo is the first successful episode after those.

The demo holds ⟨s_t, g_t, a_t⟩ for t < T (T = the step of the first success): the 39-d states, the 4-d actions, and
relative hand subgoals in hindsight every k steps, :math:`g_t = \mathrm{hand}(s_{\min(kj+k, T)}) -
\mathrm{hand}(s_t)` for t in segment j (:func:`hrlfd.data.ant_demos.hindsight_subgoals` with ``goal_dim`` 3), i.e.
what each k-step segment actually reached, carried through the segment by h(s, g, s') = φ(s) + g − φ(s'); and
the env reward r_t of each step (Meta-World's reward for a_t at s_t), which sums to the recorded ``return``.

:func:`register_metaworld_validators` adds the two env ids to :data:`hrlfd.data.demo.ENV_VALIDATORS` (lazily, like
:mod:`hrlfd.data.ant_demos`). :func:`make_demo` is the CLI entry point (``hrlfd demo make door_open quality=Q``).
"""

from __future__ import annotations

import math

import numpy as np
import torch

from hrlfd.data.ant_demos import hindsight_subgoals
from hrlfd.data.demo import (
    ENV_VALIDATORS,
    DemoError,
    Demonstration,
    _err,
    _first_bad,
    check_continuous_layout,
)
from hrlfd.envs.metaworld_env import (
    ACTION_DIM,
    MAX_PATH_LENGTH,
    METAWORLD_TASKS,
    OBS_DIM,
    hand_workspace,
    make_metaworld_env,
    scripted_expert,
)
from hrlfd.envs.metaworld_facts import METAWORLD_DEMO_ENV_IDS as METAWORLD_DEMO_ENV_IDS

#: quality → (action-noise std σ_q, delay probability p_q) per task; 5 is Meta-World's scripted expert itself.
#: Level 1 is a suboptimal expert (≤ 70 % of 500-step episodes succeed, tested); door-open tolerates more noise than
#: drawer-open, hence its noisier level 1 (measured rates: docs/results/metaworld/demo_quality.md).
TASK_QUALITY_LEVELS: dict[str, dict[int, tuple[float, float]]] = {
    "door_open": {1: (1.2, 0.75), 2: (0.8, 0.6), 3: (0.5, 0.45), 4: (0.3, 0.3), 5: (0.0, 0.0)},
    "drawer_open": {1: (1.0, 0.7), 2: (0.8, 0.6), 3: (0.5, 0.45), 4: (0.3, 0.3), 5: (0.0, 0.0)},
}
QUALITY_LEVELS: tuple[int, ...] = (1, 2, 3, 4, 5)
_TASK_OF_ENV_ID = {v: k for k, v in METAWORLD_DEMO_ENV_IDS.items()}
#: Slack around the hand workspace for demo states (the hand lags the clipped mocap target by a few mm).
WORKSPACE_SLACK = 0.05


def _validate_metaworld(demo: Demonstration, source: str) -> None:
    """Meta-World checks: (T, 39) states with the hand in the workspace, relative 3-d subgoals, (T, 4) actions in ±1."""
    task = _TASK_OF_ENV_ID[demo.env_id]
    check_continuous_layout(
        demo,
        source,
        state_dim=OBS_DIM,
        goal_names="hand x, y, z",
        action_dim=ACTION_DIM,
        action_limit=1.0,
        action_tol=1e-6,
    )
    low, high = hand_workspace(task)
    hand = demo.states[:, :3]
    out = (hand < low - WORKSPACE_SLACK) | (hand > high + WORKSPACE_SLACK)
    if out.any():
        t = _first_bad(out)
        raise _err(source, f"hand position {tuple(hand[t].tolist())} at step {t} is outside the workspace")
    extent = high - low + WORKSPACE_SLACK
    too_far = demo.subgoals.abs() > extent
    if too_far.any():
        raise _err(source, f"subgoal at step {_first_bad(too_far)} is larger than the workspace")


def register_metaworld_validators() -> None:
    """Add the Meta-World checks to :data:`~hrlfd.data.demo.ENV_VALIDATORS` (idempotent; not at import time)."""
    for env_id in METAWORLD_DEMO_ENV_IDS.values():
        ENV_VALIDATORS.setdefault(env_id, _validate_metaworld)


class NoisyExpert:
    """Meta-World's scripted expert with Gaussian action noise σ and delays (hold the last action) of probability p.

    Call :meth:`reset` at every episode start; ``__call__(obs)`` takes one (39,) observation and returns (4,) float32.
    """

    def __init__(self, task: str, noise: float, delay: float, rng: np.random.Generator) -> None:
        self.expert = scripted_expert(task)
        self.noise, self.delay, self.rng = float(noise), float(delay), rng
        self.last: np.ndarray | None = None

    def reset(self) -> None:
        self.last = None

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        if self.last is not None and self.delay > 0 and self.rng.random() < self.delay:
            return self.last
        action = self.expert(obs)
        if self.noise > 0:
            action = action + self.noise * self.rng.standard_normal(ACTION_DIM).astype(np.float32)
        self.last = np.clip(action, -1.0, 1.0).astype(np.float32)
        return self.last


def _episode(
    env, policy: NoisyExpert, horizon: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, bool]:
    """One episode stopped at its first success: states (T+1, 39), actions (T, 4), env rewards (T,) float32,
    return (summed as the rewards come) and success."""
    obs, _ = env.reset()
    policy.reset()
    states, actions, rewards = [obs], [], []
    success, total = False, 0.0
    for _ in range(horizon):
        action = policy(obs)
        obs, reward, _, truncated, info = env.step(action)
        states.append(obs)
        actions.append(action)
        rewards.append(reward)
        total += reward
        if info["success"][0]:
            success = True
            break
        if truncated:
            break
    return np.stack(states), np.stack(actions), np.array(rewards, dtype=np.float32), total, success


def _measure(env, policy: NoisyExpert, episodes: int, horizon: int) -> tuple[float, float | None]:
    """The policy's success rate over ``episodes`` episodes and its mean steps to success (None if none)."""
    done = []
    for _ in range(episodes):
        _, actions, _, _, success = _episode(env, policy, horizon)
        if success:
            done.append(len(actions))
    return len(done) / episodes, float(np.mean(done)) if done else None


def make_metaworld_demo(
    task: str,
    quality: int,
    seed: int = 0,
    *,
    k: int = 5,
    eval_episodes: int = 10,
    max_tries: int = 20,
    horizon: int = MAX_PATH_LENGTH,
) -> Demonstration:
    """A demo of ``task`` by the noisy expert of level ``quality`` (1..5), its measured quality in the metadata.

    Args:
        task: ``"door_open"`` or ``"drawer_open"``.
        quality: 1..5, a key of :data:`TASK_QUALITY_LEVELS` (5: the clean expert).
        seed: seeds the env's variations (``make_metaworld_env(task, seed)``) and the noise.
        k: the subgoal period of the hindsight subgoals (the recipes' k).
        eval_episodes: episodes measured before the demo is recorded (success rate, steps to success).
        max_tries: episodes tried after those for a successful one; none → :class:`DemoError`.
        horizon: episode limit (Meta-World's 500).

    Metadata: task, quality, noise, delay, seed, k, measured ``success_rate`` and ``mean_success_steps`` (over the
    ``eval_episodes``; None when none succeeded), ``success_speed`` (:func:`success_speed`), ``steps``, the episode's
    ``return`` and source. ``rewards`` holds r_t, Meta-World's reward for a_t at s_t (what the recipes' env returns).
    """
    if quality not in QUALITY_LEVELS:
        raise DemoError(f"quality must be one of {sorted(QUALITY_LEVELS)}, got {quality}")
    if k < 1 or eval_episodes < 1 or max_tries < 1:
        raise DemoError("k, eval_episodes and max_tries must be ≥ 1")
    register_metaworld_validators()
    if task not in TASK_QUALITY_LEVELS:
        raise DemoError(f"unknown Meta-World task {task!r}; expected one of {', '.join(TASK_QUALITY_LEVELS)}")
    noise, delay = TASK_QUALITY_LEVELS[task][quality]
    env = make_metaworld_env(
        task, seed, max_episode_steps=horizon
    )._env  # the gymnasium chain: no TorchRL per step
    policy = NoisyExpert(task, noise, delay, np.random.default_rng(seed))
    rate, mean_steps = _measure(env, policy, eval_episodes, horizon)
    tries, success = 0, False
    while not success and tries < max_tries:
        states, actions, rewards, ret, success = _episode(env, policy, horizon)
        tries += 1
    if not success:
        raise DemoError(
            f"the quality-{quality} expert of {task} did not succeed in {max_tries} episodes "
            f"(measured success rate {rate:.2f}); try another seed or a higher quality"
        )
    env_id = METAWORLD_DEMO_ENV_IDS[task]
    s = torch.from_numpy(states).float()
    demo = Demonstration(
        states=s[:-1].contiguous(),
        subgoals=hindsight_subgoals(s, k, goal_dim=3).float().contiguous(),
        actions=torch.from_numpy(actions).float().contiguous(),
        rewards=torch.from_numpy(rewards),
        env_id=env_id,
        subgoal_kind="relative",
        metadata={
            "source": "scripted_expert",
            "task": task,
            "quality": int(quality),
            "noise": float(noise),
            "delay": float(delay),
            "seed": int(seed),
            "k": int(k),
            "eval_episodes": int(eval_episodes),
            "success_rate": float(rate),
            "mean_success_steps": mean_steps,
            "success_speed": success_speed(rate, mean_steps),
            "steps": len(actions),
            "return": float(ret),
            "episode": eval_episodes + tries - 1,
            "reached_goal": True,
        },
    )
    ENV_VALIDATORS[env_id](demo, f"{task} quality {quality}")
    return demo


def success_speed(rate: float, mean_steps: float | None) -> float:
    """The grading measure: success rate per step to success (0 when nothing succeeded); higher is better."""
    return 0.0 if not mean_steps or math.isnan(mean_steps) else rate / mean_steps


def make_demo(task: str, quality: int, seed: int = 0) -> Demonstration:
    """CLI entry point: ``hrlfd demo make door_open|drawer_open quality=Q [seed=S]``."""
    if task not in METAWORLD_TASKS:
        raise DemoError(f"unknown Meta-World task {task!r}; expected one of {', '.join(METAWORLD_TASKS)}")
    return make_metaworld_demo(task, int(quality), int(seed))
