"""When a run writes its checkpoint, and the stop a signal asks for (on :mod:`hrlfd.checkpoint`'s atomic format).

Composed by the recipes (no trainer base class): after every collector batch, the one point where nothing is in
flight but the collector's carrier, :meth:`Checkpointer.boundary` writes the periodic checkpoint and, when
:class:`~hrlfd.run.signals.StopOnSignal` caught SIGINT/SIGTERM, a checkpoint of this very state before raising
:class:`~hrlfd.run.signals.RunInterrupted`.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from hrlfd.checkpoint import load_checkpoint, save_checkpoint
from hrlfd.run.signals import RunInterrupted, StopOnSignal


class Checkpointer:
    """Checkpoints of ``run_dir`` every ``every`` frames (0: only the ones a recipe asks for).

    ``state_fn(collector)`` returns the run's whole state (the collector's carrier included when one is given);
    ``buffers`` are the replay buffers written beside it with TorchRL's ``dumps``.
    """

    def __init__(self, run_dir: Path, every: int, stop: StopOnSignal | None = None) -> None:
        self.run_dir, self.every, self.stop = Path(run_dir), every, stop
        self.next_at: float = every or math.inf
        self.last_frames: int | None = None  # frames of the newest checkpoint on disk
        self.info = {"checkpoint_mb": float("nan"), "checkpoint_s": float("nan")}

    def save(self, frames: int, state: dict[str, Any], buffers: dict) -> None:
        size, secs = save_checkpoint(self.run_dir, state, buffers)
        self.info = {"checkpoint_mb": size / 2**20, "checkpoint_s": secs}
        self.last_frames = frames

    def boundary(
        self, frames: int, collector, state_fn: Callable[[Any], dict[str, Any]], buffers: dict
    ) -> None:
        """After a batch (``collector``) or between phases (``None``): the periodic checkpoint, then the stop
        a signal asked for, after a checkpoint of this very state."""
        just_saved = False
        if frames >= self.next_at:
            self.save(frames, state_fn(collector), buffers)
            just_saved = True
            while self.next_at <= frames:
                self.next_at += self.every
        if self.stop is not None and self.stop.requested is not None:
            if not just_saved and (collector is None or self.last_frames != frames):
                self.save(frames, state_fn(collector), buffers)
            if collector is not None:
                from hrlfd.training import close_collector

                close_collector(collector)
            raise RunInterrupted(
                f"{self.stop.requested} at frame {frames}: checkpoint saved; "
                f"continue with: hrlfd train --resume {self.run_dir}"
            )

    def final(self, frames: int, state: dict[str, Any], buffers: dict) -> None:
        """The end-of-run checkpoint, with its size and write time on stderr."""
        self.save(frames, state, buffers)
        mb, secs = self.info["checkpoint_mb"], self.info["checkpoint_s"]
        print(f"checkpoint: {mb:.2f} MB written in {secs * 1000:.0f} ms", file=sys.stderr)

    def load(self, buffers: dict) -> dict[str, Any] | None:
        """The newest checkpoint's state (buffers filled in place), or None when none was written."""
        state = load_checkpoint(self.run_dir, buffers)
        if state is not None:
            self.last_frames = state["frames"]
            self.next_at = state["next_checkpoint"]
        return state
