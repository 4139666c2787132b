"""How the collector's worker processes start: from a fork server that has imported the run's modules once.

``import torchrl`` makes ``spawn`` the start method, so each of TorchRL's ``MultiSyncCollector`` workers is a fresh
interpreter that imports torch, tensordict, TorchRL and the env's modules again before its first step (seconds
of CPU each: ``docs/results/micro_benchmarks.md``). Under ``forkserver`` one server process does
those imports once, and every worker is a fork of it: the same clean, single-threaded, CUDA-free parent that
``spawn`` guarantees, with the imports already done. Pickling, seeding and the data workers return are the
same under both, so a run's metrics do not depend on which one started its workers (tested).
"""

from __future__ import annotations

import multiprocessing as mp
import sys
from collections.abc import Sequence
from multiprocessing.context import BaseContext

LIBRARIES = ("torch", "tensordict", "torchrl")


def preload_modules() -> list[str]:
    """The top-level torch/TensorDict/TorchRL packages and every ``hrlfd`` module this process has loaded
    (the recipe, its agent and its env among them), for the fork server to import before it forks."""
    top = [m for m in LIBRARIES if m in sys.modules]
    return top + sorted(m for m in sys.modules if m == "hrlfd" or m.startswith("hrlfd."))


def has_fork_server() -> bool:
    """Whether this platform's :mod:`multiprocessing` has a fork server (Linux and macOS; not Windows)."""
    return "forkserver" in mp.get_all_start_methods()


def fork_server_context(modules: Sequence[str]) -> BaseContext:
    """A context whose processes fork from this process's fork server, which imports ``modules`` before its first
    fork (``spawn`` where the platform has no fork server). A server already running keeps its preloads."""
    if not has_fork_server():
        return mp.get_context("spawn")
    mp.set_forkserver_preload(list(modules))
    return mp.get_context("forkserver")


def start_workers_from_forkserver() -> str:
    """Make ``forkserver`` the start method of the worker processes TorchRL's collectors start next, preloading
    :func:`preload_modules`; returns the method in force. Kept as it is where the platform has no fork server
    or a start method other than ``spawn`` (TorchRL's default) or ``forkserver`` was chosen by the caller.
    A fork server already running keeps its preloads; a module it lacks is imported by the worker itself."""
    current = mp.get_start_method(allow_none=True)
    if current not in (None, "spawn", "forkserver") or not has_fork_server():
        return current or mp.get_start_method()
    mp.set_start_method("forkserver", force=True)
    mp.set_forkserver_preload(preload_modules())
    return "forkserver"


__all__ = ["fork_server_context", "has_fork_server", "preload_modules", "start_workers_from_forkserver"]
