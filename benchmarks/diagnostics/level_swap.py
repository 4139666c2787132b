"""Which level fails when a Maze run's evaluation falls: the manager (with ψ) of one checkpoint with the controller
of another, evaluated on the runs' own evaluation env and seed (``hrlfd eval``'s protocol, 50 episodes).

    python benchmarks/diagnostics/level_swap.py GOOD_RUN_DIR BAD_RUN_DIR [--episodes 50] [--seeds 3]

prints, for good/good, good manager + bad controller, bad manager + good controller and bad/bad, each as the mean
over ``--seeds`` evaluation seeds (the run's own first): eval reward and success; the share of the first episodes'
k-step segments in which the controller reached its subgoal (intrinsic reward 1 at some step: within 0.5 of it in
both coordinates); and the mean entropy (nats) of the controller's action distribution over those steps.
"""

from __future__ import annotations

import argparse

import torch

from hrlfd.evaluate import evaluate, first_episode_mask, load_run_agent, rollout_episodes
from hrlfd.registry import recipe_module

#: keys of the policy's state dict that belong to the manager's side (its actor, the exploration gate and ψ)
MANAGER = "module.0."


def mixed_state(manager_state: dict, controller_state: dict) -> dict:
    return {
        k: (manager_state[k] if k.startswith(MANAGER) else controller_state[k]) for k in manager_state.keys()
    }


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("good")
    p.add_argument("bad")
    p.add_argument("--episodes", type=int, default=50)
    p.add_argument("--seeds", type=int, default=3)
    args = p.parse_args()
    torch.set_num_threads(1)
    recipe = recipe_module("maze")
    cfg, good = load_run_agent(recipe, args.good)
    _, bad = load_run_agent(recipe, args.bad)
    states = {"good": good.policy.state_dict(), "bad": bad.policy.state_dict()}
    states = {n: {k: v.clone() for k, v in s.items()} for n, s in states.items()}
    agent = good
    for man, ctrl in (("good", "good"), ("good", "bad"), ("bad", "good"), ("bad", "bad")):
        agent.policy.load_state_dict(mixed_state(states[man], states[ctrl]))
        rewards, successes, reached, entropy = [], [], [], []
        for i in range(args.seeds):
            env, seed = recipe.make_eval_env(cfg, args.episodes, cfg.seed + 100 + 1000 * i)
            torch.manual_seed(seed)
            res = evaluate(env, agent.eval_policy, recipe.eval_steps(cfg))
            rewards.append(res.reward)
            successes.append(res.success)
            torch.manual_seed(seed)
            env, _ = recipe.make_eval_env(cfg, args.episodes, seed)
            td = rollout_episodes(env, agent.eval_policy, recipe.eval_steps(cfg))
            r, h = segment_reach_and_entropy(td, cfg.k)
            reached.append(r)
            entropy.append(h)
        mean = lambda xs: sum(xs) / len(xs)  # noqa: E731
        print(
            f"manager {man:4s} controller {ctrl:4s}: reward {mean(rewards):.2f} success {mean(successes):.2f} "
            f"subgoals reached {mean(reached):.2f} entropy {mean(entropy):.2f} "
            f"({', '.join(f'{r:.2f}' for r in rewards)})"
        )


def segment_reach_and_entropy(td, k: int) -> tuple[float, float]:
    """The share of the first episodes' k-step segments with an intrinsic reward of 1, and the controller's mean
    action entropy over their steps."""
    mask = first_episode_mask(td)  # [N, T]
    n, t = mask.shape
    hit = td["next", "intrinsic_reward"].squeeze(-1) > 0
    segments = -(-t // k)
    pad = segments * k - t
    hit = torch.nn.functional.pad(hit & mask, (0, pad)).view(n, segments, k).any(-1)
    live = torch.nn.functional.pad(mask, (0, pad)).view(n, segments, k).any(-1)
    logp = torch.log_softmax(td["logits"], -1)
    ent = -(logp.exp() * logp).sum(-1)
    return (hit.sum() / live.sum()).item(), ent[mask].mean().item()


if __name__ == "__main__":
    main()
