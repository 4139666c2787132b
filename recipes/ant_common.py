"""The continuous two-level agent of HRAC / HRLfD-RbRS on the MuJoCo Ant tasks, shared by two recipes.

``recipes/ant_maze.py`` and ``recipes/ant_gather.py`` are this module with their task's defaults. The agent
(algorithm.md §1, §2, §3, §8):

* a TD3 manager proposing a relative subgoal g ∈ [−10, 10]² every k = 10 steps from (s, G) (Gather: s only),
  explored with N(0, 1) noise; its k-step transitions are relabelled by HIRO's off-policy correction
  (:mod:`hrlfd.modules.correction`) and its actor carries HRAC's adjacency hinge (η₂) and the paper's
  reachability hinge (η₁) (:class:`hrlfd.losses.ManagerLoss`);
* a TD3 controller acting on (s̄, g) — s̄ the state with x, y zeroed — with ±30 actions, N(0, 1) exploration
  noise and the intrinsic reward −‖φ(s) + g − φ(s')‖, plus the similarity shaping λF^D in its TD target
  (:class:`hrlfd.losses.controller_td3.ControllerTD3Loss`);
* the adjacency network ψ on rounded (x, y) cells, retrained every 50 000 frames (HRAC's trajectory buffer).

Both levels update as HRAC does per 500-step episode (500 controller and 50 manager iterations), here spread over
the collector batches: ``ctrl_updates_per_frame`` = 1 and ``man_updates_per_frame`` = 1/10.

HRAC quirks (algorithm.md §1.11): the controller stores the subgoal it acted on (the clean form of Q1);
``inner_dones`` ends bootstrapping at the last step of each segment (the intended form of Q2);
``time_limit_terminal`` (default, Q3) treats the 500-step time-out as terminal in both levels; the adjacency hinge is
on from the first update with an untrained ψ (Q4).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace
from typing import TYPE_CHECKING, Any, ClassVar

import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule, TensorDictSequential
from torchrl.data import Bounded, LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs import Compose, RewardSum, TransformedEnv
from torchrl.modules import AdditiveGaussianModule

from hrlfd.checkpoint import STATE_FILE, checkpoint_path, load_state
from hrlfd.config import apply_algo_preset, require, require_ranges, require_run_keys
from hrlfd.data.adjacency import AdjacencyGraph
from hrlfd.envs.ant_batch import AntGatherBatchEnv, AntMazeBatchEnv
from hrlfd.envs.ant_gather import ANT_GATHER_ENV_ID, ANT_GATHER_OBS_DIM
from hrlfd.envs.ant_maze import ANT_MAZE_ENV_ID, ANT_MAZE_OBS_DIM
from hrlfd.envs.ant_model import CTRL_LIMIT, N_ACTUATORS
from hrlfd.errors import HrlfdError
from hrlfd.evaluate import evaluate, rollout_episodes
from hrlfd.losses.adjacency import AdjacencyLoss
from hrlfd.losses.controller_td3 import ControllerTD3Loss
from hrlfd.losses.manager import ManagerLoss
from hrlfd.modules.correction import off_policy_subgoal_correction
from hrlfd.modules.hierarchical import ManagerStep
from hrlfd.modules.masking import MaskedObservation
from hrlfd.modules.networks import AdjacencyNetwork, ScaledInput, ScaledSquash, mlp
from hrlfd.modules.similarity import SimilarityPotential
from hrlfd.numerics import check_grads, check_loss, check_params
from hrlfd.run_logging import LOGGERS
from hrlfd.runs import DEVICES
from hrlfd.training import ResumableTrainer, adam, run_training, train_adjacency
from hrlfd.training import make_collector as make_loop_collector
from hrlfd.transforms.subgoal import IntrinsicReward, SegmentAggregator, SubgoalTransition

if TYPE_CHECKING:
    from hrlfd.data.demo import Demonstration


# ---------------------------------------------------------------------------------------------- the tasks
@dataclass(frozen=True)
class AntTask:
    """What differs between the tasks of the continuous agent: env, widths, goal space, what the manager sees.

    The defaults are the Ant tasks'; :class:`hrlfd.recipes.metaworld_common.MetaWorldTask` overrides them (goal =
    hand xyz, 4 actions in ±1, nothing masked, success from the env).

    Attributes:
        goal_dim: d of the goal space φ(s) = s[:d] (Ant: x, y).
        action_dim, action_limit: the controller's actions, in [−limit, limit].
        n_masked: leading state dims the controller is blind to (HRAC's no-xy: 2; 0 = it sees the full state).
        cell_size: the adjacency graph's cells are round(φ(s) / cell_size); ψ reads φ / cell_size.
        eval_seed_offset: the evaluation env is seeded ``seed + eval_seed_offset``.
    """

    name: str
    env_id: str
    obs_dim: int
    has_goal: bool  # Ant Maze: the manager sees (s, G); Ant Gather: s only (goal_dim = 0)
    goal_dim: int = 2
    action_dim: int = N_ACTUATORS
    action_limit: float = float(CTRL_LIMIT)
    n_masked: int = 2
    cell_size: float = 1.0
    eval_seed_offset: int = 100

    @property
    def has_success(self) -> bool:
        """Whether evaluation reports a success rate (Ant Maze: reaching G; Ant Gather: no, the return)."""
        return self.has_goal

    def register_validators(self) -> None:
        """Make this task's demo checks known to :data:`hrlfd.data.demo.ENV_VALIDATORS` (lazily)."""
        from hrlfd.data.ant_demos import register_ant_validators

        register_ant_validators()

    def base_env(self, cfg: AntConfig, batch: int, seed: int, evaluate: bool = False):
        if self.has_goal:
            return AntMazeBatchEnv(
                batch,
                evaluate=evaluate,
                terminate_on_success=evaluate,  # HRAC's evaluation stops an episode at its first success
                max_episode_steps=cfg.max_steps,
                nthread=cfg.nthread,
                seed=seed,
            )
        return AntGatherBatchEnv(batch, max_episode_steps=cfg.max_steps, nthread=cfg.nthread, seed=seed)

    @property
    def manager_keys(self) -> list[str]:
        return ["observation", "desired_goal"] if self.has_goal else ["observation"]


TASKS = {
    "ant_maze": AntTask("ant_maze", ANT_MAZE_ENV_ID, ANT_MAZE_OBS_DIM, True),
    "ant_gather": AntTask("ant_gather", ANT_GATHER_ENV_ID, ANT_GATHER_OBS_DIM, False),
}


@dataclass
class AntConfig:
    """Every knob of the Ant recipes (HRAC's table 1.10 defaults); ``None`` coefficients come from ``algo``."""

    #: What a key added after a run was saved means for that run: resuming or rebuilding it for evaluation fills
    #: these into a saved config that lacks them, so an older run goes on as it was trained.
    SAVED_DEFAULTS: ClassVar[dict[str, Any]] = {"ctrl_critic_layer_norm": False}

    recipe: str = "ant_maze"
    algo: str = "rbrs"  # hrl0 | hrac | hrl_rs | rbrs
    seed: int = 0
    frames: int = 5_000_000
    demo: str | None = None  # path of an hrlfd demo of the task (no Ant demo ships); needed by hrl_rs / rbrs
    device: str = "auto"  # auto | cpu | cuda | cuda:N
    logger: str = "wandb"  # wandb (offline) | csv | none
    wandb_mode: str = "offline"
    project: str = "hrlfd"
    run_dir: str | None = None
    progress: bool = True
    threads: int = 1
    # collection
    num_envs: int = 4
    rollout_len: int = 50  # frames per batch = num_envs · rollout_len (· num_workers)
    num_workers: int = 0  # > 0: TorchRL MultiSyncCollector over that many processes
    nthread: int = 1  # MuJoCo batch threads (the caller's included)
    k: int = 10  # manager_propose_freq
    max_steps: int = 500
    # the three terms (None: from the algo preset)
    eta_adjacency: float | None = None  # η₂
    eta_reachability: float | None = None  # η₁
    shaping: float | None = None  # λ
    m: float = 10.0  # reachability radius in steps; c = m / k
    epsilon: float = 1.1  # ε_k = (r_margin_pos + r_margin_neg) / 2
    sim_sigma_s: float = 1.0  # Φ: kernel width on φ(s) = (x, y)
    sim_sigma_g: float = 2.0  # Φ: kernel width on the relative subgoal
    sim_sigma_a: float = 15.0  # Φ: kernel width on the ±30 actions
    sim_subgoal_weight: float = 2.0  # w > 1 weighs the subgoal more (paper)
    sim_use_actions: bool = True  # False: Φ ignores actions (also when the demo has none)
    ctrl_lookahead_correction: bool = True  # actor maximises Q + λΦ (Wiewiora 2003)
    # manager (TD3, relative subgoals)
    subgoal_scale: float = 10.0
    man_lr_actor: float = 1e-4
    man_lr_critic: float = 1e-3
    man_weight_decay: float = 1e-4
    man_gamma: float = 0.99
    man_tau: float = 0.005
    man_batch: int = 128
    man_buffer: int = 200_000
    man_noise: float = 1.0
    man_policy_noise: float = 0.2
    man_noise_clip: float = 0.5
    man_rew_scale: float = 0.1
    man_updates_per_frame: float = 0.1  # 1 / train_manager_freq
    man_candidates: int = 10  # Gaussian candidates of the off-policy correction (+ stored g + Δ)
    off_policy_correction: bool = True
    correction_precision: str = (
        "float32"  # float32 | bfloat16 (the candidates' controller forward, ≈4× faster)
    )
    # controller (TD3 on (s̄, g))
    ctrl_lr_actor: float = 1e-4
    ctrl_lr_critic: float = 1e-3
    ctrl_weight_decay: float = 1e-4
    ctrl_gamma: float = 0.95
    ctrl_tau: float = 0.005
    ctrl_batch: int = 128
    ctrl_buffer: int = 200_000
    ctrl_noise: float = 1.0
    ctrl_policy_noise: float = 0.2
    ctrl_noise_clip: float = 0.5
    ctrl_rew_scale: float = 1.0
    ctrl_updates_per_frame: float = 1.0
    inner_dones: bool = False
    time_limit_terminal: bool = True  # HRAC Q3: the time-out is terminal in both buffers
    learning_starts: int = 500  # frames before the first update (HRAC: after the first episode)
    # adjacency network
    adj_retrain_frames: int = 50_000  # traj_buffer_size
    adj_first_frames: int = 0  # > 0: an extra first ψ round once the run passes this frame (0: none, HRAC)
    adj_epochs: int = 25
    adj_lr: float = 2e-4
    adj_batch: int = 64
    adj_margin_pos: float = 1.0
    adj_margin_neg: float = 1.2
    adj_capacity: int = 1500
    adj_max_pairs: int | None = None  # pairs per ψ epoch (None: all of them, HRAC)
    subgoal_input_norm: bool = False  # networks read g/σ instead of g (False: raw, as HRAC)
    ctrl_critic_layer_norm: bool = False  # LayerNorm in the controller's critics (False: HRAC's plain MLPs)
    adj_demo_trajectory: bool = True  # the demo's own trajectory labels k-step adjacency too (when used)
    hidden: int = 300
    # evaluation
    eval_every: int = 5_000
    eval_episodes: int = 5
    # checkpoints (also written at frame 0, at the end and on SIGINT/SIGTERM)
    checkpoint_every: int = 50_000  # frames; 0 = only those

    @property
    def task(self) -> AntTask:
        return self.known_tasks()[self.recipe]

    def known_tasks(self) -> dict[str, AntTask]:
        """The tasks this config family can run (subclasses for other envs return theirs)."""
        return TASKS

    @property
    def eval_steps(self) -> int:
        """Length of an evaluation episode (Ant: the training horizon)."""
        return self.max_steps

    @property
    def uses_demo(self) -> bool:
        """True when a demonstration term is on (η₁ > 0 or λ > 0)."""
        return bool(self.eta_reachability) or bool(self.shaping)

    def validate(self) -> None:
        apply_algo_preset(self)
        require(
            self.correction_precision in ("float32", "bfloat16"),
            f"correction_precision must be float32 or bfloat16, got {self.correction_precision!r}",
        )
        tasks = self.known_tasks()
        require(self.recipe in tasks, f"unknown recipe {self.recipe!r}; expected one of {', '.join(tasks)}")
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
                "ctrl_noise",
                "man_policy_noise",
                "ctrl_policy_noise",
                "man_noise_clip",
                "ctrl_noise_clip",
                "man_weight_decay",
                "ctrl_weight_decay",
                "man_updates_per_frame",
                "ctrl_updates_per_frame",
                "man_rew_scale",
                "ctrl_rew_scale",
                "num_workers",
            ),
        )
        require_ranges(
            self,
            positive=(
                "epsilon",
                "subgoal_scale",
                "sim_sigma_s",
                "sim_sigma_g",
                "sim_sigma_a",
                "man_lr_actor",
                "man_lr_critic",
                "ctrl_lr_actor",
                "ctrl_lr_critic",
                "adj_lr",
            ),
        )
        require_ranges(
            self,
            at_least_one=(
                "num_envs",
                "rollout_len",
                "nthread",
                "max_steps",
                "man_batch",
                "man_buffer",
                "ctrl_batch",
                "ctrl_buffer",
                "adj_batch",
                "adj_capacity",
                "eval_every",
                "eval_episodes",
                "threads",
                "hidden",
            ),
        )
        require_ranges(
            self,
            unit_interval=(
                "man_gamma",
                "ctrl_gamma",
                "man_tau",
                "ctrl_tau",
            ),
        )
        require(self.sim_subgoal_weight >= 0, "sim_subgoal_weight must be ≥ 0")
        require(self.man_candidates >= 0, f"man_candidates must be ≥ 0, got {self.man_candidates}")
        require(self.learning_starts >= 0, "learning_starts must be ≥ 0")
        require(
            self.adj_retrain_frames >= 0 and self.adj_first_frames >= 0 and self.adj_epochs >= 0,
            "adjacency schedule (adj_retrain_frames, adj_first_frames, adj_epochs) must be ≥ 0",
        )
        require(
            self.adj_max_pairs is None or self.adj_max_pairs >= 1,
            f"adj_max_pairs must be ≥ 1 (or null: every pair), got {self.adj_max_pairs}",
        )
        require_run_keys(self, LOGGERS, DEVICES)
        if self.uses_demo:
            require(self.demo is not None, f"algo={self.algo} uses the demonstration: set demo=<path>")


# ---------------------------------------------------------------------------------------------- factories
def make_env(cfg: AntConfig, batch: int, seed: int, *, evaluate: bool = False) -> TransformedEnv:
    """Batched Ant task (on the CPU: MuJoCo) + the two-level transforms with relative subgoals."""
    task = cfg.task
    return TransformedEnv(
        task.base_env(cfg, batch, seed, evaluate),
        Compose(
            SubgoalTransition(cfg.k, task.goal_dim, relative=True),
            IntrinsicReward("distance", task.goal_dim, relative=True, scale=cfg.ctrl_rew_scale),
            SegmentAggregator(
                cfg.k, task.obs_dim, (task.action_dim,), goal_dim=task.goal_dim, action_dtype=torch.float32
            ),
            RewardSum(in_keys=["reward"]),
        ),
    )


def make_agent(cfg: AntConfig, device: torch.device) -> SimpleNamespace:
    """Manager actor/critics, controller actor/critics (blind to the first ``task.n_masked`` dims: Ant x, y), ψ and
    the two hierarchical policies. ``agent.psi`` is ψ on goal-space points (ψ(φ / cell_size)), for the hinges."""
    task, h = cfg.task, cfg.hidden
    d, n_act = task.goal_dim, task.action_dim
    man_in = task.obs_dim + (d if task.has_goal else 0)
    s = torch.full((d,), cfg.subgoal_scale)
    a_max = torch.full((n_act,), float(task.action_limit))
    manager = TensorDictModule(
        ScaledSquash(mlp(man_in, d, h), -s, s, "tanh"), in_keys=task.manager_keys, out_keys=["action"]
    )

    def goal_input(net: torch.nn.Module, index: int) -> torch.nn.Module:
        """The subgoal input at ``index`` as g/σ when ``subgoal_input_norm`` (Meta-World), raw as HRAC else."""
        return ScaledInput(net, s, 1, first=index) if cfg.subgoal_input_norm else net

    man_critics = [goal_input(mlp(man_in + d, 1, h), len(task.manager_keys)) for _ in range(2)]
    masked = task.n_masked
    ctrl_actor = MaskedObservation(
        goal_input(ScaledSquash(mlp(task.obs_dim + d, n_act, h), -a_max, a_max, "tanh"), 1), masked
    )
    ctrl_critics = [
        MaskedObservation(
            goal_input(mlp(task.obs_dim + d + n_act, 1, h, layer_norm=cfg.ctrl_critic_layer_norm), 1), masked
        )
        for _ in range(2)
    ]
    controller = TensorDictModule(ctrl_actor, in_keys=["observation", "subgoal"], out_keys=["action"])
    action_spec = Bounded(low=-a_max, high=a_max, shape=(n_act,))
    noise = AdditiveGaussianModule(
        action_spec, sigma_init=cfg.ctrl_noise, sigma_end=cfg.ctrl_noise, annealing_num_steps=1
    )
    gate = ManagerStep(manager, low=-s, high=s, relative=True, noise_std=cfg.man_noise, mode="noisy")
    eval_gate = ManagerStep(manager, low=-s, high=s, relative=True, mode="deterministic")
    anet = AdjacencyNetwork(d)
    psi = anet if task.cell_size == 1.0 else ScaledInput(anet, task.cell_size, 1)
    agent = SimpleNamespace(
        manager=manager,
        man_critics=man_critics,
        ctrl_actor=ctrl_actor,
        ctrl_critics=ctrl_critics,
        controller=controller,
        anet=anet,
        psi=psi,
        gate=gate,
        policy=TensorDictSequential(gate, controller, noise),
        eval_policy=TensorDictSequential(eval_gate, controller),
        subgoal_scale=s,
    )
    for mod in (manager, *man_critics, *ctrl_critics, controller, psi, agent.policy, agent.eval_policy):
        mod.to(device)
    return agent


def make_losses(cfg: AntConfig, agent: SimpleNamespace, demo, device) -> SimpleNamespace:
    task, s = cfg.task, agent.subgoal_scale
    man = ManagerLoss(
        agent.manager.module,
        agent.man_critics,
        adjacency_network=agent.psi,
        demo_goals=None if demo is None or not cfg.eta_reachability else demo.states[:, : task.goal_dim],
        eta_adjacency=cfg.eta_adjacency,
        eta_reachability=cfg.eta_reachability,
        epsilon=cfg.epsilon,
        reach_c=cfg.m / cfg.k,
        relative=True,
        goal_dim=task.goal_dim,
        input_keys=task.manager_keys,
        action_low=-s,
        action_high=s,
        gamma=cfg.man_gamma,
        policy_noise=cfg.man_policy_noise,
        noise_clip=cfg.man_noise_clip,
        loss_function="smooth_l1",
    )
    potential = None
    if demo is not None and cfg.shaping > 0:
        potential = SimilarityPotential(
            demo.states,
            demo.subgoals,
            demo.actions if cfg.sim_use_actions else None,
            sigma_s=cfg.sim_sigma_s,
            sigma_g=cfg.sim_sigma_g,
            sigma_a=cfg.sim_sigma_a,
            subgoal_weight=cfg.sim_subgoal_weight,
        )
    a_max = torch.full((task.action_dim,), float(task.action_limit))
    ctrl = ControllerTD3Loss(
        agent.ctrl_actor,
        agent.ctrl_critics,
        potential=potential,
        shaping_coef=cfg.shaping,
        inner_dones=cfg.inner_dones,
        lookahead_correction=cfg.ctrl_lookahead_correction,
        action_low=-a_max,
        action_high=a_max,
        gamma=cfg.ctrl_gamma,
        policy_noise=cfg.ctrl_policy_noise,
        noise_clip=cfg.ctrl_noise_clip,
        loss_function="smooth_l1",
    )
    if cfg.time_limit_terminal:
        man.set_keys(terminated="done")
        ctrl.set_keys(terminated="done")
    adj = AdjacencyLoss(agent.anet, margin_pos=cfg.adj_margin_pos, margin_neg=cfg.adj_margin_neg)
    return SimpleNamespace(manager=man.to(device), controller=ctrl.to(device), adjacency=adj)


def make_optimizers(cfg: AntConfig, losses: SimpleNamespace) -> dict[str, torch.optim.Optimizer]:
    """Adam everywhere; weight decay 1e-4 on both levels' critics only (HRAC)."""
    man, ctrl = losses.manager, losses.controller
    return {
        "man_actor": adam(man.actor_parameters(), lr=cfg.man_lr_actor),
        "man_critic": adam(man.critic_parameters(), lr=cfg.man_lr_critic, weight_decay=cfg.man_weight_decay),
        "ctrl_actor": adam(ctrl.actor_parameters(), lr=cfg.ctrl_lr_actor),
        "ctrl_critic": adam(
            ctrl.critic_parameters(), lr=cfg.ctrl_lr_critic, weight_decay=cfg.ctrl_weight_decay
        ),
        "adjacency": adam(losses.adjacency.parameters(), lr=cfg.adj_lr),
    }


def make_collector(
    cfg: AntConfig,
    env_fn: Callable[[], TransformedEnv],
    policy,
    total_frames: int,
    device: torch.device,
    seed: int,
):
    """A TorchRL ``Collector`` in this process (its env steps N ants at once and checkpoints exactly), or with
    ``num_workers > 0`` a ``MultiSyncCollector`` over that many processes, each with its own batched env;
    ``update_policy_weights_`` then ships both levels' weights and the manager's mode buffer to every worker, and
    ``set_seed`` gives the workers distinct env seeds. The env lives on the CPU (MuJoCo); on CUDA the policy runs
    and the batches are stored on the GPU."""
    kwargs = (
        {}
        if device.type == "cpu"
        else {"env_device": "cpu", "policy_device": device, "storing_device": device}
    )
    return make_loop_collector(
        env_fn,
        policy,
        frames_per_batch=cfg.num_envs * cfg.rollout_len,
        total_frames=total_frames,
        num_workers=cfg.num_workers,
        seed=seed,
        **kwargs,
    )


def make_buffers(cfg: AntConfig, device: torch.device) -> dict[str, TensorDictReplayBuffer]:
    """Low-level (every step) and high-level (every segment) buffers, uniform sampling with replacement."""
    return {
        "ll_buffer": TensorDictReplayBuffer(
            storage=LazyTensorStorage(cfg.ctrl_buffer, device=device), batch_size=cfg.ctrl_batch
        ),
        "hl_buffer": TensorDictReplayBuffer(
            storage=LazyTensorStorage(cfg.man_buffer, device=device), batch_size=cfg.man_batch
        ),
    }


LOW_LEVEL_KEYS = [
    "observation",
    "subgoal",
    "action",
    ("next", "observation"),
    ("next", "subgoal"),
    ("next", "intrinsic_reward"),
    ("next", "done"),
    ("next", "terminated"),
    ("next", "replan"),
]


def segment_end_miss(batch: TensorDict, scale: float) -> torch.Tensor:
    r"""How far each finished segment ended from the manager's target, in goal units:
    :math:`\lVert \phi(s_{kt}) + g_{kt} - \phi(s_{k(t+1)}) \rVert` = −r^l / scale at the steps that close a
    segment (``("next", "replan")``: every k-th step and the episode's last). A diagnostic of the controller."""
    end = batch["next", "replan"].reshape(-1)
    return -batch["next", "intrinsic_reward"].reshape(-1)[end] / scale


def low_level_transitions(batch: TensorDict) -> TensorDict:
    """Every row of a collector batch as a controller transition (s, g, a, r^l, s', g', flags), flattened."""
    return batch.select(*LOW_LEVEL_KEYS).reshape(-1)


def high_level_transitions(batch: TensorDict, task: AntTask, reward_scale: float) -> TensorDict:
    """The rows that end a segment as manager transitions (s, [G], g, R·scale, s', [G], done, obs/action seq)."""
    rows = batch[batch["next", "replan"].squeeze(-1)]
    seg = rows["next", "segment"]
    data = {
        "observation": seg["observation"],
        "action": seg["subgoal"],
        "obs_seq": seg["obs_seq"],
        "action_seq": seg["action_seq"],
        "length": seg["length"],
        ("next", "observation"): rows["next", "observation"],
        ("next", "reward"): seg["reward"] * reward_scale,
        ("next", "done"): rows["next", "done"],
        ("next", "terminated"): rows["next", "terminated"],
    }
    if task.has_goal:
        data["desired_goal"] = rows["desired_goal"]
        data[("next", "desired_goal")] = rows["next", "desired_goal"]
    return TensorDict(data, batch_size=rows.batch_size)


# ---------------------------------------------------------------------------------------------- updates
def _step(opt: torch.optim.Optimizer, loss: torch.Tensor, params, name: str, where: str) -> None:
    opt.zero_grad(set_to_none=True)
    loss.backward()
    check_grads(name, params, where)
    opt.step()


def controller_update(losses, opts, batch: TensorDict, tau: float, where: str) -> dict[str, float]:
    """One TD3 iteration of the controller: critic step, actor step (no delay), Polyak τ_l."""
    ctrl = losses.controller
    q_loss, meta = ctrl.value_loss(batch)
    _step(opts["ctrl_critic"], q_loss, ctrl.critic_parameters(), "loss_controller_critic", where)
    a_loss, _ = ctrl.actor_loss(batch)
    _step(opts["ctrl_actor"], a_loss, ctrl.actor_parameters(), "loss_controller_actor", where)
    ctrl.update_targets(tau)
    names = (
        "loss_controller_critic",
        "loss_controller_actor",
        "shaping_reward",
        "demo_potential",
        "controller_q",
    )
    values = torch.stack(
        [q_loss.detach(), a_loss.detach(), meta["shaping_reward"], meta["demo_potential"], meta["pred_value"]]
    )
    return {n: check_loss(n, v, where) for n, v in zip(names, values.tolist())}


def manager_update(losses, opts, batch: TensorDict, cfg: AntConfig, where: str) -> dict[str, float]:
    """One TD3 iteration of the manager on an off-policy-corrected batch (the corrected g is used by the critic)."""
    man = losses.manager
    kept = torch.ones(())
    if cfg.off_policy_correction:
        g, idx = off_policy_subgoal_correction(
            losses.controller.actor,
            batch["action"],
            batch["obs_seq"],
            batch["action_seq"],
            batch["length"],
            batch["next", "observation"],
            n_samples=cfg.man_candidates,
            scale=cfg.subgoal_scale,
            goal_dim=cfg.task.goal_dim,
            precision=getattr(torch, cfg.correction_precision),
        )
        batch.set("action", g)
        kept = (idx == 0).float().mean()
    q_loss, _ = man.value_loss(batch)
    _step(opts["man_critic"], q_loss, man.critic_parameters(), "loss_manager_critic", where)
    a_loss, meta = man.actor_loss(batch)
    _step(opts["man_actor"], a_loss, man.actor_parameters(), "loss_manager_actor", where)
    man.update_targets(cfg.man_tau)
    names = ("loss_manager_critic", "loss_manager_actor", "adjacency_hinge", "reachability_hinge")
    values = torch.stack(
        [q_loss.detach(), a_loss.detach(), meta["adjacency_hinge"], meta["reachability_hinge"]]
    ).tolist()
    out = {n: check_loss(n, v, where) for n, v in zip(names, values)}
    out["correction_kept_stored"] = float(kept)
    return out


def n_updates(frames_before: int, frames_after: int, start: int, rate: float) -> int:
    """Updates owed for the frames (frames_before, frames_after] past ``start`` at ``rate`` per frame (exact in
    frame counts, so a resumed run owes what the uninterrupted one did)."""
    f0, f1 = max(frames_before - start, 0), max(frames_after - start, 0)
    return math.floor(f1 * rate + 1e-9) - math.floor(f0 * rate + 1e-9)


def adjacency_round_due(cfg: AntConfig, frames_before: int, frames_after: int, states_since: int) -> bool:
    """Whether a ψ round follows the batch that took the run from ``frames_before`` to ``frames_after`` frames.

    HRAC trains ψ whenever its trajectory buffer holds ``adj_retrain_frames`` new states (first at 50k frames, with
    the hinges acting through an untrained ψ until then, Q4). ``adj_first_frames`` > 0 adds one round when the run
    first passes that frame, so that the hinges see a trained ψ early; the count restarts there. Frame counts
    only, so a resumed run trains ψ where the uninterrupted one did.
    """
    first = cfg.adj_first_frames
    if first > 0 and frames_before < first <= frames_after:
        return True
    return cfg.adj_retrain_frames > 0 and states_since >= cfg.adj_retrain_frames


# ---------------------------------------------------------------------------------------------- the loop
class AntTrainer(ResumableTrainer):
    """The training loop as an object whose whole state fits in a checkpoint (the Maze recipe's pattern).

    After every collector batch the loop may checkpoint (every ``checkpoint_every`` frames, on SIGINT/SIGTERM):
    networks and targets, optimizers, both replay buffers, the adjacency graph, counters, RNG states, the
    collector's carrier and the Ant envs' MuJoCo state, so a resumed run reproduces the uninterrupted one.
    """

    def __init__(self, cfg: AntConfig, run_dir: Path, device: torch.device, demo) -> None:
        self.cfg, self.run_dir, self.device, self.demo = cfg, run_dir, device, demo
        self.task = cfg.task
        self.agent = make_agent(cfg, device)
        self.losses = make_losses(cfg, self.agent, demo, device)
        self.opts = make_optimizers(cfg, self.losses)
        self.rbs = make_buffers(cfg, device)
        self.graph = AdjacencyGraph(cfg.k, self.task.goal_dim, capacity=cfg.adj_capacity)
        if demo is not None and cfg.uses_demo and cfg.adj_demo_trajectory:
            self.graph.add_trajectory(self.cells(demo.states))
        self.eval_env = make_env(cfg, cfg.eval_episodes, cfg.seed + self.task.eval_seed_offset, evaluate=True)
        self._init_loop_state("main")

    def cells(self, states: torch.Tensor) -> torch.Tensor:
        """φ(s) / cell_size: the adjacency graph's coordinates (Ant: x, y as they are)."""
        phi = states[..., : self.task.goal_dim]
        return phi if self.task.cell_size == 1.0 else phi / self.task.cell_size

    # ------------------------------------------------------------------ state
    def buffers(self) -> dict[str, TensorDictReplayBuffer]:
        return self.rbs

    # ------------------------------------------------------------------ pieces
    def _collector(self, saved: dict | None):
        """The run's collector; ``saved`` continues the one of a checkpoint (exactly in this process; with
        workers the in-flight episodes restart on fresh env seeds)."""
        cfg = self.cfg

        def build(total: int, seed: int):
            env_fn = functools.partial(make_env, cfg, cfg.num_envs, seed)
            return make_collector(cfg, env_fn, self.agent.policy, total, self.device, seed)

        return self.resumed_collector(build, cfg.frames, cfg.seed, self.frames, saved)

    def run_eval(self) -> None:
        cfg = self.cfg
        check_params(self.modules(), f"frame {self.frames} (evaluation)")
        res = evaluate(self.eval_env, self.agent.eval_policy, cfg.eval_steps, goal_dim=self.task.goal_dim)
        wall = self.wall_s()
        nan = float("nan")  # Gather: the metric is the return
        success, success_steps = (res.success, res.success_steps) if self.task.has_success else (nan, nan)
        row = {
            "frames": self.frames,
            "wall_s": wall,
            "eval_reward": res.reward,
            "eval_success": success,
            "eval_steps": res.steps,
            "eval_success_steps": success_steps,
            "adjacency_cells": len(self.graph),
            "ll_buffer": len(self.rbs["ll_buffer"]),
            "hl_buffer": len(self.rbs["hl_buffer"]),
            **self.means.pop(),
        }
        self.logger.log(row)
        self.log_system(wall)
        if getattr(cfg, "video", False):
            self.record_video()
        self.last_eval = {"paths": res.paths, "mask": res.mask}
        if self.bar is not None:
            self.bar.set_postfix(eval_reward=f"{res.reward:.2f}", fps=f"{self.frames / wall:.0f}")

    def record_video(self) -> None:
        """One evaluation episode (the evaluation env's seed), rendered: ``videos/eval_<frames>.gif`` + W&B."""
        from hrlfd.video import record_episode, save_gif

        cfg, task = self.cfg, self.task
        env = make_env(cfg, 1, cfg.seed + task.eval_seed_offset, evaluate=True)
        frames = task.video_frames(env, cfg)
        try:
            video, ret, reached = record_episode(env, self.agent.eval_policy, cfg.eval_steps, frames)
        finally:
            frames.close()
            env.close()
        path = save_gif(video, self.run_dir / "videos" / f"eval_{self.frames:09d}.gif")
        self.logger.log_video(path, self.frames, caption=f"return {ret:.2f}, success {reached}")

    def _batch(self, batch: TensorDict) -> None:
        cfg, losses, opts = self.cfg, self.losses, self.opts
        if batch.ndim > 2:  # [workers, envs, T] → [workers · envs, T]
            batch = batch.reshape(-1, batch.shape[-1])
        batch = batch.to(self.device)
        before = self.frames
        self.frames += batch.numel()
        if self.bar is not None:
            self.bar.update(batch.numel())
        self.graph.add_batch(self.cells(batch["next", "observation"]), batch["collector", "traj_ids"])
        self.rbs["ll_buffer"].extend(low_level_transitions(batch))
        hl = high_level_transitions(batch, self.task, cfg.man_rew_scale)
        if hl.numel():
            self.rbs["hl_buffer"].extend(hl)
        done = batch["next", "done"].squeeze(-1)
        if done.any():
            self.means.add({"train_reward": batch["next", "episode_reward"][done].mean().item()})
        miss = segment_end_miss(batch, cfg.ctrl_rew_scale)
        if miss.numel():
            self.means.add({"subgoal_miss": miss.mean().item()})
        where = f"frame {self.frames}"
        start = cfg.learning_starts
        for _ in range(n_updates(before, self.frames, start, cfg.ctrl_updates_per_frame)):
            sample = self.rbs["ll_buffer"].sample()
            self.means.add(
                controller_update(losses, opts, sample, cfg.ctrl_tau, f"{where} (controller update)")
            )
        if len(self.rbs["hl_buffer"]):
            for _ in range(n_updates(before, self.frames, start, cfg.man_updates_per_frame)):
                sample = self.rbs["hl_buffer"].sample()
                self.means.add(manager_update(losses, opts, sample, cfg, f"{where} (manager update)"))
        if adjacency_round_due(cfg, before, self.frames, self.graph.states_since_training):
            self._train_adjacency(where)
        if self.frames >= self.next_eval:
            self.run_eval()
            while self.next_eval <= self.frames:
                self.next_eval += cfg.eval_every

    def _train_adjacency(self, where: str) -> None:
        """A ψ round (HRAC: when the trajectory buffer is full) on ``adj_max_pairs`` labelled cell pairs per epoch
        (None: all); none while fewer than two cells were visited (no pair to learn from)."""
        cfg = self.cfg
        if len(self.graph) < 2:
            self.graph.states_since_training = 0
            return
        loss = train_adjacency(
            self.losses,
            self.opts["adjacency"],
            self.graph,
            cfg.adj_epochs,
            cfg.adj_batch,
            self.device,
            max_pairs=cfg.adj_max_pairs,
        )
        self.means.add({"loss_adjacency": check_loss("loss_adjacency", loss, f"{where} (ψ training)")})

    def _run(self, saved: dict | None) -> None:
        from hrlfd.plots import plot_single_curve

        cfg = self.cfg
        if self.checkpoint_frames is None:
            self.checkpoint(None)  # frame 0: a resume target from the start
        if self.phase == "main":
            if self.frames < cfg.frames:
                collector = self._collector(saved)
                for batch in collector:
                    self._batch(batch)
                    self._boundary(collector)
                    collector.update_policy_weights_()
                collector.shutdown()
            if self.last_eval is None or self.frames > self.next_eval - cfg.eval_every:
                self.run_eval()
            self.final_checkpoint()
        torch.save(self.last_eval, self.run_dir / "eval_paths.pt")
        plot_single_curve(self.run_dir)


# ---------------------------------------------------------------------------------------------- entry points
def load_task_demo(cfg: AntConfig, path: str | Path) -> Demonstration:
    """The demonstration at ``path``, validated for ``cfg``'s task (its validators registered first)."""
    from hrlfd.data.demo import load_demo

    cfg.task.register_validators()
    return load_demo(path, env_id=cfg.task.env_id)


def train(cfg: AntConfig, resume: bool = False) -> Path:
    """Train one agent; returns the run directory (config, metrics.csv, system.csv, checkpoint, curve.png).

    ``resume=True`` continues the run in ``cfg.run_dir`` from its latest checkpoint; a finished run is left as is.
    """
    demo_source = cfg.demo if cfg.uses_demo else None
    return run_training(cfg, resume, AntTrainer, lambda path: load_task_demo(cfg, path), demo_source)


def load_agent(config_cls: type[AntConfig], run_dir: Path, device="cpu") -> tuple[AntConfig, SimpleNamespace]:
    """Rebuild the agent of a run from its latest checkpoint (used by ``hrlfd eval``)."""
    path = checkpoint_path(Path(run_dir))
    if path is None:
        raise HrlfdError(f"'{run_dir}' has no checkpoint")
    state = load_state(path / STATE_FILE, map_location=device)  # weights_only: refuses a pickle with code
    fields = {f.name for f in dataclasses.fields(config_cls)}
    saved = {**config_cls.SAVED_DEFAULTS, **state["config"]}
    cfg = config_cls(**{k: v for k, v in saved.items() if k in fields})
    agent = make_agent(cfg, torch.device(device))
    agent.policy.load_state_dict(state["modules"]["policy"])
    agent.anet.load_state_dict(state["modules"]["adjacency_network"])
    return cfg, agent


def _checkpoint_eval(config_cls: type[AntConfig], run_dir: Path, episodes: int, seed: int | None):
    """A run's agent, its config and an evaluation env of ``episodes`` envs seeded ``seed`` (default: the run's
    evaluation seed); torch is seeded the same, so the same call gives the same episodes."""
    cfg, agent = load_agent(config_cls, run_dir)
    seed = (cfg.seed + cfg.task.eval_seed_offset) if seed is None else seed
    env = make_env(cfg, episodes, seed, evaluate=True)
    torch.manual_seed(seed)
    return cfg, agent, env


def evaluate_run(
    config_cls: type[AntConfig], run_dir: Path, episodes: int = 50, seed: int | None = None
) -> dict[str, float]:
    """HRAC's evaluation of a run's checkpoint: Ant Maze success rate at (0, 16) and return; Gather return."""
    cfg, agent, env = _checkpoint_eval(config_cls, run_dir, episodes, seed)
    task = cfg.task
    res = evaluate(env, agent.eval_policy, cfg.eval_steps, goal_dim=task.goal_dim)
    out = {"eval_reward": res.reward, "eval_steps": res.steps}
    if task.has_success:
        out.update(eval_success=res.success, eval_success_steps=res.success_steps)
    return out


def rollout_run(config_cls: type[AntConfig], run_dir: Path, episodes: int = 50, seed: int | None = None):
    """``episodes`` evaluation episodes of a run's checkpoint, whole (for ``hrlfd demo extract``)."""
    from hrlfd.data.extract import RolloutInfo

    cfg, agent, env = _checkpoint_eval(config_cls, run_dir, episodes, seed)
    task = cfg.task
    task.register_validators()  # the extracted demo is validated like every other
    td = rollout_episodes(env, agent.eval_policy, cfg.eval_steps)
    return td, RolloutInfo(task.env_id, "relative", has_success=task.has_success, source=str(run_dir))


def recipe_functions(config_cls: type[AntConfig]):
    """``train`` / ``load_agent`` / ``evaluate_run`` / ``rollout_run`` of one task's recipe module (the interface the CLI calls),
    bound to its ``Config``."""

    def load_agent_(run_dir: Path, device="cpu") -> tuple[AntConfig, SimpleNamespace]:
        return load_agent(config_cls, run_dir, device)

    def evaluate_run_(run_dir: Path, episodes: int = 50, seed: int | None = None) -> dict[str, float]:
        return evaluate_run(config_cls, run_dir, episodes, seed)

    def rollout_run_(run_dir: Path, episodes: int = 50, seed: int | None = None):
        return rollout_run(config_cls, run_dir, episodes, seed)

    return train, load_agent_, evaluate_run_, rollout_run_
