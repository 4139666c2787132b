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


def visit_counts(paths: torch.Tensor, mask: torch.Tensor, shape: tuple[int, int]) -> torch.Tensor:
    """How often the masked steps of ``paths`` (N, T, 2) visited each grid cell, a ``shape`` float tensor."""
    counts = torch.zeros(shape)
    cells = paths[mask].round().long()
    return counts.index_put_((cells[:, 0], cells[:, 1]), torch.ones(len(cells)), accumulate=True)


# ---------------------------------------------------------------------------------------------- a run's checkpoint
def load_run_agent(recipe, run_dir, device="cpu"):
    """Rebuild the agent of a run from its latest checkpoint: ``recipe.Config`` from the saved config,
    ``recipe.make_agent``, then the policy's and ψ's weights (``hrlfd eval``, ``hrlfd demo extract``)."""
    import dataclasses
    from pathlib import Path

    from hrlfd.checkpoint import STATE_FILE, checkpoint_path, load_state
    from hrlfd.config import upgrade_saved_config
    from hrlfd.errors import HrlfdError

    path = checkpoint_path(Path(run_dir))
    if path is None:
        raise HrlfdError(f"'{run_dir}' has no checkpoint")
    state = load_state(path / STATE_FILE, map_location=device)
    saved = upgrade_saved_config(recipe.Config, state["config"], run_dir)
    fields = {f.name for f in dataclasses.fields(recipe.Config)}
    cfg = recipe.Config(**{k: v for k, v in saved.items() if k in fields})
    policy_state = state["modules"]["policy"]
    make_run_agent = getattr(recipe, "make_run_agent", None)  # a family whose policy depends on the run
    if make_run_agent is None:
        agent = recipe.make_agent(cfg, torch.device(device))
    else:
        agent = make_run_agent(cfg, policy_state, torch.device(device))
    agent.policy.load_state_dict(policy_state)
    agent.psi.load_state_dict(state["modules"]["adjacency_network"])
    return cfg, agent


def _run_eval_env(recipe, run_dir, episodes: int, seed: int | None):
    """A run's agent, config and evaluation env of ``episodes`` envs seeded ``seed`` (default: the run's own
    evaluation seed); torch is seeded the same, so one call gives the same episodes every time."""
    cfg, agent = load_run_agent(recipe, run_dir)
    env, seed = recipe.make_eval_env(cfg, episodes, seed)
    torch.manual_seed(seed)
    return cfg, agent, env


def evaluate_run(recipe, run_dir, episodes: int = 50, seed: int | None = None) -> dict[str, float]:
    """HRAC's evaluation of a run's checkpoint: mean return and steps, success rate where the task has one."""
    cfg, agent, env = _run_eval_env(recipe, run_dir, episodes, seed)
    info = recipe.rollout_info(cfg)
    res = evaluate(env, agent.eval_policy, recipe.eval_steps(cfg), goal_dim=info["goal_dim"])
    out = {"eval_reward": res.reward, "eval_steps": res.steps}
    if info["has_success"]:
        out.update(eval_success=res.success, eval_success_steps=res.success_steps)
    return out


def rollout_run(recipe, run_dir, episodes: int = 50, seed: int | None = None):
    """``episodes`` evaluation episodes of a run's checkpoint, whole, and what they are (``demo extract``)."""
    from hrlfd.data.extract import RolloutInfo

    cfg, agent, env = _run_eval_env(recipe, run_dir, episodes, seed)
    info = recipe.rollout_info(cfg)
    td = rollout_episodes(env, agent.eval_policy, recipe.eval_steps(cfg))
    return td, RolloutInfo(
        info["env_id"], info["subgoal_kind"], has_success=info["has_success"], source=str(run_dir)
    )
