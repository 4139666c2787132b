"""Recipe: the discrete two-level agent (HRAC's, with HRLfD-RbRS's terms) on the 13×17 grid Maze.

HRAC's discrete agent (Zhang et al. 2020, github.com/trzhang0116/HRAC, ``discrete/``): a TD3 manager proposing
absolute (row, col) subgoals every k steps, explored with Gaussian noise filtered by the adjacency network ψ; an
A2C controller rewarded 1 for reaching its subgoal, trained on k-segment-truncated returns; ψ pre-trained on
exploration frames and retrained as new states arrive. HRLfD-RbRS (Gao et al. 2024) adds the reachability term
η₁·H(d, m) to the manager (:mod:`hrlfd.losses.reachability`) and the similarity shaping λF to the controller
(:mod:`hrlfd.losses.controller`). Values: ``recipes/configs/maze.yaml``.

Run: ``hrlfd train maze algo=rbrs demo=maze_q4 seed=0``.
"""

from __future__ import annotations

import functools
from pathlib import Path
from time import perf_counter as _now

import torch
from tensordict import TensorDict
from torchrl import timeit
from torchrl.data import TensorDictReplayBuffer
from torchrl.envs import Compose, RewardSum, StepCounter, TransformedEnv

from hrlfd.agents.discrete import (
    DiscreteAgent,
    DiscreteConfig,
    make_agent,
    make_losses,
    make_manager_buffers,
    make_optimizers,
)
from hrlfd.agents.forger import maze_imitation
from hrlfd.agents.waypoint_methods import evaluation_schedule, run_agent, waypoint_method
from hrlfd.data.adjacency import AdjacencyGraph
from hrlfd.data.buffers import flat_batches, high_level_transitions
from hrlfd.envs.maze import MAZE_ENV_ID, MAZE_SHAPE, MazeEnv, adjacency_accuracy
from hrlfd.evaluate import evaluate, visit_counts
from hrlfd.numerics import check_loss, check_params
from hrlfd.run.logging import Means, phase_times, progress_bar, system_row
from hrlfd.run.state import checked_state, finish_run, load_run_state, recipe_modules, run_phase, run_state
from hrlfd.training import (
    carry_into_phase,
    close_collector,
    controller_a2c_step,
    is_ray_collector,
    make_collector,
    manager_td3_step,
    resumed_collector,
    train_adjacency,
)
from hrlfd.transforms.subgoal import IntrinsicReward, SegmentAggregator, SubgoalTransition

#: The recipe's config: the discrete family's keys with the values of ``configs/maze.yaml``.
Config = DiscreteConfig


def make_env(
    cfg: DiscreteConfig,
    batch: int,
    seed: int,
    *,
    pretrain: bool = False,
    device="cpu",
    schedule=None,
) -> TransformedEnv:
    """Batched Maze + the two-level transforms (subgoal transition, intrinsic reward, segment aggregation); for
    A² and UOF (:mod:`hrlfd.agents.waypoint_methods`) the transform ``schedule()`` makes in place of the
    manager's (None: their evaluation schedule)."""
    base = MazeEnv(
        (batch,),
        max_steps=cfg.max_steps,
        pure_exploration=pretrain,
        random_start=pretrain,
        seed=seed,
        device=device,
    )
    if cfg.waypoint_sequenced or cfg.option_manager:
        return TransformedEnv(
            base,
            Compose(
                evaluation_schedule(cfg) if schedule is None else schedule(),
                IntrinsicReward("reached", 2, relative=False),
                RewardSum(in_keys=["reward"]),
                StepCounter(),
            ),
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


class HRLDiscreteRecipe:
    """One Maze run, by torchtune's recipe protocol: :meth:`setup`, :meth:`load_checkpoint`, :meth:`train`,
    :meth:`save_checkpoint`, :meth:`cleanup` (driven by :func:`hrlfd.run.launch`).

    Phases: ``pretrain`` (exploration with uniform subgoals and random starts; then ψ is trained), ``main``
    (warm-up, then manager TD3 and controller A2C updates, ψ rounds, evaluations), ``done``. The whole state fits
    in a checkpoint written after any collector batch, so a resumed single-process run repeats the
    uninterrupted one.
    """

    def __init__(self, cfg: DiscreteConfig, run_dir: Path, device: torch.device, demo) -> None:
        self.cfg, self.run_dir, self.device, self.demo = cfg, Path(run_dir), device, demo

    # ------------------------------------------------------------------ the protocol
    def setup(self) -> None:
        cfg, device = self.cfg, self.device
        self.agent: DiscreteAgent = make_agent(cfg, device)
        self.method = waypoint_method(cfg, self.agent, self.demo, device)  # A², UOF: no HRAC manager
        if self.method is not None:
            self.agent = self.method.agent
        self.losses = make_losses(cfg, self.agent, self.demo, device)
        self.opts = make_optimizers(cfg, self.losses)
        if self.method is not None:
            self.opts.update(self.method.optimizers())
        self.hl_rb, self.replay, self.correction = make_manager_buffers(cfg, self.agent, self.demo, device)
        self.graph = AdjacencyGraph(cfg.k)
        if self.demo is not None and cfg.uses_demo and cfg.adj_demo_trajectory:
            self.graph.add_trajectory(self.demo.states[:, :2])
        self.eval_env = make_env(cfg, cfg.eval_episodes, cfg.seed + 100, device=device)
        self.means, self.phase, self.frames, self.phase_start = Means(), "pretrain", 0, 0
        self.next_eval, self.n_man_updates, self.episodes_since_eval = cfg.eval_every, 0, 0
        self.last_eval: dict | None = None
        self.visits: list[tuple[int, torch.Tensor]] = []  # (frames, visit counts) at every evaluation
        self.wall_before, self.t0, self.bar, self.saved_collector = 0.0, _now(), None, None
        self.carried = None  # a RayCollector kept open from ψ's exploration phase for the main phase

    def buffers(self) -> dict[str, TensorDictReplayBuffer]:
        out = {"hl_buffer": self.hl_rb}
        if self.replay is not None:
            out["demo_hl_buffer"] = self.replay.demo
        return out if self.method is None else {**out, **self.method.buffers()}

    def modules(self) -> dict[str, torch.nn.Module]:
        out = recipe_modules(self.losses, self.agent)
        return out if self.method is None else {**out, **self.method.modules()}

    def state_dict(self, collector=None) -> dict:
        """Everything a resume needs (:func:`hrlfd.run.state.run_state`) and this family's counters."""
        return run_state(
            self,
            collector,
            phase_start=self.phase_start,
            n_man_updates=self.n_man_updates,
            episodes_since_eval=self.episodes_since_eval,
            visits=self.visits,
            correction=None if self.correction is None else self.correction.state_dict(),
            forger=None if self.replay is None else self.replay.state_dict(),
            method=None if self.method is None else self.method.state_dict(),
        )

    def load_checkpoint(self, state: dict) -> None:
        self.phase_start, self.n_man_updates = state["phase_start"], state["n_man_updates"]
        self.episodes_since_eval = state["episodes_since_eval"]
        if self.correction is not None:
            self.correction.load_state_dict(state["correction"])
        self.visits = [(int(at), counts) for at, counts in state["visits"]]
        if self.replay is not None:
            self.replay.load_state_dict(state["forger"])
        if self.method is not None:
            self.method.load_state_dict(state["method"])
        load_run_state(self, state)

    def save_checkpoint(self, collector=None) -> None:
        self.checkpointer.save(self.frames, checked_state(self, collector), self.buffers())

    def train(self) -> None:
        cfg, agent = self.cfg, self.agent
        self.bar = progress_bar(cfg, self.frames)
        saved, self.saved_collector = self.saved_collector, None
        try:
            if self.checkpointer.last_frames is None:
                self.save_checkpoint()  # frame 0: a resume target and a last good state from the start
            if self.phase == "pretrain":
                pre_frames = 0 if self.method is not None else min(cfg.adj_init_frames, cfg.frames)
                if pre_frames > 0:
                    if saved is None:
                        agent.gate.set_mode("uniform")
                    collector = self._collector(True, pre_frames, cfg.seed + 200, saved)
                    saved = None
                    keep = is_ray_collector(collector) and cfg.frames > pre_frames
                    run_phase(self, collector, self._pretrain_batch, sync_weights=False, keep_open=keep)
                    self.carried = collector if keep else None
                    self._train_adjacency(cfg.adj_init_epochs)
                if self.replay is not None:
                    self._imitate()
                self.phase, self.phase_start = "main", self.frames
                agent.gate.set_mode("uniform" if cfg.warmup_transitions > 0 else "noisy")
                self._boundary(None)  # between the phases nothing is in flight
            if self.phase == "main":
                if cfg.frames - self.phase_start > 0:
                    collector = self._collector(False, cfg.frames - self.phase_start, cfg.seed, saved)
                    run_phase(self, collector, self._main_batch)
                finish_run(self)
        finally:
            if self.carried is not None:
                close_collector(self.carried)
                self.carried = None
            _close(self.bar)

    def cleanup(self) -> None:
        """The run's artefacts: visit counts at 0, ½ and all of the run, the last evaluation's paths, the curve."""
        from hrlfd.plots import plot_single_curve

        marks = [0.0, 0.5, 1.0]
        picked = [min(self.visits, key=lambda v: abs(v[0] / self.cfg.frames - f))[1] for f in marks]
        torch.save({"fractions": marks, "counts": torch.stack(picked)}, self.run_dir / "visits.pt")
        torch.save(self.last_eval, self.run_dir / "eval_paths.pt")
        plot_single_curve(self.run_dir)

    # ------------------------------------------------------------------ the loop's pieces
    def wall_s(self) -> float:
        return self.wall_before + _now() - self.t0

    def _boundary(self, collector) -> None:
        with timeit("checkpoint"):
            self.checkpointer.boundary(
                self.frames, collector, functools.partial(checked_state, self), self.buffers()
            )

    def _collector(self, pretrain: bool, total: int, seed: int, saved: dict | None):
        """The phase's TorchRL collector; ``saved`` continues the one of a checkpoint. The main phase continues
        ψ's exploration phase's RayCollector where one was kept open (:attr:`carried`): its remote actors, their
        envs switched to the task's start."""
        cfg = self.cfg
        if not pretrain and self.carried is not None:
            collector, self.carried = self.carried, None
            carry_into_phase(
                collector, frames=total, seed=seed, env_call="base_env.set_exploration", on=False
            )
            collector.update_policy_weights_()
            return collector

        def build(total: int, seed: int):
            env_fn = functools.partial(
                make_env,
                cfg,
                cfg.num_envs,
                seed,
                pretrain=pretrain,
                device=self.device,
                schedule=None if self.method is None else self.method.schedule,
            )
            return make_collector(
                env_fn,
                self.agent.policy,
                frames_per_batch=cfg.frames_per_batch,
                total_frames=total,
                num_workers=cfg.num_workers,
                backend=cfg.collector,
                ray_address=cfg.ray_address,
                seed=seed,
            )

        return resumed_collector(build, total, seed, self.frames - self.phase_start, saved)

    def _pretrain_batch(self, batch: TensorDict) -> None:
        batch = flat_batches(batch)
        self.frames += batch.numel()
        self.graph.add_batch(batch["next", "observation"], batch["collector", "traj_ids"])
        _advance(self.bar, batch.numel())

    def _main_batch(self, batch: TensorDict) -> None:
        cfg = self.cfg
        batch = flat_batches(batch).to(self.device)
        self.frames += batch.numel()
        _advance(self.bar, batch.numel())
        done = batch["next", "done"].squeeze(-1)
        if self.method is not None:
            self._train_reward(batch, done)
            self._method_batch(batch, f"frame {self.frames}")
        else:
            self._hierarchy_batch(batch, done)
        if cfg.eval_every_episodes > 0:
            self.episodes_since_eval += int(done.sum())
            if self.episodes_since_eval >= cfg.eval_every_episodes:
                self._evaluate()
                self.episodes_since_eval %= cfg.eval_every_episodes
                self.next_eval = self.frames + cfg.eval_every
        elif self.frames >= self.next_eval:
            self._evaluate()
            while self.next_eval <= self.frames:
                self.next_eval += cfg.eval_every

    def _hierarchy_batch(self, batch: TensorDict, done: torch.Tensor) -> None:
        """The two levels' share of a batch: the graph, the manager's segments, the updates once the warm-up is
        over, ψ rounds."""
        cfg = self.cfg
        self.graph.add_batch(batch["next", "observation"], batch["collector", "traj_ids"])
        hl = high_level_transitions(batch, timeout_terminal=cfg.man_timeout_terminal, start_step=True)
        if hl.numel():
            self.hl_rb.extend(hl)
        self._train_reward(batch, done)
        if len(self.hl_rb) >= max(cfg.warmup_transitions, 1):
            self.agent.gate.set_mode("noisy")
            self.losses.manager.eta_reachability = reachability_weight(cfg, self.frames)
            if self.replay is not None:  # ForgER's demo share decays over the episodes of training
                self.replay.add_episodes(int(done.sum()))
                self.losses.controller.demo_weight = 1.0 - self.replay.agent_share
            with timeit("update"):
                self._updates(batch, hl.numel(), f"frame {self.frames}")
        if cfg.adj_retrain_frames > 0 and self.graph.states_since_training >= cfg.adj_retrain_frames:
            with timeit("adjacency"):
                self._train_adjacency(cfg.adj_epochs)

    def _train_reward(self, batch: TensorDict, done: torch.Tensor) -> None:
        if done.any():
            self.means.add({"train_reward": batch["next", "episode_reward"][done].mean().item()})

    def _method_batch(self, batch: TensorDict, where: str) -> None:
        """A², UOF: the controller's A2C updates on the batch, then what the method learns from it."""
        with timeit("update"):
            self._updates(batch, 0, where)
            self.means.add(self.method.learn(batch, self.frames - batch.numel(), self.frames, where))

    def _updates(self, batch: TensorDict, n_segments: int, where: str) -> None:
        """A2C on the controller, then the manager's iterations for the segments that batch closed; with
        ``ctrl_layout=episode`` per env row (HRAC: one update per episode, then its manager updates)."""
        cfg = self.cfg
        if cfg.ctrl_layout == "episode":
            counts = batch["next", "replan"].squeeze(-1).sum(-1).tolist()
            parts = [(batch[i : i + 1], n) for i, n in enumerate(counts)]
        else:
            parts = [(batch, n_segments)]
        for part, n in parts:
            for _ in range(cfg.ctrl_updates_per_batch):
                self.means.add(
                    controller_a2c_step(
                        self.losses, self.opts, part, f"{where} (controller update)", cfg.ctrl_max_grad_norm
                    )
                )
            if self.correction is not None:
                self.correction.controller_updated(cfg.ctrl_updates_per_batch)
            for _ in range(0 if self.method is not None else round(n * cfg.man_updates_per_transition)):
                self.manager_iteration(where)

    def manager_iteration(self, where: str, agent_share: float | None = None) -> None:
        """One TD3 iteration of the manager on a fresh sample (ForgER: of both buffers, the agent's at
        ``agent_share`` or the scheduled share), with the actor schedule of the config."""
        cfg = self.cfg
        self.n_man_updates += 1
        sample = self.hl_rb.sample() if self.replay is None else self.replay.sample(agent_share)
        kept = sample.get("subgoal_kept", None)
        if kept is not None:
            self.means.add({"correction_kept_stored": kept.float().mean().item()})
        if cfg.man_actor_schedule == "hrac":  # HRAC: −Q on iterations 0, d, 2d, …; the hinges on all
            q_weight = 1.0 if (self.n_man_updates - 1) % cfg.man_actor_delay == 0 else 0.0
        else:
            q_weight = 1.0 if self.n_man_updates % cfg.man_actor_delay == 0 else None
        where = f"{where} (manager update {self.n_man_updates})"
        self.means.add(manager_td3_step(self.losses, self.opts, sample, q_weight, cfg.man_tau, where))
        if self.replay is not None:
            self.replay.update_priority(sample)
            self.means.add({"demo_share": float(sample["demo"].float().mean())})

    def _imitate(self) -> None:
        """ForgER's imitation phase (:func:`hrlfd.agents.forger.maze_imitation`)."""
        maze_imitation(self, self.cfg.forger_pretrain_updates, f"frame {self.frames}")

    def _train_adjacency(self, epochs: int) -> None:
        cfg = self.cfg
        loss = train_adjacency(
            self.losses, self.opts["adjacency"], self.graph, epochs, cfg.adj_batch, self.device
        )
        self.means.add(
            {"loss_adjacency": check_loss("loss_adjacency", loss, f"frame {self.frames} (ψ training)")}
        )

    def _evaluate(self) -> None:
        cfg, agent = self.cfg, self.agent
        check_params(self.modules(), f"frame {self.frames} (evaluation)")
        with timeit("eval"):
            res = evaluate(self.eval_env, agent.eval_policy, cfg.max_steps)
        wall = self.wall_s()
        self.logger.log(
            {
                "frames": self.frames,
                "wall_s": wall,
                "eval_reward": res.reward,
                "eval_success": res.success,
                "eval_steps": res.steps,
                "eval_success_steps": res.success_steps,
                "adjacency_accuracy": adjacency_accuracy(agent.psi, cfg.k, cfg.epsilon, self.device),
                "adjacency_cells": len(self.graph),
                "hl_buffer": len(self.hl_rb),
                **self.means.pop(),
            }
        )
        self.logger.log_system({**system_row(self.frames, wall, self.checkpointer.info), **phase_times()})
        self.visits.append((self.frames, visit_counts(res.paths, res.mask, MAZE_SHAPE)))
        self.last_eval = {"paths": res.paths, "mask": res.mask}
        if self.bar is not None:
            self.bar.set_postfix(eval_reward=f"{res.reward:.2f}", fps=f"{self.frames / wall:.0f}")


# ---------------------------------------------------------------------------------------------- entry points
def train(cfg: DiscreteConfig, resume: bool = False) -> Path:
    """Train one agent; returns the run directory (config, metrics.csv, checkpoint, W&B run, curve.png)."""
    from hrlfd.run.session import launch

    return launch(HRLDiscreteRecipe, cfg, resume, load_task_demo, cfg.demo)


def load_task_demo(path) -> object:
    from hrlfd.data.demo import load_demo

    return load_demo(path, env_id=MAZE_ENV_ID)


def reachability_weight(cfg: DiscreteConfig, frames: int) -> float:
    """η₁ at ``frames``: the configured η₁, or 0 from ``reach_until_frames`` on (ours: the demo's hinge keeps the
    manager near a suboptimal demo once the agent could do better)."""
    if cfg.reach_until_frames > 0 and frames >= cfg.reach_until_frames:
        return 0.0
    return float(cfg.eta_reachability or 0.0)


def make_run_agent(cfg: DiscreteConfig, policy_state: dict, device: torch.device) -> DiscreteAgent:
    """The agent a run's saved policy fits: :func:`make_agent`, with A²'s or UOF's policies over as many
    subtasks as the run had."""
    return run_agent(cfg, make_agent(cfg, device), policy_state)


def make_eval_env(cfg: DiscreteConfig, episodes: int, seed: int | None):
    """The evaluation env of a run's checkpoint: ``episodes`` mazes seeded ``seed`` (default: the run's)."""
    seed = (cfg.seed + 100) if seed is None else seed
    return make_env(cfg, episodes, seed), seed


def eval_steps(cfg: DiscreteConfig) -> int:
    return cfg.max_steps


def rollout_info(cfg: DiscreteConfig) -> dict:
    """What ``hrlfd eval`` and ``hrlfd demo extract`` read of this family (see :mod:`hrlfd.evaluate`)."""
    return {"env_id": MAZE_ENV_ID, "subgoal_kind": "absolute", "has_success": True, "goal_dim": 2}


def _close(bar) -> None:
    if bar is not None:
        bar.close()


def _advance(bar, n: int) -> None:
    if bar is not None:
        bar.update(n)


__all__ = [
    "Config",
    "DiscreteConfig",
    "HRLDiscreteRecipe",
    "make_agent",
    "make_env",
    "make_losses",
    "train",
]
