"""The discrete two-level agent (HRAC's Maze agent, with HRLfD-RbRS's terms): its networks, losses and
optimizers, built from a :class:`~hrlfd.agents.discrete_config.DiscreteConfig` (its keys live there).

A TD3 manager with sigmoid-squashed absolute (row, col) subgoals, explored by ψ-filtered noise
(:class:`~hrlfd.modules.hierarchical.ManagerStep`); an A2C controller over 4 actions on (s, g); ψ, the
adjacency network. Built in a fixed order, so a seed gives the same initial weights every time.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.data import Bounded
from torchrl.modules import ProbabilisticActor, ValueOperator

from hrlfd.agents.discrete_config import DiscreteConfig as DiscreteConfig
from hrlfd.data.demo import maze_reach_points
from hrlfd.data.forger import check_forger_demo
from hrlfd.envs.maze import MAZE_SHAPE, cell_distance_table, wall_grid
from hrlfd.losses import AdjacencyLoss, ControllerA2CLoss, ManagerLoss, ReachabilityTerm
from hrlfd.losses.forger import ForgERControllerA2CLoss, ForgERManagerLoss
from hrlfd.losses.lfd_hrl import manager_loss_choice
from hrlfd.modules.hierarchical import ManagerStep
from hrlfd.modules.networks import AdjacencyNetwork, ScaledInput, ScaledSquash, mlp
from hrlfd.modules.similarity import SimilarityPotential
from hrlfd.training import adam


@dataclass
class DiscreteAgent:
    """The networks and the two hierarchical policies (training: noisy manager; evaluation: deterministic)."""

    ctrl_net: nn.Module
    manager: TensorDictModule
    man_critics: list[nn.Module]
    controller: ProbabilisticActor
    ctrl_critic: ValueOperator
    psi: AdjacencyNetwork
    gate: ManagerStep
    policy: TensorDictSequential
    eval_policy: TensorDictSequential
    spec: Bounded


@dataclass
class DiscreteLosses:
    manager: ManagerLoss
    controller: ControllerA2CLoss
    adjacency: AdjacencyLoss


def make_agent(cfg, device: torch.device) -> DiscreteAgent:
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
    agent = DiscreteAgent(
        ctrl_net=ctrl_net,
        manager=manager,
        man_critics=man_critics,
        controller=controller,
        ctrl_critic=ctrl_critic,
        psi=anet,
        gate=gate,
        policy=TensorDictSequential(gate, controller),
        eval_policy=TensorDictSequential(eval_gate, controller),
        spec=Bounded(low=low, high=high, shape=(2,)),
    )
    for m in (manager, *man_critics, controller, ctrl_critic, anet, agent.policy, agent.eval_policy):
        m.to(device)
    return agent


def make_reachability(cfg, demo) -> ReachabilityTerm | None:
    """The reachability term H of the configured reading (None without η₁ or a demo); with
    ``reach_goal_radius=half_gap`` an appended goal's radius is max(m, half the BFS steps from the demo's end to G)."""
    if demo is None or not cfg.eta_reachability:
        return None
    bfs = cfg.reach_distance == "bfs"
    points = maze_reach_points(demo, cfg.demo_append_goal)
    table = cell_distance_table() if bfs else None
    radius = None
    if cfg.reach_goal_radius == "half_gap" and len(points) > len(demo.states):  # the goal was appended
        cells = points[-2:].round().long()
        end, goal = (cells[:, 0] * MAZE_SHAPE[1] + cells[:, 1]).tolist()
        radius = torch.full((len(points),), float(cfg.m))
        radius[-1] = max(float(cfg.m), float(table[end, goal]) / 2)
    return ReachabilityTerm(
        points,
        m=cfg.m,
        k=cfg.k,
        epsilon=cfg.epsilon,
        demo_set=cfg.reach_demo,
        window=cfg.reach_window,
        lead=cfg.reach_lead,
        distance="table" if bfs else "psi",
        cell_table=table,
        grid_shape=MAZE_SHAPE,
        unreachable=wall_grid().reshape(-1) if bfs and cfg.reach_walls_unreachable else None,
        interpolate=bfs and cfg.reach_form == "actor",
        radius=radius,
    )


def make_losses(cfg, agent: DiscreteAgent, demo, device) -> DiscreteLosses:
    """The manager's TD3 with its terms (ForgER's on demo replay), the A2C controller with the similarity shaping
    (ForgER's imitation term on demo replay), ψ's contrastive loss."""
    man_cls, lfd = manager_loss_choice(demo, cfg.manager_shaping, cfg.k, cfg.sim_sigma_s, cfg.sim_sigma_g)
    ctrl_cls, forger_ctrl = ControllerA2CLoss, {}
    if cfg.demo_replay:
        check_forger_demo(demo)
        man_cls, lfd = ForgERManagerLoss, {**lfd, "bc": cfg.forger_bc}
        ctrl_cls = ForgERControllerA2CLoss
        forger_ctrl = {
            "demo_states": demo.states[:, :2],
            "demo_subgoals": demo.absolute_subgoals(),
            "demo_actions": demo.actions,
            "bc": cfg.forger_bc,
        }
    man = man_cls(
        agent.manager.module,
        agent.man_critics,
        adjacency_network=agent.psi,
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
        **lfd,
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
    ctrl = ctrl_cls(
        agent.controller,
        agent.ctrl_critic,
        gamma=cfg.ctrl_gamma,
        potential=potential,
        shaping=cfg.shaping,
        entropy_coeff=cfg.ctrl_entropy,
        gae_lambda=cfg.ctrl_gae_lambda,
        nstep=cfg.ctrl_nstep,
        lookahead_correction=cfg.ctrl_lookahead_correction,
        **forger_ctrl,
    ).to(device)
    adj = AdjacencyLoss(agent.psi, margin_pos=cfg.adj_margin_pos, margin_neg=cfg.adj_margin_neg)
    return DiscreteLosses(manager=man, controller=ctrl, adjacency=adj)


def make_optimizers(cfg, losses: DiscreteLosses) -> dict[str, torch.optim.Optimizer]:
    man = losses.manager
    return {
        "man_actor": adam(man.actor_parameters(), lr=cfg.man_lr_actor),
        "man_critic": adam(man.critic_parameters(), lr=cfg.man_lr_critic),
        "controller": adam(losses.controller.parameters(), lr=cfg.ctrl_lr),
        "adjacency": adam(losses.adjacency.parameters(), lr=cfg.adj_lr),
    }


def make_manager_buffers(cfg, agent: DiscreteAgent, demo, device):
    """(the manager's replay buffer, ForgER's replay or None, HIRO's correction or None): uniform replay, or
    ForgER's prioritized agent buffer beside its demo buffer (``algo=forger``); with ``off_policy_correction`` the
    buffer relabels its subgoals at sample time (:class:`~hrlfd.modules.correction.SubgoalCorrection`)."""
    from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

    from hrlfd.agents.forger import maze_forger_replay
    from hrlfd.envs.maze import free_cells
    from hrlfd.modules.correction import CellSubgoalCorrection, SubgoalCorrection

    replay = maze_forger_replay(cfg, demo, device) if cfg.demo_replay else None
    if replay is None:
        rb = TensorDictReplayBuffer(
            storage=LazyTensorStorage(cfg.man_buffer, device=device), batch_size=cfg.man_batch
        )
    else:
        rb = replay.agent
    correction = None
    if cfg.off_policy_correction:
        correction = CellSubgoalCorrection(
            agent.ctrl_net, free_cells().to(device), MAZE_SHAPE, cfg.correction_refresh
        )
        rb.append_transform(SubgoalCorrection(correction.correct_batch))
    return rb, replay, correction
