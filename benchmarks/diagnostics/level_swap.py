"""Which level fails when a Maze run's evaluation falls: the manager (with ψ) of one checkpoint with the controller
of another, evaluated on the runs' own evaluation env and seed (``hrlfd eval``'s protocol, 50 episodes).

    python benchmarks/diagnostics/level_swap.py GOOD_RUN_DIR BAD_RUN_DIR [--episodes 50] [--seeds 3]

prints eval reward and success for good/good, good manager + bad controller, bad manager + good controller and
bad/bad, each as the mean over ``--seeds`` evaluation seeds (the run's own first).
"""

from __future__ import annotations

import argparse

import torch

from hrlfd.evaluate import evaluate, load_run_agent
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
        rewards, successes = [], []
        for i in range(args.seeds):
            env, seed = recipe.make_eval_env(cfg, args.episodes, cfg.seed + 100 + 1000 * i)
            torch.manual_seed(seed)
            res = evaluate(env, agent.eval_policy, recipe.eval_steps(cfg))
            rewards.append(res.reward)
            successes.append(res.success)
        print(
            f"manager {man:4s} controller {ctrl:4s}: reward {sum(rewards) / len(rewards):.2f} "
            f"success {sum(successes) / len(successes):.2f} ({', '.join(f'{r:.2f}' for r in rewards)})"
        )


if __name__ == "__main__":
    main()
