"""Resumable checkpoints: everything a run needs to continue as if it had never stopped.

A checkpoint is a directory ``<run_dir>/checkpoint/`` holding ``state.pt`` (networks, target networks,
optimizers, counters, RNG states, collector carrier and env runtime state, adjacency graph, …) and one
sub-directory per replay buffer written with TorchRL's :meth:`ReplayBuffer.dumps`. It is written as
``checkpoint.tmp/`` and swapped in by two renames (old → ``checkpoint.old/``, tmp → ``checkpoint/``), so a
write that dies at any moment leaves the previous checkpoint readable: :func:`load_checkpoint` falls back to
``checkpoint.old/`` when ``checkpoint/`` is missing or incomplete.

What TorchRL's ``Collector.state_dict`` leaves out (its docstring says runtime env state is not serialisable in
general) is added here for single-process collectors: the carrier TensorDict (the observation, subgoal, step
counters and segment buffers about to be acted on) and the base env's ``runtime_state()``.
"""

from __future__ import annotations

import os
import random
import shutil
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torchrl.data import ReplayBuffer

from hrlfd.errors import HrlfdError

CHECKPOINT = "checkpoint"
STATE_FILE = "state.pt"
FORMAT_VERSION = 1


# ---------------------------------------------------------------------------------------------- RNG
def rng_state() -> dict[str, Any]:
    """The global RNG states a run draws from: torch (CPU and every CUDA device), NumPy, Python."""
    state = {"torch": torch.get_rng_state(), "numpy": np.random.get_state(), "python": random.getstate()}
    if torch.cuda.is_available() and torch.cuda.is_initialized():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def set_rng_state(state: dict[str, Any]) -> None:
    torch.set_rng_state(state["torch"])
    np.random.set_state(state["numpy"])
    random.setstate(state["python"])
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


# ---------------------------------------------------------------------------------------------- collectors
def _base_env(env):
    return getattr(env, "base_env", env)


def env_runtime_state(env) -> dict[str, Any] | None:
    """The base env's ``runtime_state()`` (positions, step counters, generator), or None if it has none."""
    base = _base_env(env)
    return base.runtime_state() if hasattr(base, "runtime_state") else None


def load_env_runtime_state(env, state: dict[str, Any] | None) -> None:
    if state is not None:
        _base_env(env).load_runtime_state(state)


def collector_exact(collector) -> bool:
    """True when the collector's in-flight episodes can be saved exactly (single process, env with state)."""
    return hasattr(collector, "_carrier") and hasattr(_base_env(collector.env), "runtime_state")


def collector_state(collector) -> dict[str, Any]:
    """``Collector.state_dict()`` (frames, iteration, trajectory-id pool) without the policy weights (saved
    with the agent), plus the carrier and the env runtime state when the collector runs in this process.

    Multi-process collectors keep their envs in the workers: only the frame counter is saved and the
    in-flight episodes restart on resume.
    """
    sd = collector.state_dict()
    sd.pop("policy_state_dict", None)
    if not collector_exact(collector):
        return {"exact": False, "frames": int(sd.get("frames", 0))}
    return {
        "exact": True,
        "collector": sd,
        "carrier": collector._carrier.clone(),
        "env": env_runtime_state(collector.env),
    }


def load_collector_state(collector, state: dict[str, Any]) -> None:
    if not state.get("exact") or not collector_exact(collector):
        return
    sd = state["collector"]
    collector.load_state_dict(sd, strict=False)
    # load_state_dict starts fresh trajectories; the saved carrier continues the old ones instead.
    if "traj_pool" in sd:
        collector._traj_pool.load_state_dict(sd["traj_pool"])
    carrier = state["carrier"]
    if collector._carrier.device is not None:
        carrier = carrier.to(collector._carrier.device)
    collector._carrier.update(carrier)
    load_env_runtime_state(collector.env, state["env"])


# ---------------------------------------------------------------------------------------------- files
def _fsync_tree(root: Path) -> None:
    for path in root.rglob("*"):
        if path.is_file():
            with open(path, "rb") as f:
                os.fsync(f.fileno())


def _tree_bytes(root: Path) -> int:
    return sum(p.stat().st_size for p in root.rglob("*") if p.is_file())


def save_checkpoint(
    run_dir: Path, state: dict[str, Any], buffers: dict[str, ReplayBuffer] | None = None
) -> tuple[int, float]:
    """Write ``state`` and the replay ``buffers`` atomically; returns (bytes on disk, seconds taken)."""
    t0 = time.perf_counter()
    run_dir = Path(run_dir)
    tmp, final, old = (run_dir / f"{CHECKPOINT}{s}" for s in (".tmp", "", ".old"))
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    filled = {}
    for name, rb in (buffers or {}).items():
        filled[name] = len(rb) > 0
        if filled[name]:
            with warnings.catch_warnings():
                # A buffer restored by ``loads`` has no ``_last_cursor`` until its next write; TorchRL warns
                # because save hooks would need it. We register no hooks: the cursor lives in the writer state.
                warnings.filterwarnings("ignore", message="last_cursor is None")
                rb.dumps(tmp / name)
    torch.save({**state, "format": FORMAT_VERSION, "buffers": filled}, tmp / STATE_FILE)
    _fsync_tree(tmp)
    if final.exists():
        shutil.rmtree(old, ignore_errors=True)
        os.replace(final, old)
    os.replace(tmp, final)
    shutil.rmtree(old, ignore_errors=True)
    return _tree_bytes(final), time.perf_counter() - t0


def checkpoint_path(run_dir: Path) -> Path | None:
    """The complete checkpoint directory of ``run_dir`` (``checkpoint/``, else ``checkpoint.old/``), or None."""
    for name in (CHECKPOINT, f"{CHECKPOINT}.old"):
        path = Path(run_dir) / name
        if (path / STATE_FILE).is_file():
            return path
    return None


def load_checkpoint(
    run_dir: Path, buffers: dict[str, ReplayBuffer] | None = None, map_location="cpu"
) -> dict[str, Any] | None:
    """Load the latest complete checkpoint of ``run_dir`` into ``buffers``; returns its state (None if none)."""
    path = checkpoint_path(run_dir)
    if path is None:
        return None
    try:
        state = torch.load(path / STATE_FILE, map_location=map_location, weights_only=False)
    except Exception as e:
        raise HrlfdError(f"checkpoint '{path}' cannot be read ({type(e).__name__})") from None
    if state.get("format") != FORMAT_VERSION:
        raise HrlfdError(f"checkpoint '{path}' has format {state.get('format')!r}, expected {FORMAT_VERSION}")
    for name, rb in (buffers or {}).items():
        if state["buffers"].get(name):
            rb.loads(path / name)
    return state
