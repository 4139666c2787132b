"""Recipe: HRLfD-RbRS (and HRL-0 / HRAC / HRL-RS) on the 13×17 grid Maze.

The experimental-setup paragraph of the paper, in code. HRAC's discrete agent (algorithm.md §7): a TD3 manager
proposing absolute (row, col) subgoals every k = 10 steps, explored with σ = 3 noise filtered by the adjacency
network; an A2C controller rewarded 1 for reaching its subgoal, trained on k-segment-truncated returns; the
adjacency network pre-trained on 50k exploration frames and retrained every 50k frames. HRLfD-RbRS adds the
reachability hinge (η₁, m) to the manager and the similarity shaping (λ) to the controller.

Run: ``hrlfd train maze algo=rbrs demo=maze_q4 seed=0``.
"""

from __future__ import annotations

import dataclasses
import math
import resource
import time
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace

import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.collectors import Collector, MultiSyncCollector
from torchrl.data import Bounded, LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs import Compose, RewardSum, TransformedEnv
from torchrl.modules import ProbabilisticActor, ValueOperator

from hrlfd.config import apply_algo_preset, require
from hrlfd.data.adjacency import AdjacencyGraph
from hrlfd.envs.maze import MAZE_ENV_ID, MAZE_SHAPE, MazeEnv, all_pairs_adjacent, free_cells
from hrlfd.errors import HrlfdError
from hrlfd.evaluate import evaluate
from hrlfd.losses.adjacency import AdjacencyLoss, embedding_distance
from hrlfd.losses.controller import ControllerA2CLoss
from hrlfd.losses.manager import ManagerLoss
from hrlfd.modules.hierarchical import ManagerStep
from hrlfd.modules.networks import AdjacencyNetwork, ScaledInput, ScaledSquash, mlp
from hrlfd.modules.similarity import SimilarityPotential
from hrlfd.run_logging import LOGGERS, RunLogger
from hrlfd.runs import DEVICES, atomic_save, create_run_dir, resolve_device, save_config, seed_everything
from hrlfd.transforms.subgoal import IntrinsicReward, SegmentAggregator, SubgoalTransition

RECIPE = "maze"


@dataclass
class Config:
    """Every knob of the Maze recipe; ``None`` coefficients come from the ``algo`` preset."""

    recipe: str = RECIPE
    algo: str = "rbrs"  # hrl0 | hrac | hrl_rs | rbrs
    seed: int = 0
    frames: int = 500_000  # env steps, adjacency pre-training included
    demo: str | None = "maze_q4"  # a shipped name (maze_q3|maze_q4|maze_q5) or a path; None for hrl0/hrac
    device: str = "auto"
    logger: str = "wandb"  # wandb (offline) | csv | none
    wandb_mode: str = "offline"
    project: str = "hrlfd"
    run_dir: str | None = None
    progress: bool = True
    threads: int = 1
    # collection
    num_envs: int = 4  # 4 × 50 frames per batch = one A2C update per 200 frames, HRAC's rate
    rollout_len: int = 50  # frames per batch = num_envs · rollout_len
    num_workers: int = 0  # > 0: TorchRL MultiSyncCollector with that many processes
    k: int = 10
    # the three terms (None: from the algo preset)
    eta_adjacency: float | None = None  # η₂
    eta_reachability: float | None = None  # η₁
    shaping: float | None = None  # λ
    m: float = 10.0  # reachability radius in steps; c = m / k
    epsilon: float = 1.1  # ε_k, the embedding radius of k steps
    sim_sigma_s: float = 1.0
    sim_sigma_g: float = 2.0
    sim_subgoal_weight: float = 2.0  # w > 1 weighs the subgoal more (paper)
    # manager (TD3, absolute subgoals)
    man_lr_actor: float = 1e-4
    man_lr_critic: float = 1e-3
    man_gamma: float = 0.99
    man_tau: float = 0.001
    man_batch: int = 64
    man_buffer: int = 10_000
    man_noise: float = 3.0
    man_candidates: int = 20
    man_actor_delay: int = 2
    man_updates_per_transition: float = 1.0
    warmup_transitions: int = 5_000  # uniform subgoals, no training, until the HL buffer holds this many
    # controller (A2C)
    ctrl_lr: float = 1e-4
    ctrl_gamma: float = 0.99
    ctrl_entropy: float = 0.01
    ctrl_updates_per_batch: int = 1
    ctrl_gae_lambda: float = (
        1.0  # 1 = HRAC's Monte-Carlo segment returns; < 1 bootstraps with V inside segments
    )
    ctrl_lookahead_correction: bool = True  # add λΦ(s, g, a) back to the policy's advantage (Wiewiora 2003)
    # adjacency network
    adj_init_frames: int = 50_000
    adj_init_epochs: int = 50
    adj_retrain_frames: int = 50_000
    adj_epochs: int = 25
    adj_lr: float = 2e-4
    adj_batch: int = 64
    adj_margin_pos: float = 1.0
    adj_margin_neg: float = 1.2
    adj_demo_trajectory: bool = (
        True  # the demo's own trajectory labels k-step adjacency too (when a demo is used)
    )
    hidden: int = 300
    scaled_inputs: bool = False  # True: networks see coordinates / (grid size / 2) (HRAC: raw inputs)
    ctrl_goal_offset: bool = False  # True: the controller sees g − s instead of g (HRAC: g)
    # evaluation
    eval_every: int = 10_000
    eval_episodes: int = 50
    max_steps: int = 200

    @property
    def uses_demo(self) -> bool:
        """True when a demonstration term is on (η₁ > 0 or λ > 0); HRL-0 and HRAC ignore any demo."""
        return bool(self.eta_reachability) or bool(self.shaping)

    def validate(self) -> None:
        apply_algo_preset(self)
        require(self.frames > 0, f"frames must be > 0, got {self.frames}")
        require(self.k >= 1, f"k must be ≥ 1, got {self.k}")
        for name in ("eta_adjacency", "eta_reachability", "shaping", "m", "man_noise", "ctrl_entropy"):
            require(getattr(self, name) >= 0, f"{name} must be ≥ 0, got {getattr(self, name)}")
        for name in (
            "epsilon",
            "sim_sigma_s",
            "sim_sigma_g",
            "man_lr_actor",
            "man_lr_critic",
            "ctrl_lr",
            "adj_lr",
        ):
            require(getattr(self, name) > 0, f"{name} must be > 0, got {getattr(self, name)}")
        for name in (
            "num_envs",
            "rollout_len",
            "man_batch",
            "man_buffer",
            "adj_batch",
            "eval_every",
            "eval_episodes",
            "max_steps",
            "threads",
            "man_actor_delay",
        ):
            require(getattr(self, name) >= 1, f"{name} must be ≥ 1, got {getattr(self, name)}")
        for name in ("man_gamma", "ctrl_gamma", "man_tau", "ctrl_gae_lambda"):
            require(0 <= getattr(self, name) <= 1, f"{name} must lie in [0, 1], got {getattr(self, name)}")
        require(self.num_workers >= 0, f"num_workers must be ≥ 0, got {self.num_workers}")
        require(
            self.adj_init_frames >= 0 and self.adj_retrain_frames >= 0, "adjacency frame counts must be ≥ 0"
        )
        require(self.warmup_transitions >= 0, "warmup_transitions must be ≥ 0")
        require(self.warmup_transitions <= self.man_buffer, "warmup_transitions cannot exceed man_buffer")
        require(self.adj_margin_neg >= self.adj_margin_pos >= 0, "need 0 ≤ adj_margin_pos ≤ adj_margin_neg")
        require(
            self.logger in LOGGERS, f"unknown logger {self.logger!r}; expected one of {', '.join(LOGGERS)}"
        )
        require(self.device in DEVICES or self.device.startswith("cuda:"), f"unknown device {self.device!r}")
        if self.uses_demo:
            require(
                self.demo is not None, f"algo={self.algo} uses the demonstration: set demo=<name or path>"
            )


# ---------------------------------------------------------------------------------------------- factories
def make_env(cfg: Config, batch: int, seed: int, *, pretrain: bool = False, device="cpu") -> TransformedEnv:
    """Batched Maze + the two-level transforms (subgoal transition, intrinsic reward, segment aggregation)."""
    base = MazeEnv(
        (batch,),
        max_steps=cfg.max_steps,
        pure_exploration=pretrain,
        random_start=pretrain,
        seed=seed,
        device=device,
    )
    return TransformedEnv(
        base,
        Compose(
            SubgoalTransition(cfg.k, 2, relative=False),
            IntrinsicReward("reached", 2, relative=False),
            SegmentAggregator(cfg.k, 2, (), action_dtype=torch.int64),
            RewardSum(in_keys=["reward"]),
        ),
    )


def make_agent(cfg: Config, device: torch.device) -> SimpleNamespace:
    """Manager actor/critics, controller actor/critic, adjacency network and the two hierarchical policies."""
    low, high = torch.zeros(2), torch.tensor(MAZE_SHAPE, dtype=torch.float32)
    h = cfg.hidden
    scale = high / 2 if cfg.scaled_inputs else torch.ones(2)

    def inputs(net: nn.Module, n_scaled: int, goal_offset: bool = False) -> nn.Module:
        """HRAC's raw inputs unless the scaling or goal-offset options are on."""
        if not (cfg.scaled_inputs or goal_offset):
            return net
        return ScaledInput(net, scale, n_scaled, goal_offset=goal_offset)

    manager = TensorDictModule(
        ScaledSquash(inputs(mlp(2, 2, h), 1), low, high, "sigmoid"), ["observation"], ["action"]
    )
    man_critics = [inputs(mlp(4, 1, h), 2) for _ in range(2)]
    ctrl_net = inputs(mlp(4, 4, h), 2, cfg.ctrl_goal_offset)
    ctrl_value = inputs(mlp(4, 1, h), 2, cfg.ctrl_goal_offset)
    logits = TensorDictModule(ctrl_net, in_keys=["observation", "subgoal"], out_keys=["logits"])
    controller = ProbabilisticActor(
        logits,
        in_keys=["logits"],
        out_keys=["action"],
        distribution_class=torch.distributions.Categorical,
        return_log_prob=True,
    )
    ctrl_critic = ValueOperator(ctrl_value, in_keys=["observation", "subgoal"])
    anet = AdjacencyNetwork(2)
    gate = ManagerStep(
        manager,
        low=low,
        high=high,
        relative=False,
        noise_std=cfg.man_noise,
        adjacency=anet,
        n_candidates=cfg.man_candidates,
        adjacency_threshold=cfg.epsilon,
        mode="uniform",
    )
    eval_gate = ManagerStep(manager, low=low, high=high, relative=False, mode="deterministic")
    agent = SimpleNamespace(
        manager=manager,
        man_critics=man_critics,
        controller=controller,
        ctrl_critic=ctrl_critic,
        anet=anet,
        gate=gate,
        policy=TensorDictSequential(gate, controller),
        eval_policy=TensorDictSequential(eval_gate, controller),
        spec=Bounded(low=low, high=high, shape=(2,)),
    )
    for m in (manager, *man_critics, controller, ctrl_critic, anet, agent.policy, agent.eval_policy):
        m.to(device)
    return agent


def make_losses(cfg: Config, agent: SimpleNamespace, demo, device) -> SimpleNamespace:
    demo_goals = None if demo is None else demo.states[:, :2].to(device)
    man = ManagerLoss(
        agent.manager.module,
        agent.man_critics,
        adjacency_network=agent.anet,
        demo_goals=demo_goals,
        eta_adjacency=cfg.eta_adjacency,
        eta_reachability=cfg.eta_reachability,
        epsilon=cfg.epsilon,
        reach_c=cfg.m / cfg.k,
        relative=False,
        input_keys=["observation"],
        action_low=agent.spec.low,
        action_high=agent.spec.high,
        gamma=cfg.man_gamma,
        policy_noise=0.0,
        noise_clip=0.0,
        loss_function="l2",
    ).to(device)
    potential = None
    if demo is not None and cfg.shaping > 0:
        potential = SimilarityPotential(
            demo.states,
            demo.subgoals,
            demo.actions,
            sigma_s=cfg.sim_sigma_s,
            sigma_g=cfg.sim_sigma_g,
            subgoal_weight=cfg.sim_subgoal_weight,
        ).to(device)
    ctrl = ControllerA2CLoss(
        agent.controller,
        agent.ctrl_critic,
        gamma=cfg.ctrl_gamma,
        potential=potential,
        shaping_coef=cfg.shaping,
        entropy_coeff=cfg.ctrl_entropy,
        gae_lambda=cfg.ctrl_gae_lambda,
        lookahead_correction=cfg.ctrl_lookahead_correction,
    )
    adj = AdjacencyLoss(agent.anet, margin_pos=cfg.adj_margin_pos, margin_neg=cfg.adj_margin_neg)
    return SimpleNamespace(manager=man, controller=ctrl, adjacency=adj)


def make_optimizers(cfg: Config, losses: SimpleNamespace) -> dict[str, torch.optim.Optimizer]:
    man = losses.manager
    return {
        "man_actor": torch.optim.Adam(man.actor_parameters(), lr=cfg.man_lr_actor),
        "man_critic": torch.optim.Adam(man.critic_parameters(), lr=cfg.man_lr_critic),
        "controller": torch.optim.Adam(losses.controller.parameters(), lr=cfg.ctrl_lr),
        "adjacency": torch.optim.Adam(losses.adjacency.parameters(), lr=cfg.adj_lr),
    }


def make_collector(cfg: Config, env_fn, policy, total_frames: int):
    frames_per_batch = cfg.num_envs * cfg.rollout_len
    if cfg.num_workers > 0:
        return MultiSyncCollector(
            [env_fn] * cfg.num_workers,
            policy,
            frames_per_batch=frames_per_batch * cfg.num_workers,
            total_frames=total_frames,
            cat_results="stack",
        )
    return Collector(env_fn(), policy, frames_per_batch=frames_per_batch, total_frames=total_frames)


def high_level_transitions(batch: TensorDict) -> TensorDict:
    """The rows of a collector batch that end a segment, as manager transitions (s, g, R, s', done, seq)."""
    rows = batch[batch["next", "replan"].squeeze(-1)]
    seg = rows["next", "segment"]
    return TensorDict(
        {
            "observation": seg["observation"],
            "action": seg["subgoal"],
            "obs_seq": seg["obs_seq"],
            "action_seq": seg["action_seq"],
            "length": seg["length"],
            ("next", "observation"): rows["next", "observation"],
            ("next", "reward"): seg["reward"],
            ("next", "done"): rows["next", "done"],
            ("next", "terminated"): rows["next", "terminated"],
        },
        batch_size=rows.batch_size,
    )


def flat_batches(batch: TensorDict) -> TensorDict:
    """[workers, envs, T] (multiprocess) or [envs, T] → [envs, T]."""
    return batch.reshape(-1, batch.shape[-1]) if batch.ndim > 2 else batch


# ---------------------------------------------------------------------------------------------- training pieces
def train_adjacency(losses, opt, graph: AdjacencyGraph, epochs: int, batch_size: int, device) -> float:
    """``epochs`` passes of the contrastive loss over all labelled cell pairs; returns the last epoch's mean."""
    pairs = graph.pairs().to(device)
    a, b, label = pairs["cell_a"], pairs["cell_b"], pairs["label"]
    n = label.shape[0]
    if n == 0:
        return float("nan")
    for _ in range(epochs):
        perm = torch.randperm(n, device=device)
        total = torch.zeros((), device=device)
        for start in range(0, n, batch_size):
            idx = perm[start : start + batch_size]
            loss, _ = losses.adjacency.contrastive(a[idx], b[idx], label[idx])
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            total += loss.detach()
    mean = total.item() / math.ceil(n / batch_size)
    graph.states_since_training = 0
    return mean


_GROUND_TRUTH: dict[int, tuple[torch.Tensor, torch.Tensor]] = {}


@torch.no_grad()
def adjacency_accuracy(anet, k: int, threshold: float, device) -> float:
    """Accuracy of ‖ψ(a) − ψ(b)‖ < threshold against the BFS truth d(a, b) ≤ k over all free-cell pairs."""
    if k not in _GROUND_TRUTH:
        _GROUND_TRUTH[k] = (free_cells().float(), all_pairs_adjacent(k))
    cells, truth = _GROUND_TRUTH[k]
    z = anet(cells.to(device))
    i, j = torch.triu_indices(len(cells), len(cells), offset=1)
    pred = embedding_distance(z[i], z[j]) < threshold
    return (pred.cpu() == truth[i, j]).float().mean().item()


def manager_update(losses, opts, batch: TensorDict, update_actor: bool, tau: float) -> dict[str, float]:
    q_loss, _ = losses.manager.value_loss(batch)
    opts["man_critic"].zero_grad(set_to_none=True)
    q_loss.backward()
    opts["man_critic"].step()
    out = {"loss_manager_critic": q_loss.item()}
    if update_actor:
        a_loss, meta = losses.manager.actor_loss(batch)
        opts["man_actor"].zero_grad(set_to_none=True)
        a_loss.backward()
        opts["man_actor"].step()
        out.update(
            loss_manager_actor=a_loss.item(),
            adjacency_hinge=meta["adjacency_hinge"].item(),
            reachability_hinge=meta["reachability_hinge"].item(),
        )
    losses.manager.update_targets(tau)
    return out


def controller_update(losses, opts, batch: TensorDict) -> dict[str, float]:
    out = losses.controller(batch)
    loss = out["loss_objective"] + out["loss_critic"] + out["loss_entropy"]
    opts["controller"].zero_grad(set_to_none=True)
    loss.backward()
    opts["controller"].step()
    return {
        "loss_controller": loss.item(),
        "shaping_reward": out["shaping_reward"].item(),
        "demo_potential": out["demo_potential"].item(),
        "entropy": out["entropy"].item(),
    }


class _Means:
    """Running means of the logged training terms between two evaluations."""

    def __init__(self) -> None:
        self.sums: dict[str, float] = {}
        self.counts: dict[str, int] = {}

    def add(self, values: dict[str, float]) -> None:
        for k, v in values.items():
            self.sums[k] = self.sums.get(k, 0.0) + v
            self.counts[k] = self.counts.get(k, 0) + 1

    def pop(self) -> dict[str, float]:
        out = {k: self.sums[k] / self.counts[k] for k in self.sums}
        self.sums, self.counts = {}, {}
        return out


# ---------------------------------------------------------------------------------------------- the loop
def train(cfg: Config) -> Path:
    """Train one agent; returns the run directory (config, metrics.csv, checkpoint, W&B run, curve.png)."""
    from hrlfd.data.demo import load_demo, save_demo

    torch.set_num_threads(cfg.threads)
    device = resolve_device(cfg.device)
    demo = load_demo(cfg.demo, env_id=MAZE_ENV_ID) if cfg.demo is not None else None
    run_dir = create_run_dir(cfg.run_dir, RECIPE, cfg.algo, cfg.seed)
    save_config(run_dir, cfg)
    if demo is not None:
        save_demo(demo, run_dir / "demo.pt")
    seed_everything(cfg.seed)
    logger = RunLogger(
        run_dir,
        cfg.logger,
        project=cfg.project,
        exp_name=run_dir.name,
        config=dataclasses.asdict(cfg),
        wandb_mode=cfg.wandb_mode,
    )
    try:
        _train(cfg, run_dir, device, demo, logger)
    finally:
        logger.close()
    return run_dir


def _train(cfg: Config, run_dir: Path, device, demo, logger: RunLogger) -> None:
    from hrlfd.plots import plot_single_curve

    agent = make_agent(cfg, device)
    losses = make_losses(cfg, agent, demo, device)
    opts = make_optimizers(cfg, losses)
    hl_rb = TensorDictReplayBuffer(
        storage=LazyTensorStorage(cfg.man_buffer, device=device), batch_size=cfg.man_batch
    )
    graph = AdjacencyGraph(cfg.k)
    if demo is not None and cfg.uses_demo and cfg.adj_demo_trajectory:
        graph.add_trajectory(demo.states[:, :2])
    eval_env = make_env(cfg, cfg.eval_episodes, cfg.seed + 100, device=device)
    means = _Means()
    t0 = time.perf_counter()
    frames, next_eval, n_man_updates = 0, cfg.eval_every, 0
    visits: list[tuple[float, torch.Tensor]] = []
    last_eval = None
    bar = _progress(cfg)

    def env_factory(pretrain: bool, seed: int):
        import functools

        return functools.partial(make_env, cfg, cfg.num_envs, seed, pretrain=pretrain, device=device)

    def run_eval() -> None:
        nonlocal last_eval
        res = evaluate(eval_env, agent.eval_policy, cfg.max_steps)
        row = {
            "frames": frames,
            "wall_s": time.perf_counter() - t0,
            "eval_reward": res.reward,
            "eval_success": res.success,
            "eval_steps": res.steps,
            "eval_success_steps": res.success_steps,
            "adjacency_accuracy": adjacency_accuracy(agent.anet, cfg.k, cfg.epsilon, device),
            "adjacency_cells": len(graph),
            "hl_buffer": len(hl_rb),
            "fps": frames / max(time.perf_counter() - t0, 1e-9),
            "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
            **means.pop(),
        }
        logger.log(row)
        counts = torch.zeros(MAZE_SHAPE)
        cells = res.paths[res.mask].round().long()
        counts.index_put_((cells[:, 0], cells[:, 1]), torch.ones(len(cells)), accumulate=True)
        visits.append((frames / cfg.frames, counts))
        last_eval = res
        if bar is not None:
            bar.set_postfix(eval_reward=f"{res.reward:.2f}", fps=f"{row['fps']:.0f}")

    # 1) adjacency pre-training: uniform subgoals, random starts, the goal does not end episodes (HRAC)
    pre_frames = min(cfg.adj_init_frames, cfg.frames)
    if pre_frames > 0:
        agent.gate.set_mode("uniform")
        collector = make_collector(cfg, env_factory(True, cfg.seed + 200), agent.policy, pre_frames)
        for batch in collector:
            batch = flat_batches(batch)
            frames += batch.numel()
            graph.add_batch(batch["next", "observation"], batch["collector", "traj_ids"])
            _advance(bar, batch.numel())
        collector.shutdown()
        loss = train_adjacency(losses, opts["adjacency"], graph, cfg.adj_init_epochs, cfg.adj_batch, device)
        means.add({"loss_adjacency": loss})

    # 2) main phase
    remaining = cfg.frames - frames
    if remaining > 0:
        agent.gate.set_mode("uniform" if cfg.warmup_transitions > 0 else "noisy")
        collector = make_collector(cfg, env_factory(False, cfg.seed), agent.policy, remaining)
        for batch in collector:
            batch = flat_batches(batch).to(device)
            frames += batch.numel()
            _advance(bar, batch.numel())
            graph.add_batch(batch["next", "observation"], batch["collector", "traj_ids"])
            hl = high_level_transitions(batch)
            if hl.numel():
                hl_rb.extend(hl)
            done = batch["next", "done"].squeeze(-1)
            if done.any():
                means.add({"train_reward": batch["next", "episode_reward"][done].mean().item()})
            if len(hl_rb) >= max(cfg.warmup_transitions, 1):
                agent.gate.set_mode("noisy")
                for _ in range(cfg.ctrl_updates_per_batch):
                    means.add(controller_update(losses, opts, batch))
                for _ in range(round(hl.numel() * cfg.man_updates_per_transition)):
                    n_man_updates += 1
                    means.add(
                        manager_update(
                            losses,
                            opts,
                            hl_rb.sample(),
                            n_man_updates % cfg.man_actor_delay == 0,
                            cfg.man_tau,
                        )
                    )
            if cfg.adj_retrain_frames > 0 and graph.states_since_training >= cfg.adj_retrain_frames:
                means.add(
                    {
                        "loss_adjacency": train_adjacency(
                            losses, opts["adjacency"], graph, cfg.adj_epochs, cfg.adj_batch, device
                        )
                    }
                )
            if frames >= next_eval:
                run_eval()
                while next_eval <= frames:
                    next_eval += cfg.eval_every
            collector.update_policy_weights_()
        collector.shutdown()
    if last_eval is None or frames > next_eval - cfg.eval_every:
        run_eval()
    if bar is not None:
        bar.close()

    # artefacts
    marks = [0.0, 0.5, 1.0]
    picked = [min(visits, key=lambda v: abs(v[0] - f))[1] for f in marks]
    torch.save({"fractions": marks, "counts": torch.stack(picked)}, run_dir / "visits.pt")
    torch.save({"paths": last_eval.paths, "mask": last_eval.mask}, run_dir / "eval_paths.pt")
    save_checkpoint(run_dir / "checkpoint.pt", cfg, agent, losses, opts, graph, frames)
    plot_single_curve(run_dir)


def save_checkpoint(path: Path, cfg: Config, agent, losses, opts, graph: AdjacencyGraph, frames: int) -> int:
    state = {
        "recipe": RECIPE,
        "frames": frames,
        "config": dataclasses.asdict(cfg),
        "manager_loss": losses.manager.state_dict(),
        "controller_loss": losses.controller.state_dict(),
        "adjacency_network": agent.anet.state_dict(),
        "policy": agent.policy.state_dict(),
        "optimizers": {k: o.state_dict() for k, o in opts.items()},
        "graph": graph.state_dict(),
    }
    return atomic_save(state, path)


def load_agent(run_dir: Path, device="cpu") -> tuple[Config, SimpleNamespace]:
    """Rebuild the agent of a finished run from its checkpoint (used by ``hrlfd eval``)."""
    path = Path(run_dir) / "checkpoint.pt"
    if not path.is_file():
        raise HrlfdError(f"'{run_dir}' has no checkpoint.pt")
    state = torch.load(path, map_location=device, weights_only=False)
    cfg = Config(
        **{k: v for k, v in state["config"].items() if k in {f.name for f in dataclasses.fields(Config)}}
    )
    agent = make_agent(cfg, torch.device(device))
    agent.policy.load_state_dict(state["policy"])
    agent.anet.load_state_dict(state["adjacency_network"])
    return cfg, agent


def evaluate_run(run_dir: Path, episodes: int = 50, seed: int | None = None) -> dict[str, float]:
    cfg, agent = load_agent(run_dir)
    env = make_env(cfg, episodes, (cfg.seed + 100) if seed is None else seed)
    res = evaluate(env, agent.eval_policy, cfg.max_steps)
    return {
        "eval_reward": res.reward,
        "eval_success": res.success,
        "eval_steps": res.steps,
        "eval_success_steps": res.success_steps,
    }


def _progress(cfg: Config):
    if not cfg.progress:
        return None
    from tqdm import tqdm

    return tqdm(total=cfg.frames, unit="frame", unit_scale=True, dynamic_ncols=True, desc=f"maze/{cfg.algo}")


def _advance(bar, n: int) -> None:
    if bar is not None:
        bar.update(n)


__all__ = ["RECIPE", "Config", "evaluate_run", "load_agent", "make_agent", "make_env", "make_losses", "train"]
