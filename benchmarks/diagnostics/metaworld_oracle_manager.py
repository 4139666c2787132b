"""Which level fails on Meta-World? A run's controller under an oracle manager, and its manager's critic.

For a door-open / drawer-open run with a checkpoint, on the same held-out variations (the run's evaluation seed):

1. the run's own agent (manager π_h + controller π_l), deterministic, as ``hrlfd eval`` runs it;
2. the run's controller π_l under an **oracle manager**: every k steps g = clip(x* − x_hand, ±σ), x* the hand target
   of Meta-World's scripted expert (:func:`hrlfd.envs.metaworld_env.expert_hand_targets`); the controller keeps its
   own gripper action;
3. the same oracle subgoals followed by a P-controller a = clip(p·g) with the expert's gripper (the ceiling of
   hand-subgoal control at this σ and k);

each as success rate and mean steps to success. Then, at the states the run's own agent reaches after ``--probe-at``
steps, the run's manager critic Q_1(s, g) for g along ±σ on each axis and for the oracle's g: a flat row means the
critic holds no preference there (it never saw what those subgoals lead to). With ``--buffer``, what that critic
was trained on: per block of the run's high-level replay buffer, the share of k-step segments that moved the task
object (the drawer handle, the door handle: observation[4:7]) by more than 0.5 and 2 cm, and the segments' mean and
largest manager reward. A diagnostic: it reads one run's checkpoint once and asserts nothing.

    python benchmarks/diagnostics/metaworld_oracle_manager.py runs/mwln/runs/drawer_open-rbrs-q1-s0 --episodes 20
    python benchmarks/diagnostics/metaworld_oracle_manager.py runs/fork/drawer-noise3 --buffer --block 4000
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase, TensorDictSequential
from torchrl.envs import TransformedEnv

from hrlfd.checkpoint import load_checkpoint
from hrlfd.data.demo import load_demo
from hrlfd.envs.metaworld_env import expert_hand_targets
from hrlfd.evaluate import evaluate, load_run_agent
from hrlfd.registry import recipe_module
from hrlfd.run.directory import load_config
from hrlfd.transforms import SubgoalTransition


def oracle_subgoal(task: str, observation: torch.Tensor, scale: torch.Tensor) -> torch.Tensor:
    """g = clip(x* − x_hand, ±σ), x* the scripted expert's hand target."""
    target, _ = expert_hand_targets(task, observation)
    return (target - observation[..., :3]).clamp(-scale, scale)


class OracleManager(TensorDictModuleBase):
    """Writes :func:`oracle_subgoal` into ``subgoal`` where ``replan`` is set (the interface of
    :class:`hrlfd.modules.hierarchical.ManagerStep`)."""

    def __init__(self, task: str, scale: torch.Tensor) -> None:
        super().__init__()
        self.task, self.scale = task, scale
        self.in_keys, self.out_keys = ["observation", "subgoal", "replan"], ["subgoal"]

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        g = oracle_subgoal(self.task, tensordict["observation"], self.scale)
        return tensordict.set("subgoal", torch.where(tensordict["replan"], g, tensordict["subgoal"]))


class PController(TensorDictModuleBase):
    """a_xyz = clip(p·g, ±1) with the scripted expert's gripper (drawer open −1, door closed +1)."""

    def __init__(self, task: str, gain: float = 25.0) -> None:
        super().__init__()
        self.grip, self.gain = (-1.0 if task == "drawer_open" else 1.0), gain
        self.in_keys, self.out_keys = ["subgoal"], ["action"]

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        g = tensordict["subgoal"]
        grip = torch.full((*g.shape[:-1], 1), self.grip, dtype=g.dtype, device=g.device)
        return tensordict.set("action", torch.cat([(self.gain * g).clamp(-1, 1), grip], -1))


def manager_critic(cfg, agent, run_dir: Path, state: dict):
    """The run's first manager critic with its weights from the checkpoint ``state`` (``load_run_agent`` restores
    the policies only)."""
    from hrlfd.agents.continuous import make_losses

    demo = None
    if cfg.uses_demo:
        cfg.task.register_validators()
        demo = load_demo(run_dir / "demo.pt", env_id=cfg.task.env_id)
    losses = make_losses(cfg, agent, demo, "cpu")
    losses.manager.load_state_dict(state["modules"]["manager_loss"])
    return agent.man_critics[0]


def training_env(cfg, episodes: int, seed: int) -> TransformedEnv:
    """``episodes`` training-protocol envs of the run's task (its horizon, no stop at success) with the subgoal
    transition the two-level policy reads."""
    task = cfg.task
    return TransformedEnv(
        task.base_env(cfg, episodes, seed, evaluate=False),
        SubgoalTransition(cfg.k, task.goal_dim, relative=True),
    )


def buffer_object_moves(buffer, block: int) -> None:
    """Prints, per ``block`` segments of the saved high-level ``buffer`` (in storage order: oldest first until it
    wraps), how often the manager's k-step segments moved the object: ‖o_{t+k}[4:7] − o_t[4:7]‖ > 0.5 and > 2 cm."""
    n = len(buffer)
    data = buffer[:n]
    moved = (data["next", "observation"][:, 4:7] - data["observation"][:, 4:7]).norm(dim=-1) * 100
    reward = data["next", "reward"].reshape(n)
    print(f"  high-level buffer: {n} segments; per block of {block}:")
    print("    first segment  moved>0.5cm  moved>2cm  reward mean  reward max")
    for i in range(0, n, block):
        m, r = moved[i : i + block], reward[i : i + block]
        print(
            f"    {i:13d}  {float((m > 0.5).float().mean()):11.4f}  {float((m > 2).float().mean()):9.4f}"
            f"  {float(r.mean()):11.3f}  {float(r.max()):10.3f}"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument(
        "--probe-at", type=int, default=150, help="steps of the run's own policy before the Q probe"
    )
    parser.add_argument(
        "--buffer",
        action="store_true",
        help="also read the run's high-level buffer: how often segments moved the object",
    )
    parser.add_argument("--block", type=int, default=4000, help="segments per row of --buffer")
    args = parser.parse_args()
    torch.set_num_threads(1)
    recipe = recipe_module(load_config(args.run_dir)["recipe"])
    cfg, agent = load_run_agent(recipe, args.run_dir)
    seed = cfg.seed + cfg.task.eval_seed_offset  # the run's own evaluation seed
    task, scale, steps = cfg.task.name, agent.subgoal_scale, recipe.eval_steps(cfg)
    oracle = OracleManager(task, scale)
    policies = {
        "own manager + own controller": agent.eval_policy,
        "oracle manager + own controller": TensorDictSequential(oracle, agent.controller),
        "oracle manager + P-controller": TensorDictSequential(oracle, PController(task)),
    }
    print(f"{args.run_dir} ({task}): {args.episodes} held-out variations (seed {seed}), {steps} steps")
    for name, policy in policies.items():
        torch.manual_seed(seed)
        env, _ = recipe.make_eval_env(cfg, args.episodes, seed)
        res = evaluate(env, policy, steps, goal_dim=3)
        print(f"  {name:32s} success {res.success:.2f}  steps to success {res.success_steps:.0f}")

    buffers = {}
    if args.buffer:
        from hrlfd.agents.continuous import make_buffers

        buffers["hl_buffer"] = make_buffers(cfg, torch.device("cpu"))["hl_buffer"]
    critic = manager_critic(cfg, agent, args.run_dir, load_checkpoint(args.run_dir, buffers))
    torch.manual_seed(seed)
    env = training_env(cfg, args.episodes, seed)
    with torch.no_grad():
        td = env.rollout(args.probe_at, agent.eval_policy, break_when_any_done=False)
        s = td["next", "observation"][:, -1]
        n = s.shape[0]

        def q(g: torch.Tensor) -> float:
            return float(critic(s, g.expand(n, 3)).mean())

        print(f"  manager Q_1(s, g) at step {args.probe_at} of its own episodes (mean over {n}):")
        own = agent.manager(td[:, -1].select(*agent.manager.in_keys).clone())["action"]
        print(f"    own proposal  {q(own):9.3f}   oracle's g  {q(oracle_subgoal(task, s, scale)):9.3f}")
        for axis, name in enumerate("xyz"):
            row = []
            for frac in (-1.0, -0.5, 0.0, 0.5, 1.0):
                g = torch.zeros(3)
                g[axis] = frac * scale[axis]
                row.append(f"{frac * float(scale[axis]) * 100:+.1f}cm {q(g):8.3f}")
            print(f"    g_{name}: " + "  ".join(row))
    if args.buffer:
        buffer_object_moves(buffers["hl_buffer"], args.block)


if __name__ == "__main__":
    main()
