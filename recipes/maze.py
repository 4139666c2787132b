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
import functools
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace

import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.data import Bounded, LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs import Compose, RewardSum, StepCounter, TransformedEnv
from torchrl.modules import ProbabilisticActor, ValueOperator

from hrlfd.checkpoint import STATE_FILE, checkpoint_path, load_state
from hrlfd.config import apply_algo_preset, require, require_ranges, require_run_keys
from hrlfd.data.adjacency import AdjacencyGraph
from hrlfd.data.demo import maze_reach_points
from hrlfd.envs.maze import (
    MAZE_ENV_ID,
    MAZE_SHAPE,
    MazeEnv,
    all_pairs_adjacent,
    cell_distance_table,
    free_cells,
    wall_grid,
)
from hrlfd.errors import HrlfdError
from hrlfd.evaluate import evaluate, rollout_episodes
from hrlfd.losses.adjacency import AdjacencyLoss, embedding_distance
from hrlfd.losses.controller import ControllerA2CLoss
from hrlfd.losses.manager import ManagerLoss
from hrlfd.losses.reachability import ReachabilityTerm
from hrlfd.modules.correction import CellSubgoalCorrection
from hrlfd.modules.hierarchical import ManagerStep
from hrlfd.modules.networks import AdjacencyNetwork, ScaledInput, ScaledSquash, mlp
from hrlfd.modules.similarity import SimilarityPotential
from hrlfd.numerics import check_grads, check_loss, check_params
from hrlfd.run_logging import LOGGERS
from hrlfd.runs import DEVICES
from hrlfd.training import ResumableTrainer, adam, run_training, train_adjacency
from hrlfd.training import make_collector as make_loop_collector
from hrlfd.transforms.subgoal import IntrinsicReward, SegmentAggregator, SubgoalTransition

RECIPE = "maze"
_CHOICES = {
    "ctrl_layout": ("episode", "batch"),
    "man_actor_schedule": ("hrac", "td3"),
    "reach_form": ("actor", "reward"),
    "reach_demo": ("all", "time", "ahead"),
    "reach_distance": ("psi", "bfs"),
}


@dataclass
class Config:
    """Every knob of the Maze recipe; ``None`` coefficients come from the ``algo`` preset."""

    recipe: str = RECIPE
    algo: str = "rbrs"  # hrl0 | hrac | hrl_rs | rbrs
    seed: int = 0
    frames: int = 600_000  # env steps incl. adjacency pre-training (seed 0, CPU: the goal from 310k on)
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
    rollout_len: int = 50  # frames per batch = num_envs · rollout_len (ctrl_layout=batch)
    # episode: each env runs max_steps per batch and the controller makes one A2C update per env row, i.e. per
    # episode of one env while episodes time out (HRAC); batch: one update on the [num_envs, rollout_len] batch
    ctrl_layout: str = "episode"
    num_workers: int = 0  # > 0: TorchRL MultiSyncCollector with that many processes
    k: int = 10
    # the three terms (None: from the algo preset)
    eta_adjacency: float | None = None  # η₂
    eta_reachability: float | None = None  # η₁
    shaping: float | None = None  # λ
    m: float = 10.0  # reachability radius in steps; c = m / k
    reach_form: str = "actor"  # actor: penalty on the manager's proposal | reward: shapes r^h in the critic
    reach_demo: str = (
        "all"  # the demo states the min runs over: all | time (|j − kt| ≤ W) | ahead (j* … j* + W)
    )
    reach_window: int = 20  # W, in demo steps
    # d_st: psi, ψ's estimate (k/ε_k)‖Δψ‖ | bfs, exact on the grid (read bilinearly at ĝ in the actor form)
    reach_distance: str = "psi"
    # bfs: a subgoal in a wall is farther than any free cell (true: it is never reached); false: as far as the
    # free cells next to it (smaller penalties, which the critic fits better: docs/results)
    reach_walls_unreachable: bool = False
    demo_append_goal: bool = True  # an incomplete demo gets G appended to its reachable states (paper §5.1)
    epsilon: float = 1.1  # ε_k, the embedding radius of k steps
    sim_sigma_s: float = 1.0
    sim_sigma_g: float = 1.0
    sim_subgoal_weight: float = 2.0  # w > 1 weighs the subgoal more (paper): w/σ_g² = 2 against 1/σ_s² = 1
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
    # hrac: the actor's Adam steps every iteration, −Q enters every man_actor_delay-th (HRAC's discrete code);
    # td3: the actor steps only every man_actor_delay-th iteration
    man_actor_schedule: str = "hrac"
    man_timeout_terminal: bool = True  # the 200-step time-out ends the manager's TD target (HRAC)
    man_updates_per_transition: float = 1.0
    # HIRO's relabelling of the critic's subgoals (HRAC's Maze code has none), and the controller updates
    # between rebuilds of its log π table
    off_policy_correction: bool = False
    correction_refresh: int = 5
    warmup_transitions: int = 5_000  # uniform subgoals, no training, until the HL buffer holds this many
    # controller (A2C)
    ctrl_lr: float = 1e-4
    ctrl_gamma: float = 0.99
    ctrl_entropy: float = 0.01
    ctrl_updates_per_batch: int = 1
    ctrl_gae_lambda: float = (
        1.0  # 1 = HRAC's Monte-Carlo segment returns; < 1 bootstraps with V inside segments
    )
    ctrl_nstep: int = 0  # > 0: n-step targets inside segments instead of GAE(ctrl_gae_lambda)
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
    eval_every: int = 10_000  # frames between evaluations
    eval_every_episodes: int = 0  # > 0: evaluate every that many training episodes instead (HRAC: 50)
    eval_episodes: int = 50
    max_steps: int = 200
    # checkpoints (also written at frame 0, between the phases, at the end and on SIGINT/SIGTERM)
    checkpoint_every: int = 10_000  # frames; 0 = only those

    @property
    def frames_per_batch(self) -> int:
        """num_envs · max_steps (``ctrl_layout=episode``) or num_envs · rollout_len (``batch``)."""
        return self.num_envs * (self.max_steps if self.ctrl_layout == "episode" else self.rollout_len)

    @property
    def uses_demo(self) -> bool:
        """True when a demonstration term is on (η₁ > 0 or λ > 0); HRL-0 and HRAC ignore any demo."""
        return bool(self.eta_reachability) or bool(self.shaping)

    def validate(self) -> None:
        apply_algo_preset(self)
        require(self.frames > 0, f"frames must be > 0, got {self.frames}")
        require(self.k >= 1, f"k must be ≥ 1, got {self.k}")
        require_ranges(
            self,
            non_negative=(
                "eta_adjacency",
                "eta_reachability",
                "shaping",
                "m",
                "man_noise",
                "ctrl_entropy",
                "reach_window",
                "ctrl_nstep",
                "eval_every_episodes",
            ),
        )
        require_ranges(
            self,
            positive=(
                "epsilon",
                "sim_sigma_s",
                "sim_sigma_g",
                "man_lr_actor",
                "man_lr_critic",
                "ctrl_lr",
                "adj_lr",
            ),
        )
        require_ranges(
            self,
            at_least_one=(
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
                "correction_refresh",
            ),
        )
        require_ranges(
            self,
            unit_interval=(
                "man_gamma",
                "ctrl_gamma",
                "man_tau",
                "ctrl_gae_lambda",
            ),
        )
        for key, allowed in _CHOICES.items():
            value = getattr(self, key)
            require(value in allowed, f"unknown {key} {value!r}; expected one of {', '.join(allowed)}")
        require(self.num_workers >= 0, f"num_workers must be ≥ 0, got {self.num_workers}")
        require(
            self.adj_init_frames >= 0 and self.adj_retrain_frames >= 0, "adjacency frame counts must be ≥ 0"
        )
        require(self.warmup_transitions >= 0, "warmup_transitions must be ≥ 0")
        require(self.warmup_transitions <= self.man_buffer, "warmup_transitions cannot exceed man_buffer")
        require_run_keys(self, LOGGERS, DEVICES)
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
            StepCounter(),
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
        ctrl_net=ctrl_net,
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


def make_reachability(cfg: Config, demo) -> ReachabilityTerm | None:
    """The reachability term H of the configured reading (None without η₁ or a demo)."""
    if demo is None or not cfg.eta_reachability:
        return None
    bfs = cfg.reach_distance == "bfs"
    return ReachabilityTerm(
        maze_reach_points(demo, cfg.demo_append_goal),
        m=cfg.m,
        k=cfg.k,
        epsilon=cfg.epsilon,
        demo_set=cfg.reach_demo,
        window=cfg.reach_window,
        distance="table" if bfs else "psi",
        cell_table=cell_distance_table() if bfs else None,
        grid_shape=MAZE_SHAPE,
        unreachable=wall_grid().reshape(-1) if bfs and cfg.reach_walls_unreachable else None,
        interpolate=bfs and cfg.reach_form == "actor",
    )


def make_losses(cfg: Config, agent: SimpleNamespace, demo, device) -> SimpleNamespace:
    man = ManagerLoss(
        agent.manager.module,
        agent.man_critics,
        adjacency_network=agent.anet,
        reachability=make_reachability(cfg, demo),
        reach_form=cfg.reach_form,
        eta_adjacency=cfg.eta_adjacency,
        eta_reachability=cfg.eta_reachability,
        epsilon=cfg.epsilon,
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
        nstep=cfg.ctrl_nstep,
        lookahead_correction=cfg.ctrl_lookahead_correction,
    )
    adj = AdjacencyLoss(agent.anet, margin_pos=cfg.adj_margin_pos, margin_neg=cfg.adj_margin_neg)
    return SimpleNamespace(manager=man, controller=ctrl, adjacency=adj)


def make_optimizers(cfg: Config, losses: SimpleNamespace) -> dict[str, torch.optim.Optimizer]:
    man = losses.manager
    return {
        "man_actor": adam(man.actor_parameters(), lr=cfg.man_lr_actor),
        "man_critic": adam(man.critic_parameters(), lr=cfg.man_lr_critic),
        "controller": adam(losses.controller.parameters(), lr=cfg.ctrl_lr),
        "adjacency": adam(losses.adjacency.parameters(), lr=cfg.adj_lr),
    }


def make_collector(cfg: Config, env_fn, policy, total_frames: int, seed: int):
    """A TorchRL ``Collector`` in this process, or a ``MultiSyncCollector`` over ``num_workers`` processes
    (``set_seed`` gives every worker its own env seed and torch/NumPy seeds, so workers do not replay one
    another's noise)."""
    return make_loop_collector(
        env_fn,
        policy,
        frames_per_batch=cfg.frames_per_batch,
        total_frames=total_frames,
        num_workers=cfg.num_workers,
        seed=seed,
    )


def high_level_transitions(batch: TensorDict, timeout_terminal: bool = False) -> TensorDict:
    """The rows of a collector batch that end a segment, as manager transitions (s, g, R, s', done, seq, and the
    segment's start time ``step``). ``timeout_terminal``: a time-out ends the TD target too (HRAC's Maze)."""
    rows = batch[batch["next", "replan"].squeeze(-1)]
    seg = rows["next", "segment"]
    terminated = rows["next", "done" if timeout_terminal else "terminated"]
    return TensorDict(
        {
            "observation": seg["observation"],
            "action": seg["subgoal"],
            "obs_seq": seg["obs_seq"],
            "action_seq": seg["action_seq"],
            "length": seg["length"],
            "step": rows["next", "step_count"] - seg["length"],
            ("next", "observation"): rows["next", "observation"],
            ("next", "reward"): seg["reward"],
            ("next", "done"): rows["next", "done"],
            ("next", "terminated"): terminated,
        },
        batch_size=rows.batch_size,
    )


def flat_batches(batch: TensorDict) -> TensorDict:
    """[workers, envs, T] (multiprocess) or [envs, T] → [envs, T]."""
    return batch.reshape(-1, batch.shape[-1]) if batch.ndim > 2 else batch


# ---------------------------------------------------------------------------------------------- training pieces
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


def correct_subgoals(correction: CellSubgoalCorrection, batch: TensorDict) -> float:
    """HIRO's off-policy correction of a sampled manager batch, in place (the critic learns from the corrected g;
    the actor's loss does not read it); returns the share of rows that kept their stored subgoal."""
    g, idx = correction.correct(batch["action"], batch["obs_seq"], batch["action_seq"], batch["length"])
    batch.set("action", g)
    return (idx == 0).float().mean().item()


def manager_update(
    losses, opts, batch: TensorDict, q_weight: float | None, tau: float, where: str
) -> dict[str, float]:
    """One critic step, one actor step with the −Q term weighted by ``q_weight`` (None: no actor step), and the
    target networks' Polyak step."""
    man = losses.manager
    q_loss, q_meta = man.value_loss(batch)
    out = {"loss_manager_critic": check_loss("loss_manager_critic", q_loss.item(), where)}
    if "reachability_hinge" in q_meta:  # the reward form: H of the stored subgoals, in the critic's target
        out["reachability_hinge"] = check_loss(
            "reachability_hinge", q_meta["reachability_hinge"].item(), where
        )
    opts["man_critic"].zero_grad(set_to_none=True)
    q_loss.backward()
    check_grads("loss_manager_critic", man.critic_parameters(), where)
    opts["man_critic"].step()
    if q_weight is not None:
        a_loss, meta = man.actor_loss(batch, q_weight)
        values = torch.stack([a_loss.detach(), meta["adjacency_hinge"], meta["reachability_hinge"]]).tolist()
        for name, v in zip(("loss_manager_actor", "adjacency_hinge", "reachability_hinge"), values):
            out.setdefault(name, check_loss(name, v, where))
        opts["man_actor"].zero_grad(set_to_none=True)
        a_loss.backward()
        check_grads("loss_manager_actor", man.actor_parameters(), where)
        opts["man_actor"].step()
    man.update_targets(tau)
    return out


_CTRL_TERMS = ("loss_objective", "loss_critic", "loss_entropy", "shaping_reward", "demo_potential", "entropy")


def controller_update(losses, opts, batch: TensorDict, where: str) -> dict[str, float]:
    out = losses.controller(batch)
    loss = out["loss_objective"] + out["loss_critic"] + out["loss_entropy"]
    values = dict(zip(_CTRL_TERMS, torch.stack([out[k].detach() for k in _CTRL_TERMS]).tolist()))
    for name in _CTRL_TERMS:
        check_loss(name, values[name], where)
    opts["controller"].zero_grad(set_to_none=True)
    loss.backward()
    check_grads("controller loss", losses.controller.parameters(), where)
    opts["controller"].step()
    return {
        "loss_controller": values["loss_objective"] + values["loss_critic"] + values["loss_entropy"],
        "shaping_reward": values["shaping_reward"],
        "demo_potential": values["demo_potential"],
        "entropy": values["entropy"],
    }


# ---------------------------------------------------------------------------------------------- the loop
def train(cfg: Config, resume: bool = False) -> Path:
    """Train one agent; returns the run directory (config, metrics.csv, checkpoint, W&B run, curve.png).

    ``resume=True`` continues the run in ``cfg.run_dir`` from its latest checkpoint (see
    :func:`hrlfd.training.run_training`).
    """
    from hrlfd.data.demo import load_demo

    return run_training(cfg, resume, MazeTrainer, lambda path: load_demo(path, env_id=MAZE_ENV_ID), cfg.demo)


def _visit_frames(at: float, state: dict) -> int:
    """Frames of a stored visit entry; checkpoints before 0.1.0's release stored fractions (floats ≤ 1) of the run."""
    return round(at * state["config"]["frames"]) if isinstance(at, float) and at <= 1.0 else int(at)


class MazeTrainer(ResumableTrainer):
    """The training loop as an object whose whole state fits in a checkpoint.

    Phases: ``pretrain`` (adjacency exploration, uniform subgoals, random starts; then ψ is trained),
    ``main`` (warm-up, then manager TD3 + controller A2C updates, ψ retraining, evaluations), ``done``.
    After every collector batch — the one point where nothing is in flight but the carrier — the loop may
    checkpoint (every ``checkpoint_every`` frames, on SIGINT/SIGTERM); resuming rebuilds every object from the
    config, then loads networks, optimizers, buffers, graph, counters, RNG states and the collector's carrier
    and env state, so a resumed single-process run reproduces the uninterrupted one.
    """

    def __init__(self, cfg: Config, run_dir: Path, device: torch.device, demo) -> None:
        self.cfg, self.run_dir, self.device, self.demo = cfg, run_dir, device, demo
        self.agent = make_agent(cfg, device)
        self.losses = make_losses(cfg, self.agent, demo, device)
        self.opts = make_optimizers(cfg, self.losses)
        self.hl_rb = TensorDictReplayBuffer(
            storage=LazyTensorStorage(cfg.man_buffer, device=device), batch_size=cfg.man_batch
        )
        self.correction = (
            CellSubgoalCorrection(
                self.agent.ctrl_net, free_cells().to(device), MAZE_SHAPE, cfg.correction_refresh
            )
            if cfg.off_policy_correction
            else None
        )
        self.graph = AdjacencyGraph(cfg.k)
        if demo is not None and cfg.uses_demo and cfg.adj_demo_trajectory:
            self.graph.add_trajectory(demo.states[:, :2])
        self.eval_env = make_env(cfg, cfg.eval_episodes, cfg.seed + 100, device=device)
        self._init_loop_state("pretrain")
        self.phase_start, self.n_man_updates, self.episodes_since_eval = 0, 0, 0
        self.visits: list[tuple[int, torch.Tensor]] = []  # (frames, visit counts) at every evaluation

    # ------------------------------------------------------------------ state
    def buffers(self) -> dict[str, TensorDictReplayBuffer]:
        return {"hl_buffer": self.hl_rb}

    def extra_state(self) -> dict:
        return {
            "phase_start": self.phase_start,
            "n_man_updates": self.n_man_updates,
            "episodes_since_eval": self.episodes_since_eval,
            "visits": self.visits,
            "correction": None if self.correction is None else self.correction.state_dict(),
        }

    def load_extra_state(self, state: dict) -> None:
        self.phase_start, self.n_man_updates = state["phase_start"], state["n_man_updates"]
        self.episodes_since_eval = state["episodes_since_eval"]
        if self.correction is not None:
            self.correction.load_state_dict(state["correction"])
        self.visits = [(_visit_frames(at, state), counts) for at, counts in state["visits"]]

    # ------------------------------------------------------------------ pieces
    def _collector(self, pretrain: bool, total: int, seed: int, saved: dict | None):
        """The phase's TorchRL collector; ``saved`` continues the one of a checkpoint."""
        cfg = self.cfg

        def build(total: int, seed: int):
            env_fn = functools.partial(
                make_env, cfg, cfg.num_envs, seed, pretrain=pretrain, device=self.device
            )
            return make_collector(cfg, env_fn, self.agent.policy, total, seed)

        return self.resumed_collector(build, total, seed, self.frames - self.phase_start, saved)

    def run_eval(self) -> None:
        cfg, agent = self.cfg, self.agent
        check_params(self.modules(), f"frame {self.frames} (evaluation)")
        res = evaluate(self.eval_env, agent.eval_policy, cfg.max_steps)
        wall = self.wall_s()
        row = {
            "frames": self.frames,
            "wall_s": wall,
            "eval_reward": res.reward,
            "eval_success": res.success,
            "eval_steps": res.steps,
            "eval_success_steps": res.success_steps,
            "adjacency_accuracy": adjacency_accuracy(agent.anet, cfg.k, cfg.epsilon, self.device),
            "adjacency_cells": len(self.graph),
            "hl_buffer": len(self.hl_rb),
            **self.means.pop(),
        }
        self.logger.log(row)
        self.log_system(wall)
        counts = torch.zeros(MAZE_SHAPE)
        cells = res.paths[res.mask].round().long()
        counts.index_put_((cells[:, 0], cells[:, 1]), torch.ones(len(cells)), accumulate=True)
        self.visits.append((self.frames, counts))
        self.last_eval = {"paths": res.paths, "mask": res.mask}
        if self.bar is not None:
            self.bar.set_postfix(eval_reward=f"{res.reward:.2f}", fps=f"{row['frames'] / wall:.0f}")

    def _pretrain_batch(self, batch: TensorDict) -> None:
        batch = flat_batches(batch)
        self.frames += batch.numel()
        self.graph.add_batch(batch["next", "observation"], batch["collector", "traj_ids"])
        _advance(self.bar, batch.numel())

    def _main_batch(self, batch: TensorDict) -> None:
        cfg, agent, losses, opts = self.cfg, self.agent, self.losses, self.opts
        batch = flat_batches(batch).to(self.device)
        self.frames += batch.numel()
        _advance(self.bar, batch.numel())
        self.graph.add_batch(batch["next", "observation"], batch["collector", "traj_ids"])
        hl = high_level_transitions(batch, cfg.man_timeout_terminal)
        if hl.numel():
            self.hl_rb.extend(hl)
        done = batch["next", "done"].squeeze(-1)
        if done.any():
            self.means.add({"train_reward": batch["next", "episode_reward"][done].mean().item()})
        if len(self.hl_rb) >= max(cfg.warmup_transitions, 1):
            agent.gate.set_mode("noisy")
            where = f"frame {self.frames}"
            if cfg.ctrl_layout == "episode":  # HRAC: per episode, one A2C update, then its manager updates
                counts = batch["next", "replan"].squeeze(-1).sum(-1).tolist()
                parts = [(batch[i : i + 1], n) for i, n in enumerate(counts)]
            else:
                parts = [(batch, hl.numel())]
            for part, n_segments in parts:
                for _ in range(cfg.ctrl_updates_per_batch):
                    self.means.add(controller_update(losses, opts, part, f"{where} (controller update)"))
                if self.correction is not None:
                    self.correction.controller_updated(cfg.ctrl_updates_per_batch)
                self._manager_updates(round(n_segments * cfg.man_updates_per_transition), where)
        if cfg.adj_retrain_frames > 0 and self.graph.states_since_training >= cfg.adj_retrain_frames:
            self._train_adjacency(cfg.adj_epochs)
        if cfg.eval_every_episodes > 0:
            self.episodes_since_eval += int(done.sum())
            if self.episodes_since_eval >= cfg.eval_every_episodes:
                self.run_eval()
                self.episodes_since_eval %= cfg.eval_every_episodes
                self.next_eval = self.frames + cfg.eval_every  # (read by the final evaluation's test)
        elif self.frames >= self.next_eval:
            self.run_eval()
            while self.next_eval <= self.frames:
                self.next_eval += cfg.eval_every

    def _manager_updates(self, n: int, where: str) -> None:
        """``n`` TD3 iterations of the manager on fresh samples, with the actor schedule of the config."""
        cfg = self.cfg
        for _ in range(n):
            self.n_man_updates += 1
            sample = self.hl_rb.sample()
            if self.correction is not None:
                self.means.add({"correction_kept_stored": correct_subgoals(self.correction, sample)})
            if cfg.man_actor_schedule == "hrac":  # HRAC: −Q on iterations 0, d, 2d, … the hinges on all
                q_weight = 1.0 if (self.n_man_updates - 1) % cfg.man_actor_delay == 0 else 0.0
            else:
                q_weight = 1.0 if self.n_man_updates % cfg.man_actor_delay == 0 else None
            self.means.add(
                manager_update(
                    self.losses,
                    self.opts,
                    sample,
                    q_weight,
                    cfg.man_tau,
                    f"{where} (manager update {self.n_man_updates})",
                )
            )

    def _train_adjacency(self, epochs: int) -> None:
        cfg = self.cfg
        loss = train_adjacency(
            self.losses, self.opts["adjacency"], self.graph, epochs, cfg.adj_batch, self.device
        )
        self.means.add(
            {"loss_adjacency": check_loss("loss_adjacency", loss, f"frame {self.frames} (ψ training)")}
        )

    # ------------------------------------------------------------------ the loop
    def _run(self, saved: dict | None) -> None:
        from hrlfd.plots import plot_single_curve

        cfg, agent = self.cfg, self.agent
        if self.checkpoint_frames is None:
            self.checkpoint(None)  # frame 0: a resume target and a last good state from the start
        if self.phase == "pretrain":
            pre_frames = min(cfg.adj_init_frames, cfg.frames)
            if pre_frames > 0:
                if saved is None:
                    agent.gate.set_mode("uniform")
                collector = self._collector(True, pre_frames, cfg.seed + 200, saved)
                saved = None
                for batch in collector:
                    self._pretrain_batch(batch)
                    self._boundary(collector)
                collector.shutdown()
                self._train_adjacency(cfg.adj_init_epochs)
            self.phase, self.phase_start = "main", self.frames
            agent.gate.set_mode("uniform" if cfg.warmup_transitions > 0 else "noisy")
            self._boundary_at_phase_change()
        if self.phase == "main":
            remaining = cfg.frames - self.phase_start
            if remaining > 0:
                collector = self._collector(False, remaining, cfg.seed, saved)
                for batch in collector:
                    self._main_batch(batch)
                    self._boundary(collector)
                    collector.update_policy_weights_()
                collector.shutdown()
            if self.last_eval is None or self.frames > self.next_eval - cfg.eval_every:
                self.run_eval()
            self.final_checkpoint()

        # artefacts
        marks = [0.0, 0.5, 1.0]
        picked = [min(self.visits, key=lambda v: abs(v[0] / cfg.frames - f))[1] for f in marks]
        torch.save({"fractions": marks, "counts": torch.stack(picked)}, self.run_dir / "visits.pt")
        torch.save(self.last_eval, self.run_dir / "eval_paths.pt")
        plot_single_curve(self.run_dir)

    def _boundary_at_phase_change(self) -> None:
        """Between the phases nothing is in flight: a checkpoint here resumes straight into ``main``."""
        self._boundary(None)


def load_agent(run_dir: Path, device="cpu") -> tuple[Config, SimpleNamespace]:
    """Rebuild the agent of a run from its latest checkpoint (used by ``hrlfd eval``)."""
    path = checkpoint_path(Path(run_dir))
    if path is None:
        raise HrlfdError(f"'{run_dir}' has no checkpoint")
    state = load_state(path / STATE_FILE, map_location=device)  # weights_only: refuses a pickle with code
    cfg = Config(
        **{k: v for k, v in state["config"].items() if k in {f.name for f in dataclasses.fields(Config)}}
    )
    agent = make_agent(cfg, torch.device(device))
    agent.policy.load_state_dict(state["modules"]["policy"])
    agent.anet.load_state_dict(state["modules"]["adjacency_network"])
    return cfg, agent


def _checkpoint_eval(run_dir: Path, episodes: int, seed: int | None):
    """A run's agent, its config and an evaluation env of ``episodes`` mazes seeded ``seed`` (default: the run's
    evaluation seed); torch is seeded the same, because the controller samples its actions."""
    cfg, agent = load_agent(run_dir)
    seed = (cfg.seed + 100) if seed is None else seed
    env = make_env(cfg, episodes, seed)
    torch.manual_seed(seed)
    return cfg, agent, env


def evaluate_run(run_dir: Path, episodes: int = 50, seed: int | None = None) -> dict[str, float]:
    cfg, agent, env = _checkpoint_eval(run_dir, episodes, seed)
    res = evaluate(env, agent.eval_policy, cfg.max_steps)
    return {
        "eval_reward": res.reward,
        "eval_success": res.success,
        "eval_steps": res.steps,
        "eval_success_steps": res.success_steps,
    }


def rollout_run(run_dir: Path, episodes: int = 50, seed: int | None = None):
    """``episodes`` evaluation episodes of a run's checkpoint, whole (for ``hrlfd demo extract``)."""
    from hrlfd.data.extract import RolloutInfo

    cfg, agent, env = _checkpoint_eval(run_dir, episodes, seed)
    td = rollout_episodes(env, agent.eval_policy, cfg.max_steps)
    return td, RolloutInfo(MAZE_ENV_ID, "absolute", has_success=True, source=str(run_dir))


def _advance(bar, n: int) -> None:
    if bar is not None:
        bar.update(n)


__all__ = [
    "RECIPE",
    "Config",
    "MazeTrainer",
    "evaluate_run",
    "load_agent",
    "make_agent",
    "make_env",
    "make_losses",
    "rollout_run",
    "train",
]
