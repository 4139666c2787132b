"""What every recipe's training loop shares: ψ training passes, running means, signals, RSS, the resumable
trainer base and the ``train`` entry point."""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import resource
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch
from torchrl.envs import EnvBase

from hrlfd.checkpoint import (
    collector_state,
    env_runtime_state,
    load_collector_state,
    load_env_runtime_state,
    rng_state,
    save_checkpoint,
    set_rng_state,
)
from hrlfd.data.adjacency import AdjacencyGraph
from hrlfd.numerics import NonFiniteError, check_params


def train_adjacency(
    losses, opt, graph: AdjacencyGraph, epochs: int, batch_size: int, device, max_pairs: int | None = None
) -> float:
    """``epochs`` passes of the contrastive loss over the labelled cell pairs; returns the last epoch's mean.

    Every pair in every epoch (HRAC) by default; with ``max_pairs``, each epoch takes a fresh uniform sample of
    that many pairs without replacement (for 3-D goal spaces, where n cells give n(n−1)/2 pairs: 1.1M at HRAC's
    1500-cell capacity, ≈ 8 minutes per round on one core).
    """
    pairs = graph.pairs().to(device)
    a, b, label = pairs["cell_a"], pairs["cell_b"], pairs["label"]
    n = label.shape[0]
    if n == 0:
        return float("nan")
    per_epoch = n if max_pairs is None else min(n, max_pairs)
    for _ in range(epochs):
        perm = torch.randperm(n, device=device)[:per_epoch]
        total = torch.zeros((), device=device)
        for start in range(0, per_epoch, batch_size):
            idx = perm[start : start + batch_size]
            loss, _ = losses.adjacency.contrastive(a[idx], b[idx], label[idx])
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            total += loss.detach()
    mean = total.item() / math.ceil(per_epoch / batch_size)
    graph.states_since_training = 0
    return mean


def adam(params, lr: float, weight_decay: float = 0.0) -> torch.optim.Adam:
    """``torch.optim.Adam`` with the fused kernel: the same update rule, one kernel for all parameters (on these
    300-wide MLPs a step costs 0.16 ms instead of 0.57 ms on one CPU core; the manager steps once per HL
    transition, so this is ≈10 % of a Maze run)."""
    return torch.optim.Adam(params, lr=lr, weight_decay=weight_decay, fused=True)


def make_collector(
    env_fn: Callable[[], EnvBase],
    policy,
    *,
    frames_per_batch: int,
    total_frames: int,
    num_workers: int,
    seed: int,
    **device_kwargs,
):
    """TorchRL's ``Collector`` on ``env_fn()`` in this process (its carrier and env state checkpoint exactly), or
    with ``num_workers > 0`` a ``MultiSyncCollector`` over that many processes, batches stacked
    ``[workers, envs, T]``, ``frames_per_batch`` per worker. ``set_seed`` gives every worker its own env, torch and
    NumPy seeds; ``update_policy_weights_`` ships every parameter and buffer of ``policy`` (both levels, the
    manager's mode) to the workers."""
    from torchrl.collectors import Collector, MultiSyncCollector

    if num_workers > 0:
        collector = MultiSyncCollector(
            [env_fn] * num_workers,
            policy,
            frames_per_batch=frames_per_batch * num_workers,
            total_frames=total_frames,
            cat_results="stack",
            **device_kwargs,
        )
        collector.set_seed(seed)
        return collector
    return Collector(
        env_fn(),
        policy,
        frames_per_batch=frames_per_batch,
        total_frames=total_frames,
        auto_register_policy_transforms=False,
        **device_kwargs,
    )


class Means:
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

    def state_dict(self) -> dict:
        return {"sums": dict(self.sums), "counts": dict(self.counts)}

    def load_state_dict(self, state: dict) -> None:
        self.sums, self.counts = dict(state["sums"]), dict(state["counts"])


class RunInterrupted(KeyboardInterrupt):
    """SIGINT/SIGTERM: the run stopped at a batch boundary after writing a checkpoint."""


def rss_mb() -> float:
    """Current resident set size (Linux ``/proc/self/statm``; peak RSS elsewhere)."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
    except (OSError, ValueError, IndexError):
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


@contextlib.contextmanager
def stop_on_signals(trainer):
    """SIGINT/SIGTERM ask the trainer to checkpoint and stop at the next batch boundary."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, _frame):
        trainer.stop_signal = signal.Signals(signum).name

    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def progress_bar(cfg, initial: int = 0):
    """tqdm over the run's frames (``None`` with ``progress=false``)."""
    if not cfg.progress:
        return None
    from tqdm import tqdm

    return tqdm(
        total=cfg.frames,
        initial=initial,
        unit="frame",
        unit_scale=True,
        dynamic_ncols=True,
        desc=f"{cfg.recipe}/{cfg.algo}",
    )


class ResumableTrainer:
    """What every recipe's training loop shares: the state a checkpoint holds, checkpoint/stop at a batch
    boundary, the numerics-guard message, the system row. A subclass builds ``agent``, ``losses``, ``opts``,
    ``graph`` and ``eval_env``, calls :meth:`_init_loop_state`, and implements :meth:`buffers` and :meth:`_run`;
    :meth:`extra_state` / :meth:`load_extra_state` carry its own counters.

    Resuming rebuilds every object from the config, then :meth:`load_state_dict` restores networks, optimizers,
    graph, counters and RNG states; the collector's carrier and env state come back through the ``collector``
    entry, so a resumed single-process run reproduces the uninterrupted one.
    """

    cfg: Any
    run_dir: Path

    def _init_loop_state(self, phase: str) -> None:
        self.means = Means()
        self.phase = phase
        self.frames = 0
        self.next_eval = self.cfg.eval_every
        self.next_checkpoint = self.cfg.checkpoint_every or math.inf
        self.last_eval: dict[str, torch.Tensor] | None = None
        self.wall_before = 0.0  # wall time of the earlier lives of a resumed run
        self.checkpoint_info = {"checkpoint_mb": float("nan"), "checkpoint_s": float("nan")}
        self.checkpoint_frames: int | None = None
        self.stop_signal: str | None = None
        self.t0 = time.perf_counter()
        self.logger = None
        self.bar = None

    # ------------------------------------------------------------------ state
    def buffers(self) -> dict:
        raise NotImplementedError

    def modules(self) -> dict[str, torch.nn.Module]:
        return {
            "manager_loss": self.losses.manager,
            "controller_loss": self.losses.controller,
            "adjacency_network": self.agent.anet,
            "policy": self.agent.policy,
        }

    def extra_state(self) -> dict[str, Any]:
        return {}

    def load_extra_state(self, state: dict[str, Any]) -> None:
        pass

    def wall_s(self) -> float:
        return self.wall_before + time.perf_counter() - self.t0

    def state_dict(self, collector) -> dict:
        return {
            "recipe": self.cfg.recipe,
            "config": dataclasses.asdict(self.cfg),
            "phase": self.phase,
            "frames": self.frames,
            "next_eval": self.next_eval,
            "next_checkpoint": self.next_checkpoint,
            "wall_s": self.wall_s(),
            "modules": {k: m.state_dict() for k, m in self.modules().items()},
            "optimizers": {k: o.state_dict() for k, o in self.opts.items()},
            "graph": self.graph.state_dict(),
            "means": self.means.state_dict(),
            "last_eval": self.last_eval,
            "eval_env": env_runtime_state(self.eval_env),
            "collector": None if collector is None else {**collector_state(collector), "rng": rng_state()},
            **self.extra_state(),
            "rng": rng_state(),
        }

    def load_state_dict(self, state: dict) -> dict | None:
        """Restore everything but the collector; returns the collector's state for the recipe's collector."""
        for k, m in self.modules().items():
            m.load_state_dict(state["modules"][k])
        for k, o in self.opts.items():
            o.load_state_dict(state["optimizers"][k])
        self.graph.load_state_dict(state["graph"])
        self.means.load_state_dict(state["means"])
        self.phase, self.frames = state["phase"], state["frames"]
        self.next_eval, self.next_checkpoint = state["next_eval"], state["next_checkpoint"]
        self.wall_before, self.last_eval = state["wall_s"], state["last_eval"]
        self.checkpoint_frames = state["frames"]
        self.load_extra_state(state)
        load_env_runtime_state(self.eval_env, state["eval_env"])
        set_rng_state(state["rng"])
        self.t0 = time.perf_counter()
        return state["collector"]

    def checkpoint(self, collector) -> None:
        check_params(self.modules(), f"frame {self.frames} (checkpoint)")
        size, secs = save_checkpoint(self.run_dir, self.state_dict(collector), self.buffers())
        self.checkpoint_info = {"checkpoint_mb": size / 2**20, "checkpoint_s": secs}
        self.checkpoint_frames = self.frames

    def final_checkpoint(self) -> None:
        self.phase = "done"
        self.checkpoint(None)
        info = self.checkpoint_info
        print(
            f"checkpoint: {info['checkpoint_mb']:.2f} MB written in {info['checkpoint_s'] * 1000:.0f} ms",
            file=sys.stderr,
        )

    # ------------------------------------------------------------------ the loop
    def _boundary(self, collector) -> None:
        """After a batch (``collector``) or between phases (``None``, nothing in flight): the periodic
        checkpoint, and the stop a signal asked for (after a checkpoint of this very state)."""
        just_saved = False
        if self.frames >= self.next_checkpoint:
            self.checkpoint(collector)
            just_saved = True
            while self.next_checkpoint <= self.frames:
                self.next_checkpoint += self.cfg.checkpoint_every
        if self.stop_signal is not None:
            if not just_saved and (collector is None or self.checkpoint_frames != self.frames):
                self.checkpoint(collector)
            if collector is not None:
                collector.shutdown()
            raise RunInterrupted(
                f"{self.stop_signal} at frame {self.frames}: checkpoint saved; "
                f"continue with: hrlfd train --resume {self.run_dir}"
            )

    def log_system(self, wall: float) -> None:
        self.logger.log_system(
            {
                "frames": self.frames,
                "wall_s": wall,
                "fps": self.frames / max(wall, 1e-9),
                "rss_mb": rss_mb(),
                "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                **self.checkpoint_info,
            }
        )

    def _run(self, saved: dict | None) -> None:
        raise NotImplementedError

    def resumed_collector(self, build, total: int, seed: int, done: int, saved: dict | None):
        """The collector ``build(total, seed)`` returns, continuing ``saved`` (a checkpoint's ``collector`` entry).

        An exact entry (single process) restores the collector's carrier and env state, then the RNG state of the
        checkpoint, because building a collector runs the policy once (spec inference) and draws from the global
        RNG. An inexact one (worker processes, or an extended run) restarts the in-flight episodes: the remaining
        ``total − done`` frames on env seeds ``seed + done``, so no seed is reused.
        """
        exact = saved is not None and saved.get("exact")
        if saved is not None and not exact:
            total, seed = total - done, seed + done
        collector = build(total, seed)
        if exact:
            load_collector_state(collector, saved)
            set_rng_state(saved["rng"])
        return collector

    def extend_from(self, state: dict) -> None:
        """Turn the final ``state`` of a finished run into a resume point for more frames (``cfg.frames``): back
        to the learning phase, with a collector that starts fresh episodes on new env seeds (the final
        checkpoint holds no episode in flight)."""
        state["phase"] = "main"
        state["collector"] = {"exact": False}

    def run(self, logger, state: dict | None = None) -> None:
        self.logger = logger
        saved = self.load_state_dict(state) if state is not None else None
        self.bar = progress_bar(self.cfg, self.frames)
        try:
            self._run(saved)
        except NonFiniteError as e:
            where = (
                f"the last good checkpoint is at frame {self.checkpoint_frames}: "
                f"hrlfd train --resume {self.run_dir}"
                if self.checkpoint_frames is not None
                else "no checkpoint was written"
            )
            raise NonFiniteError(f"{e}; run stopped, {where}") from None
        finally:
            if self.bar is not None:
                self.bar.close()


def run_training(cfg, resume: bool, make_trainer, load_demo, demo_source) -> Path:
    """A recipe's ``train``: run directory, lock, config and demo, seeding, the trainer, the logger, resume.

    ``load_demo(path)`` loads and validates a demo of the recipe's task; ``demo_source`` is the demo a fresh
    run uses (None: none). ``resume=True`` continues the run in ``cfg.run_dir`` from its latest checkpoint (from
    scratch if it was killed before the first one); a finished run is left as it is.
    """
    from hrlfd.checkpoint import load_checkpoint
    from hrlfd.data.demo import save_demo
    from hrlfd.run_logging import RunLogger
    from hrlfd.runs import RunLock, create_run_dir, resolve_device, run_info, save_config, seed_everything

    torch.set_num_threads(cfg.threads)
    device = resolve_device(cfg.device)
    if resume:
        run_dir = Path(cfg.run_dir)
        demo = load_demo(run_dir / "demo.pt") if (run_dir / "demo.pt").is_file() else None
    else:
        demo = load_demo(demo_source) if demo_source is not None else None
        run_dir = create_run_dir(cfg.run_dir, cfg.recipe, cfg.algo, cfg.seed)
        cfg.run_dir = str(run_dir)
    with RunLock(run_dir):
        info = run_info(run_dir)
        if not resume:
            save_config(run_dir, cfg)
            if demo is not None:
                save_demo(demo, run_dir / "demo.pt")
        seed_everything(cfg.seed)
        trainer = make_trainer(cfg, run_dir, device, demo)
        state = load_checkpoint(run_dir, trainer.buffers()) if resume else None  # CPU: RNG states stay CPU
        if state is not None and state["phase"] == "done" and (run_dir / "curve.png").is_file():
            if cfg.frames <= state["frames"]:
                print(f"run already finished at frame {state['frames']}", file=sys.stderr)
                return run_dir
            # extend a finished run: learning goes on from its final state; the episodes start afresh
            print(f"extending the run from frame {state['frames']} to {cfg.frames}", file=sys.stderr)
            trainer.extend_from(state)
            save_config(run_dir, cfg)
        logger = RunLogger(
            run_dir,
            cfg.logger,
            project=cfg.project,
            exp_name=run_dir.name,
            config=dataclasses.asdict(cfg),
            wandb_mode=cfg.wandb_mode,
            wandb_id=info["wandb_id"],
            resume_frames=None if state is None else state["frames"],
        )
        try:
            with stop_on_signals(trainer):
                trainer.run(logger, state)
        finally:
            logger.close()
    return run_dir
