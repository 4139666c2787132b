"""The visited-cell graph with k-step adjacency labels (HRAC §2.2–2.3), built from trajectories.

Goal-space points are rounded to integer cells. Two cells are labelled adjacent when one was reached from the other
within 1 … k−1 steps of the same trajectory; the labels are symmetric, cells are self-adjacent, and labels are never
cleared. Collector batches arrive as ``[B, T]`` slices; the last k−1 rows of every env are carried over so that
pairs straddling two batches count too. TorchRL has no such structure; this is plain tensor bookkeeping.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict


class AdjacencyGraph:
    """Visited cells (``cells``, ``[n, d]`` int64) and their symmetric boolean adjacency matrix."""

    def __init__(self, k: int, goal_dim: int = 2, capacity: int = 1500) -> None:
        if k < 1:
            raise ValueError(f"k must be ≥ 1, got {k}")
        self.k, self.goal_dim, self.capacity = k, goal_dim, capacity
        self.cells = torch.zeros(0, goal_dim, dtype=torch.int64)
        self.matrix = torch.eye(capacity, dtype=torch.bool)
        self._index: dict[tuple[int, ...], int] = {}
        self._carry: tuple[torch.Tensor, torch.Tensor] | None = None
        self.states_since_training = 0

    def __len__(self) -> int:
        return self.cells.shape[0]

    def cell_indices(self, cells: torch.Tensor) -> torch.Tensor:
        """Index of every cell (any leading shape), registering unseen ones; −1 beyond capacity."""
        flat = cells.reshape(-1, self.goal_dim)
        uniq, inverse = torch.unique(flat, dim=0, return_inverse=True)
        idx = torch.empty(len(uniq), dtype=torch.int64)
        new = []
        for i, key in enumerate(map(tuple, uniq.tolist())):  # over distinct cells only
            j = self._index.get(key)
            if j is None and len(self._index) < self.capacity:
                j = self._index[key] = len(self._index)
                new.append(key)
            idx[i] = -1 if j is None else j
        if new:
            self.cells = torch.cat([self.cells, torch.tensor(new, dtype=torch.int64)])
        return idx[inverse].reshape(cells.shape[:-1])

    def add_batch(self, goals: torch.Tensor, traj_ids: torch.Tensor) -> None:
        """Mark k-step adjacency from ``goals`` ``[B, T, d]`` (φ(s) of consecutive states) and ``traj_ids`` ``[B, T]``."""
        goals, traj_ids = goals.detach().cpu(), traj_ids.detach().cpu()
        self.states_since_training += goals.shape[0] * goals.shape[1]
        cells = goals.round().to(torch.int64)
        if self._carry is not None and self._carry[0].shape[0] == cells.shape[0]:
            cells = torch.cat([self._carry[0], cells], dim=1)
            traj_ids = torch.cat([self._carry[1], traj_ids], dim=1)
        tail = self.k - 1
        self._carry = (cells[:, -tail:], traj_ids[:, -tail:]) if tail > 0 else None
        self._mark(cells, traj_ids)

    def add_trajectory(self, goals: torch.Tensor) -> None:
        """Mark one whole trajectory ``[T, d]`` (e.g. the demonstration's φ(s^D)); no carry, not counted."""
        cells = goals.detach().cpu().round().to(torch.int64).unsqueeze(0)
        self._mark(cells, torch.zeros(cells.shape[:2], dtype=torch.int64))

    def _mark(self, cells: torch.Tensor, traj_ids: torch.Tensor) -> None:
        idx = self.cell_indices(cells)
        for j in range(1, min(self.k, idx.shape[1])):  # over offsets 1..k−1, not over rows
            a, b = idx[:, :-j].reshape(-1), idx[:, j:].reshape(-1)
            keep = (traj_ids[:, :-j] == traj_ids[:, j:]).reshape(-1) & (a >= 0) & (b >= 0)
            a, b = a[keep], b[keep]
            self.matrix[a, b] = True
            self.matrix[b, a] = True

    def pairs(self) -> TensorDict:
        """All unordered pairs i < j of visited cells with their labels, as a TensorDict."""
        n = len(self)
        i, j = torch.triu_indices(n, n, offset=1)
        return TensorDict(
            cell_a=self.cells[i].float(),
            cell_b=self.cells[j].float(),
            label=self.matrix[i, j].float(),
            batch_size=[i.numel()],
        )

    def state_dict(self) -> dict:
        return {
            "k": self.k,
            "cells": self.cells.clone(),
            "matrix": self.matrix[: len(self), : len(self)].clone(),
            "states_since_training": self.states_since_training,
            "carry": None if self._carry is None else tuple(t.clone() for t in self._carry),
        }

    def load_state_dict(self, state: dict) -> None:
        self.cells = state["cells"].clone()
        n = len(self.cells)
        self.matrix = torch.eye(self.capacity, dtype=torch.bool)
        self.matrix[:n, :n] = state["matrix"]
        self._index = {tuple(c): i for i, c in enumerate(self.cells.tolist())}
        self.states_since_training = int(state["states_since_training"])
        self._carry = state["carry"]
