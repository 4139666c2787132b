"""Evaluation: N episodes at once on a separately seeded batched env, HRAC's protocol.

The manager is noise-free; the controller keeps its own protocol (sampled actions for the discrete Maze); the env
keeps its 25 % random actions. Only each env's first episode counts.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDictBase
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type


@dataclass
class EvalResult:
    reward: float  # mean episode return
    success: float  # fraction of episodes that reached the goal (terminated)
    steps: float  # mean episode length
    success_steps: float  # mean length of the successful episodes (nan if none)
    paths: torch.Tensor  # [N, T, d] goal-space positions (s_0 … s_{T−1})
    mask: torch.Tensor  # [N, T] valid steps of the first episode


@torch.no_grad()
def rollout_episodes(
    env: EnvBase, policy, max_steps: int, exploration: ExplorationType = ExplorationType.RANDOM
) -> TensorDictBase:
    """``max_steps`` steps of ``policy`` on the batched ``env``, on the CPU: a TensorDict [N, T]."""
    with set_exploration_type(exploration):
        td = env.rollout(max_steps, policy, break_when_any_done=False, auto_cast_to_device=True)
    return td.to("cpu")


def first_episode_mask(td: TensorDictBase) -> torch.Tensor:
    """[N, T] mask of each sub-env's first episode: the steps up to and including its first done."""
    done = td["next", "done"].squeeze(-1).int()
    return (torch.cumsum(done, -1) - done) == 0


@torch.no_grad()
def evaluate(
    env: EnvBase,
    policy,
    max_steps: int,
    *,
    goal_dim: int = 2,
    exploration: ExplorationType = ExplorationType.RANDOM,
) -> EvalResult:
    """Roll ``policy`` for ``max_steps`` on the batched ``env`` (one episode per sub-env)."""
    td = rollout_episodes(env, policy, max_steps, exploration)
    mask = first_episode_mask(td)
    reward = (td["next", "reward"].squeeze(-1) * mask).sum(-1)
    success = (td["next", "terminated"].squeeze(-1) & mask).any(-1)
    steps = mask.sum(-1).float()
    succ_steps = steps[success].mean().item() if success.any() else float("nan")
    return EvalResult(
        reward=reward.mean().item(),
        success=success.float().mean().item(),
        steps=steps.mean().item(),
        success_steps=succ_steps,
        paths=td["observation"][..., :goal_dim].float(),
        mask=mask,
    )
