"""One run's life around a recipe: directory, lock, saved config and demo, seeding, resume, logger, signals.

A recipe follows torchtune's recipe protocol (``setup`` / ``load_checkpoint`` / ``train`` / ``cleanup``);
:func:`launch` drives it. Nothing here is a base class: the recipe composes the :class:`Checkpointer`, the
:class:`StopOnSignal` and the :class:`~hrlfd.run.logging.RunLogger` it is handed.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path
from typing import Any, Protocol

import torch

from hrlfd.numerics import NonFiniteError
from hrlfd.run.checkpointer import Checkpointer
from hrlfd.run.logging import RunLogger
from hrlfd.run.signals import StopOnSignal


class Recipe(Protocol):
    """What :func:`launch` calls, in this order."""

    checkpointer: Checkpointer
    logger: RunLogger

    def __init__(self, cfg: Any, run_dir: Path, device: torch.device, demo: Any) -> None: ...

    def setup(self) -> None:
        """Build envs, networks, losses, optimizers, buffers (the same RNG draws in the same order every time)."""

    def buffers(self) -> dict: ...

    def load_checkpoint(self, state: dict[str, Any]) -> None: ...

    def train(self) -> None: ...

    def cleanup(self) -> None: ...


def launch(recipe_cls: type[Recipe], cfg: Any, resume: bool, load_demo, demo_source: str | None) -> Path:
    """Train ``cfg`` with ``recipe_cls``; returns the run directory.

    ``load_demo(path)`` loads and validates a demo of the recipe's task; ``demo_source`` is the demo a fresh run
    uses (None: none). ``resume=True`` continues the run in ``cfg.run_dir`` from its latest checkpoint (from
    scratch if it was killed before the first one); a finished run is extended when ``cfg.frames`` asks for more.
    """
    from hrlfd.data.demo import save_demo
    from hrlfd.errors import HrlfdError
    from hrlfd.run.directory import create_run_dir, resolve_device, run_info, save_config, seed_everything
    from hrlfd.run.lock import RunLock
    from hrlfd.run.provenance import life_record

    torch.set_num_threads(cfg.threads)
    device = resolve_device(cfg.device)
    if getattr(cfg, "cudagraphs", False) and device.type != "cuda":  # device=auto found no GPU
        raise HrlfdError(f"cudagraphs=true needs a CUDA device; device={cfg.device} resolved to {device}")
    if resume:
        run_dir = Path(cfg.run_dir)
        demo = load_demo(run_dir / "demo.pt") if (run_dir / "demo.pt").is_file() else None
    else:
        demo = load_demo(demo_source) if demo_source is not None else None
        run_dir = create_run_dir(cfg.run_dir, cfg.recipe, cfg.algo, cfg.seed)
        cfg.run_dir = str(run_dir)
    with RunLock(run_dir):
        info = run_info(run_dir, life_record(resumed=resume))
        if not resume:
            save_config(run_dir, cfg)
            if demo is not None:
                save_demo(demo, run_dir / "demo.pt")
        seed_everything(cfg.seed)
        recipe = recipe_cls(cfg, run_dir, device, demo)
        recipe.setup()
        stop = StopOnSignal()
        recipe.checkpointer = Checkpointer(run_dir, cfg.checkpoint_every, stop)
        state = recipe.checkpointer.load(recipe.buffers()) if resume else None  # CPU: RNG states stay CPU
        if state is not None and state["phase"] == "done" and (run_dir / "curve.png").is_file():
            if cfg.frames <= state["frames"]:
                print(f"run already finished at frame {state['frames']}", file=sys.stderr)
                return run_dir
            print(f"extending the run from frame {state['frames']} to {cfg.frames}", file=sys.stderr)
            state["phase"], state["collector"] = "main", {"exact": False}  # fresh episodes on new env seeds
            save_config(run_dir, cfg)
        recipe.logger = RunLogger(
            run_dir,
            cfg.logger,
            project=cfg.project,
            group=cfg.wandb_group,
            exp_name=run_dir.name,
            config=dataclasses.asdict(cfg),
            wandb_mode=cfg.wandb_mode,
            wandb_id=info["wandb_id"],
            resume_frames=None if state is None else state["frames"],
        )
        try:
            if state is not None:
                recipe.load_checkpoint(state)
            with stop:
                recipe.train()
            recipe.cleanup()
        except NonFiniteError as e:
            last = recipe.checkpointer.last_frames
            where = (
                f"the last good checkpoint is at frame {last}: hrlfd train --resume {run_dir}"
                if last is not None
                else "no checkpoint was written"
            )
            raise NonFiniteError(f"{e}; run stopped, {where}") from None
        finally:
            recipe.logger.close()
    return run_dir
