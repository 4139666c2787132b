"""Pieces every recipe's training loop shares: ψ training passes, running means, signal handling, RSS."""

from __future__ import annotations

import contextlib
import math
import os
import resource

import torch

from hrlfd.data.adjacency import AdjacencyGraph


def train_adjacency(losses, opt, graph: AdjacencyGraph, epochs: int, batch_size: int, device) -> float:
    """``epochs`` passes of the contrastive loss over all labelled cell pairs; returns the last epoch's mean."""
    pairs = graph.pairs().to(device)
    a, b, label = pairs["cell_a"], pairs["cell_b"], pairs["label"]
    n = label.shape[0]
    if n == 0:
        return float("nan")
    for _ in range(epochs):
        perm = torch.randperm(n, device=device)
        total = torch.zeros((), device=device)
        for start in range(0, n, batch_size):
            idx = perm[start : start + batch_size]
            loss, _ = losses.adjacency.contrastive(a[idx], b[idx], label[idx])
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            total += loss.detach()
    mean = total.item() / math.ceil(n / batch_size)
    graph.states_since_training = 0
    return mean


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
