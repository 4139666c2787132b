"""Recipe: the continuous two-level agent (HRAC's, with HRLfD-RbRS's terms) on Ant Maze, Ant Gather and Meta-World
door-open / drawer-open.

HRAC's continuous agent (Zhang et al. 2020, github.com/trzhang0116/HRAC; :mod:`hrlfd.agents.continuous`): a TD3
manager proposing relative subgoals every k steps, its k-step transitions relabelled by HIRO's off-policy
correction (:mod:`hrlfd.modules.correction`), its actor carrying HRAC's adjacency hinge (η₂) and the paper's
reachability hinge (η₁); a TD3 controller on (s̄, g) with the intrinsic reward −‖φ(s) + g − φ(s')‖ and the
similarity shaping λF^D in its TD target; ψ on goal-space cells, retrained every ``adj_retrain_frames`` frames
(HRAC's trajectory buffer). Both levels update as HRAC does per episode, spread over the collector batches at
``ctrl_updates_per_frame`` and ``man_updates_per_frame``. What a task changes is its :class:`hrlfd.tasks.Task`.

HRAC's code has four quirks kept here as switches or facts: the controller stores the subgoal it acted on;
``inner_dones`` ends bootstrapping at the last step of each segment; ``time_limit_terminal`` treats the time-out as
terminal in both levels; the adjacency hinge is on from the first update with an untrained ψ.

The tasks (values: ``recipes/configs/<task>.yaml``; the Meta-World ones per protocol, ``<task>_<protocol>.yaml``):

* ``ant_maze``: HIRO's U-shaped maze; the manager sees (s, G), ±10 subgoals, evaluation at G = (0, 16), success
  within 5 (the episode stops there);
* ``ant_gather``: 8 apples, 8 bombs; the manager sees s only, reward Σ r_env, inner dones; the metric is the return;
* ``door_open`` / ``drawer_open``: the hand's xyz, ±5 cm subgoals every 5 steps, success over 50 held-out
  variations; ``protocol=paper`` (500 episodes of 25 steps, 50-step evaluations) or ``standard`` (500-step
  episodes). Why their values differ from HRAC's (g/σ inputs, LayerNorm critics, 3 cm manager noise, an early ψ
  round, m from the object's range, non-terminal time-outs): ``docs/results/continuous_design_notes.md``.

HRL-RS / HRLfD-RbRS need ``demo=<path>`` (``hrlfd demo make <task> quality=3``). Run:
``hrlfd train drawer_open algo=rbrs demo=drawer_open_q3.pt seed=0``.
"""

from __future__ import annotations

import functools
from pathlib import Path
from time import perf_counter as _now

import torch
from tensordict import TensorDict
from torchrl import timeit
from torchrl.envs import Compose, RewardSum, TransformedEnv

from hrlfd.agents import continuous_methods
from hrlfd.agents.continuous import (
    ContinuousAgent,
    ContinuousConfig,
    adjacency_round_due,
    correction_transform,
    make_agent,
    make_buffers,
    make_losses,
    make_optimizers,
    manager_update,
    n_updates,
)
from hrlfd.agents.forger import continuous_forger_replays
from hrlfd.data.adjacency import AdjacencyGraph
from hrlfd.data.buffers import flat_batches, high_level_transitions, low_level_transitions, segment_end_miss
from hrlfd.errors import HrlfdError
from hrlfd.evaluate import evaluate
from hrlfd.numerics import check_loss, check_params
from hrlfd.run.logging import Means, phase_times, progress_bar, system_row
from hrlfd.run.state import checked_state, finish_run, load_run_state, recipe_modules, run_phase, run_state
from hrlfd.training import controller_td3_step, resumed_collector, train_adjacency
from hrlfd.training import make_collector as make_loop_collector
from hrlfd.transforms.subgoal import IntrinsicReward, SegmentAggregator, SubgoalTransition

#: The schema of all four tasks; the values come from the task's file: ``registry.build_config(name, overrides)``.
Config = ContinuousConfig


def make_env(
    cfg: ContinuousConfig, batch: int, seed: int, *, evaluate: bool = False, schedule=None
) -> TransformedEnv:
    """The task's batched env (on the CPU: MuJoCo) + the two-level transforms with relative subgoals; for A² and
    UOF (:mod:`hrlfd.agents.continuous_methods`) the transform ``schedule()`` makes in place of the manager's
    (None: their evaluation transform)."""
    task = cfg.task
    if cfg.waypoint_sequenced or cfg.option_manager:
        return TransformedEnv(
            task.base_env(cfg, batch, seed, evaluate),
            Compose(
                continuous_methods.evaluation_transform(cfg) if schedule is None else schedule(),
                IntrinsicReward("distance", task.goal_dim, relative=True, scale=cfg.ctrl_rew_scale),
                RewardSum(in_keys=["reward"]),
            ),
        )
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


def make_collector(cfg: ContinuousConfig, env_fn, policy, total_frames: int, device: torch.device, seed: int):
    """:func:`hrlfd.training.make_collector` with the recipe's batch; the env lives on the CPU (MuJoCo), so on
    CUDA the policy runs and the batches are stored on the GPU."""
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
        backend=cfg.collector,
        ray_address=cfg.ray_address,
        seed=seed,
        **kwargs,
    )


class HRLContinuousRecipe:
    """One run of a continuous task, by torchtune's recipe protocol: :meth:`setup`, :meth:`load_checkpoint`,
    :meth:`train`, :meth:`save_checkpoint`, :meth:`cleanup` (driven by :func:`hrlfd.run.session.launch`).

    Phases: ``main`` (collection, both levels' updates, ψ rounds, evaluations), ``done``. After every collector
    batch the loop may checkpoint: networks and targets, optimizers, both replay buffers, the adjacency graph,
    counters, RNG states, the collector's carrier and the envs' MuJoCo state, so a resumed single-process run
    repeats the uninterrupted one.
    """

    def __init__(self, cfg: ContinuousConfig, run_dir: Path, device: torch.device, demo) -> None:
        self.cfg, self.run_dir, self.device, self.demo = cfg, Path(run_dir), device, demo

    # ------------------------------------------------------------------ the protocol
    def setup(self) -> None:
        cfg, device, demo = self.cfg, self.device, self.demo
        self.task = task = cfg.task
        self.agent: ContinuousAgent = make_agent(cfg, device)
        self.method = continuous_methods.continuous_method(cfg, self.agent, demo, device)  # A², UOF
        if self.method is not None:
            self.agent = self.method.agent
        self.losses = make_losses(cfg, self.agent, demo, device)
        self.opts = make_optimizers(cfg, self.losses)
        if self.method is not None:
            self.opts.update(self.method.optimizers())
        self.replays = continuous_forger_replays(cfg, demo, device) if cfg.demo_replay else None
        self.rbs = make_buffers(cfg, device, self.replays)
        if self.method is not None:
            if self.method.controller_buffer is not None:
                self.rbs["ll_buffer"] = self.method.controller_buffer
            self.rbs.update(self.method.buffers())
        if self.stores_potential:
            self.rbs["ll_buffer"].append_transform(self.losses.controller.store_potential, invert=True)
        if cfg.off_policy_correction:
            self.rbs["hl_buffer"].append_transform(correction_transform(cfg, self.losses))
        self.graph = AdjacencyGraph(cfg.k, task.goal_dim, capacity=cfg.adj_capacity)
        if demo is not None and cfg.uses_demo and cfg.adj_demo_trajectory:
            self.graph.add_trajectory(self.cells(demo.states))
        self.eval_env = make_env(cfg, cfg.eval_episodes, cfg.seed + task.eval_seed_offset, evaluate=True)
        self.means, self.phase, self.frames = Means(), "main", 0
        self.next_eval, self.last_eval = cfg.eval_every, None
        self.wall_before, self.t0, self.bar, self.saved_collector = 0.0, _now(), None, None

    def buffers(self) -> dict:
        return self.rbs

    def modules(self) -> dict[str, torch.nn.Module]:
        out = recipe_modules(self.losses, self.agent)
        return out if self.method is None else {**out, **self.method.modules()}

    def state_dict(self, collector=None) -> dict:
        """Everything a resume needs (:func:`hrlfd.run.state.run_state`), ForgER's episode counts and the
        method's counters included."""
        replays = self.replays or {}
        return run_state(
            self,
            collector,
            forger={name: r.state_dict() for name, r in replays.items()},
            method=None if self.method is None else self.method.state_dict(),
        )

    def load_checkpoint(self, state: dict) -> None:
        for name, replay in (self.replays or {}).items():
            replay.load_state_dict(state["forger"][name])
        if self.method is not None:
            self.method.load_state_dict(state["method"])
        load_run_state(self, state)
        self._require_stored_potentials()

    @property
    def stores_potential(self) -> bool:
        """Whether the controller's rows carry Φ(s_t, g_t, a_t) from insertion (the shaping on, no ForgER replay)."""
        return self.replays is None and self.losses.controller.shaping_on

    def _require_stored_potentials(self) -> None:
        """Refuse, in one line, a checkpoint whose controller rows lack their stored Φ(s_t, g_t, a_t) (saved by a
        version that computed Φ at every sample): TorchRL's storage would give those rows zeros for the new key."""
        rb, key = self.rbs["ll_buffer"], self.losses.controller.tensor_keys.potential
        if self.stores_potential and len(rb) and key not in rb.storage.get(torch.arange(1)).keys():
            raise HrlfdError(
                f"run '{self.run_dir}' was saved by an earlier version of hrlfd (its controller's replay buffer "
                "holds no stored similarity potential): it cannot be resumed"
            )

    def save_checkpoint(self, collector=None) -> None:
        self.checkpointer.save(self.frames, checked_state(self, collector), self.buffers())

    def train(self) -> None:
        cfg = self.cfg
        self.bar = progress_bar(cfg, self.frames)
        saved, self.saved_collector = self.saved_collector, None
        try:
            if self.checkpointer.last_frames is None:
                if self.replays is not None:
                    self._imitate()
                self.save_checkpoint()  # frame 0: a resume target from the start
            if self.phase == "main":
                if self.frames < cfg.frames:
                    run_phase(self, self._collector(saved), self._batch)
                finish_run(self)
        finally:
            if self.bar is not None:
                self.bar.close()

    def cleanup(self) -> None:
        """The run's artefacts: the last evaluation's paths and the learning curve."""
        from hrlfd.plots import plot_single_curve

        torch.save(self.last_eval, self.run_dir / "eval_paths.pt")
        plot_single_curve(self.run_dir)

    # ------------------------------------------------------------------ the loop's pieces
    def wall_s(self) -> float:
        return self.wall_before + _now() - self.t0

    def cells(self, states: torch.Tensor) -> torch.Tensor:
        """φ(s) / cell_size: the adjacency graph's coordinates (Ant: x, y as they are)."""
        phi = states[..., : self.task.goal_dim]
        return phi if self.task.cell_size == 1.0 else phi / self.task.cell_size

    def _boundary(self, collector) -> None:
        with timeit("checkpoint"):
            self.checkpointer.boundary(
                self.frames, collector, functools.partial(checked_state, self), self.buffers()
            )

    def _collector(self, saved: dict | None):
        """The run's collector; ``saved`` continues the one of a checkpoint (exactly in this process; with
        workers the in-flight episodes restart on fresh env seeds)."""
        cfg = self.cfg

        def build(total: int, seed: int):
            schedule = None if self.method is None else self.method.schedule
            env_fn = functools.partial(make_env, cfg, cfg.num_envs, seed, schedule=schedule)
            return make_collector(cfg, env_fn, self.agent.policy, total, self.device, seed)

        return resumed_collector(build, cfg.frames, cfg.seed, self.frames, saved)

    def _batch(self, batch: TensorDict) -> None:
        cfg = self.cfg
        batch = flat_batches(batch).to(self.device)
        before = self.frames
        self.frames += batch.numel()
        if self.bar is not None:
            self.bar.update(batch.numel())
        self._store(batch)
        if self.method is not None:
            self.means.add(self.method.learn(batch, before, self.frames, f"frame {self.frames}"))
        if self.replays is not None and self.frames > cfg.learning_starts:  # ForgER's decaying demo share
            for replay in self.replays.values():
                replay.add_episodes(int(batch["next", "done"].sum()))
        with timeit("update"):
            self._updates(before)
        due = adjacency_round_due(cfg, before, self.frames, self.graph.states_since_training)
        if due and self.method is None:
            with timeit("adjacency"):
                self._train_adjacency(f"frame {self.frames}")
        if self.frames >= self.next_eval:
            self._evaluate()
            while self.next_eval <= self.frames:
                self.next_eval += cfg.eval_every

    def _updates(self, before: int) -> None:
        """The controller's and the manager's TD3 iterations owed for the frames since ``before`` (HRAC's rates)."""
        cfg, where = self.cfg, f"frame {self.frames}"
        for _ in range(n_updates(before, self.frames, cfg.learning_starts, cfg.ctrl_updates_per_frame)):
            self._controller_iteration(f"{where} (controller update)")
        if len(self.rbs["hl_buffer"]):
            for _ in range(n_updates(before, self.frames, cfg.learning_starts, cfg.man_updates_per_frame)):
                self.manager_iteration(f"{where} (manager update)")

    def _controller_iteration(self, where: str, agent_share: float | None = None) -> None:
        """One TD3 iteration of the controller on a fresh sample (ForgER: of both its buffers)."""
        if self.replays is None:
            sample = self.rbs["ll_buffer"].sample()
        else:
            sample = self.replays["ll"].sample(agent_share)
        self.means.add(controller_td3_step(self.losses, self.opts, sample, self.cfg.ctrl_tau, where))
        if self.replays is not None:
            self.replays["ll"].update_priority(sample)
            self.means.add({"demo_share_controller": float(sample["demo"].float().mean())})

    def manager_iteration(self, where: str, agent_share: float | None = None) -> None:
        """One TD3 iteration of the manager on a fresh sample (ForgER: of both its buffers)."""
        if self.replays is None:
            sample = self.rbs["hl_buffer"].sample()
        else:
            sample = self.replays["hl"].sample(agent_share)
        self.means.add(manager_update(self.losses, self.opts, sample, self.cfg, where))
        if self.replays is not None:
            self.replays["hl"].update_priority(sample)
            self.means.add({"demo_share": float(sample["demo"].float().mean())})

    def _imitate(self) -> None:
        """ForgER's imitation phase: ``forger_pretrain_updates`` demo-only TD3 + BC iterations of both levels."""
        for i in range(self.cfg.forger_pretrain_updates):
            where = f"frame 0 (imitation update {i + 1})"
            self._controller_iteration(where, agent_share=0.0)
            self.manager_iteration(where, agent_share=0.0)

    def _store(self, batch: TensorDict) -> None:
        """A batch's states into the graph, its steps and segments into the buffers (A², UOF: the method's
        controller rows, no segments), its episode returns and segment misses into the means."""
        cfg = self.cfg
        self.graph.add_batch(self.cells(batch["next", "observation"]), batch["collector", "traj_ids"])
        if self.method is not None:
            self.rbs["ll_buffer"].extend(self.method.controller_rows(batch))
        else:
            self.rbs["ll_buffer"].extend(low_level_transitions(batch))
            hl = high_level_transitions(batch, reward_scale=cfg.man_rew_scale, goal_key=self.task.goal_key)
            if hl.numel():
                self.rbs["hl_buffer"].extend(hl)
        done = batch["next", "done"].squeeze(-1)
        if done.any():
            self.means.add({"train_reward": batch["next", "episode_reward"][done].mean().item()})
        miss = segment_end_miss(batch, cfg.ctrl_rew_scale)
        if miss.numel():
            self.means.add({"subgoal_miss": miss.mean().item()})

    def _train_adjacency(self, where: str) -> None:
        """A ψ round on ``adj_max_pairs`` labelled cell pairs per epoch (null: all); none while fewer than two
        cells were visited (no pair to learn from)."""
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

    def _evaluate(self) -> None:
        cfg, task = self.cfg, self.task
        check_params(self.modules(), f"frame {self.frames} (evaluation)")
        with timeit("eval"):
            res = evaluate(self.eval_env, self.agent.eval_policy, cfg.eval_steps, goal_dim=task.goal_dim)
        wall = self.wall_s()
        nan = float("nan")  # Gather: the metric is the return
        success, success_steps = (res.success, res.success_steps) if task.has_success else (nan, nan)
        self.logger.log(
            {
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
        )
        self.logger.log_system({**system_row(self.frames, wall, self.checkpointer.info), **phase_times()})
        if cfg.video:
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


# ---------------------------------------------------------------------------------------------- entry points
def train(cfg: ContinuousConfig, resume: bool = False) -> Path:
    """Train one agent; returns the run directory (config, metrics.csv, system.csv, checkpoint, curve.png).

    ``resume=True`` continues the run in ``cfg.run_dir`` from its latest checkpoint; a finished run is extended
    when ``cfg.frames`` asks for more.
    """
    from hrlfd.run.session import launch

    demo_source = cfg.demo if cfg.uses_demo else None
    return launch(HRLContinuousRecipe, cfg, resume, functools.partial(load_task_demo, cfg), demo_source)


def load_task_demo(cfg: ContinuousConfig, path):
    """The demonstration at ``path``, validated for ``cfg``'s task (its validators registered first)."""
    from hrlfd.data.demo import load_demo

    cfg.task.register_validators()
    return load_demo(path, env_id=cfg.task.env_id)


def make_run_agent(cfg: ContinuousConfig, policy_state: dict, device: torch.device) -> ContinuousAgent:
    """The agent whose policy a run's saved ``policy_state`` fits (A², UOF: as many subtasks or options as the
    run had)."""
    return continuous_methods.run_agent(cfg, make_agent(cfg, device), policy_state)


def make_eval_env(cfg: ContinuousConfig, episodes: int, seed: int | None):
    """The evaluation env of a run's checkpoint: ``episodes`` envs seeded ``seed`` (default: the run's)."""
    seed = (cfg.seed + cfg.task.eval_seed_offset) if seed is None else seed
    return make_env(cfg, episodes, seed, evaluate=True), seed


def eval_steps(cfg: ContinuousConfig) -> int:
    return cfg.eval_steps


def rollout_info(cfg: ContinuousConfig) -> dict:
    """What ``hrlfd eval`` and ``hrlfd demo extract`` read of this family (see :mod:`hrlfd.evaluate`)."""
    task = cfg.task
    return {
        "env_id": task.env_id,
        "subgoal_kind": "relative",
        "has_success": task.has_success,
        "goal_dim": task.goal_dim,
    }


__all__ = [
    "Config",
    "ContinuousConfig",
    "HRLContinuousRecipe",
    "make_agent",
    "make_env",
    "make_losses",
    "train",
]
