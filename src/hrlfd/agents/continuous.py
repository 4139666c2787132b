"""The continuous two-level agent (HRAC's Ant agent, with HRLfD-RbRS's terms) on every continuous task: its
networks, losses, optimizers and replay buffers, built from a
:class:`~hrlfd.agents.continuous_config.ContinuousConfig` (its keys live there), and how it learns (the update
schedule, the manager's off-policy-corrected TD3 iteration).

A TD3 manager proposing relative subgoals g ∈ [−σ, σ]^d every k steps (explored with Gaussian noise, with HRAC's
adjacency hinge η₂ and the paper's reachability hinge η₁); a TD3 controller on (s̄, g), s̄ the state with the
task's masked dims zeroed (Ant: x, y), with Gaussian exploration noise and the similarity shaping λF^D in its TD
target; ψ, the adjacency network, on goal-space cells. What a task changes (env, widths, goal space, masking,
cells) is its :class:`hrlfd.tasks.Task`. Built in a fixed order, so a seed gives the same initial weights every
time. Why the Meta-World values differ from HRAC's, with the runs that showed it:
``docs/results/continuous_design_notes.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.data import Bounded, LazyTensorStorage, TensorDictReplayBuffer
from torchrl.modules import AdditiveGaussianModule

from hrlfd.agents.continuous_config import ContinuousConfig
from hrlfd.data.forger import check_forger_demo
from hrlfd.losses.adjacency import AdjacencyLoss
from hrlfd.losses.controller_td3 import ControllerTD3Loss
from hrlfd.losses.forger import ForgERControllerTD3Loss, ForgERManagerLoss
from hrlfd.losses.lfd_hrl import manager_loss_choice
from hrlfd.losses.manager import ManagerLoss
from hrlfd.modules.correction import SubgoalCorrection, off_policy_subgoal_correction
from hrlfd.modules.hierarchical import ManagerStep
from hrlfd.modules.masking import MaskedObservation
from hrlfd.modules.networks import AdjacencyNetwork, ScaledInput, ScaledSquash, mlp
from hrlfd.modules.similarity import SimilarityPotential
from hrlfd.run.compiled import compile_losses
from hrlfd.training import adam, manager_td3_step


@dataclass
class ContinuousAgent:
    """The networks and the two hierarchical policies (training: noisy manager and controller; evaluation:
    deterministic). ``psi`` is the adjacency network on cells; ``psi_goal`` is ψ on goal-space points
    (ψ(φ / cell_size)) for the hinges, ``psi`` itself where cells are the goal space (Ant)."""

    manager: TensorDictModule
    man_critics: list[nn.Module]
    ctrl_actor: MaskedObservation
    ctrl_critics: list[MaskedObservation]
    controller: TensorDictModule
    psi: AdjacencyNetwork
    psi_goal: nn.Module
    gate: ManagerStep
    policy: TensorDictSequential
    eval_policy: TensorDictSequential
    subgoal_scale: torch.Tensor


@dataclass
class ContinuousLosses:
    manager: ManagerLoss
    controller: ControllerTD3Loss
    adjacency: AdjacencyLoss


def make_agent(cfg: ContinuousConfig, device: torch.device) -> ContinuousAgent:
    """Manager actor/critics, controller actor/critics (blind to the task's first ``n_masked`` dims), ψ and the
    two hierarchical policies."""
    task, h = cfg.task, cfg.hidden
    d, n_act = task.goal_dim, task.action_dim
    man_in = task.obs_dim + (d if task.goal_key else 0)
    s = torch.full((d,), cfg.subgoal_scale)
    a_max = torch.full((n_act,), float(task.action_limit))
    manager = TensorDictModule(
        ScaledSquash(mlp(man_in, d, h), -s, s, "tanh"), in_keys=task.manager_keys, out_keys=["action"]
    )

    def goal_input(net: nn.Module, index: int) -> nn.Module:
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
    psi = AdjacencyNetwork(d)
    psi_goal = psi if task.cell_size == 1.0 else ScaledInput(psi, task.cell_size, 1)
    agent = ContinuousAgent(
        manager=manager,
        man_critics=man_critics,
        ctrl_actor=ctrl_actor,
        ctrl_critics=ctrl_critics,
        controller=controller,
        psi=psi,
        psi_goal=psi_goal,
        gate=gate,
        policy=TensorDictSequential(gate, controller, noise),
        eval_policy=TensorDictSequential(eval_gate, controller),
        subgoal_scale=s,
    )
    for mod in (manager, *man_critics, *ctrl_critics, controller, psi_goal, agent.policy, agent.eval_policy):
        mod.to(device)
    return agent


def make_losses(cfg: ContinuousConfig, agent: ContinuousAgent, demo, device) -> ContinuousLosses:
    """The manager's TD3 with its two hinges, the controller's TD3 with the similarity shaping, ψ's contrastive
    loss; ``time_limit_terminal`` makes both TD targets stop at a time-out; ``compile`` / ``cudagraphs`` compile
    both TD3 losses (:func:`hrlfd.run.compiled.compile_losses`)."""
    task, s = cfg.task, agent.subgoal_scale
    man_cls, lfd = manager_loss_choice(demo, cfg.manager_shaping, cfg.k, cfg.sim_sigma_s, cfg.sim_sigma_g)
    ctrl_cls, forger = ControllerTD3Loss, {}
    if cfg.demo_replay:  # ForgER: importance-weighted TD and BC on the demo rows, at both levels
        check_forger_demo(demo)
        man_cls, ctrl_cls, forger = ForgERManagerLoss, ForgERControllerTD3Loss, {"bc": cfg.forger_bc}
    man = man_cls(
        agent.manager.module,
        agent.man_critics,
        adjacency_network=agent.psi_goal,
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
        **lfd,
        **forger,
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
    ctrl = ctrl_cls(
        agent.ctrl_actor,
        agent.ctrl_critics,
        potential=potential,
        shaping=cfg.shaping,
        inner_dones=cfg.inner_dones or cfg.waypoint_sequenced or cfg.option_manager,  # A², UOF: per subtask
        lookahead_correction=cfg.ctrl_lookahead_correction,
        action_low=-a_max,
        action_high=a_max,
        gamma=cfg.ctrl_gamma,
        policy_noise=cfg.ctrl_policy_noise,
        noise_clip=cfg.ctrl_noise_clip,
        loss_function="smooth_l1",
        **forger,
    )
    if cfg.time_limit_terminal:
        man.set_keys(terminated="done")
        ctrl.set_keys(terminated="done")
    adj = AdjacencyLoss(agent.psi, margin_pos=cfg.adj_margin_pos, margin_neg=cfg.adj_margin_neg)
    man, ctrl = man.to(device), ctrl.to(device)
    if cfg.compile or cfg.cudagraphs:
        compile_losses((man, ctrl), device, cudagraphs=cfg.cudagraphs)
    return ContinuousLosses(manager=man, controller=ctrl, adjacency=adj)


def make_optimizers(cfg: ContinuousConfig, losses: ContinuousLosses) -> dict[str, torch.optim.Optimizer]:
    """Adam everywhere; weight decay on both levels' critics only (HRAC)."""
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


def make_buffers(cfg: ContinuousConfig, device: torch.device, replays: dict | None = None) -> dict:
    """Low-level (every step) and high-level (every segment) buffers, uniform sampling with replacement; with
    ForgER's ``replays`` (:func:`hrlfd.agents.forger.continuous_forger_replays`) their prioritized agent buffers
    and the demo buffers beside them."""
    if replays is not None:
        return {
            "ll_buffer": replays["ll"].agent,
            "hl_buffer": replays["hl"].agent,
            "demo_ll_buffer": replays["ll"].demo,
            "demo_hl_buffer": replays["hl"].demo,
        }
    return {
        "ll_buffer": TensorDictReplayBuffer(
            storage=LazyTensorStorage(cfg.ctrl_buffer, device=device), batch_size=cfg.ctrl_batch
        ),
        "hl_buffer": TensorDictReplayBuffer(
            storage=LazyTensorStorage(cfg.man_buffer, device=device), batch_size=cfg.man_batch
        ),
    }


def n_updates(frames_before: int, frames_after: int, start: int, rate: float) -> int:
    """Updates owed for the frames (frames_before, frames_after] past ``start`` at ``rate`` per frame (exact in
    frame counts, so a resumed run owes what the uninterrupted one did)."""
    f0, f1 = max(frames_before - start, 0), max(frames_after - start, 0)
    return math.floor(f1 * rate + 1e-9) - math.floor(f0 * rate + 1e-9)


def adjacency_round_due(
    cfg: ContinuousConfig, frames_before: int, frames_after: int, states_since: int
) -> bool:
    """Whether a ψ round follows the batch that took the run from ``frames_before`` to ``frames_after`` frames.

    HRAC trains ψ whenever its trajectory buffer holds ``adj_retrain_frames`` new states (the hinges act through an
    untrained ψ until then, Q4). ``adj_first_frames`` > 0 adds one round when the run first passes that frame, so
    that the hinges see a trained ψ early; the count restarts there. Frame counts only, so a resumed run trains ψ
    where the uninterrupted one did.
    """
    first = cfg.adj_first_frames
    if first > 0 and frames_before < first <= frames_after:
        return True
    return cfg.adj_retrain_frames > 0 and states_since >= cfg.adj_retrain_frames


def correction_transform(cfg: ContinuousConfig, losses) -> SubgoalCorrection:
    """HIRO's off-policy correction under the live controller actor, as the high-level buffer's sample-time
    transform: ``cfg.man_candidates`` Gaussian candidates within ±``subgoal_scale`` besides the stored g and Δ."""

    def correct(batch: TensorDict) -> tuple[torch.Tensor, torch.Tensor]:
        return off_policy_subgoal_correction(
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

    return SubgoalCorrection(correct)


def manager_update(losses, opts, batch: TensorDict, cfg: ContinuousConfig, where: str) -> dict[str, float]:
    """One TD3 iteration of the manager on a sampled batch, off-policy-corrected by the buffer's
    :func:`correction_transform` when it has one (the critic learns from the corrected g)."""
    out = manager_td3_step(losses, opts, batch, 1.0, cfg.man_tau, where)
    kept = batch.get("subgoal_kept", None)
    out["correction_kept_stored"] = 1.0 if kept is None else float(kept.float().mean())
    return out
