r"""HIRO's off-policy subgoal correction (Nachum et al. 2018), as HRAC's code (Zhang et al. 2020) applies it.

A high-level transition stores the subgoal g that the manager proposed when the controller was older. Before the
manager's critic learns from it, g is replaced by the candidate :math:`\tilde g` that best explains the actions the
controller actually took under the *current* controller :math:`\pi_l`:

.. math::
    \tilde g = \arg\max_{c \in C} \; -\tfrac12 \sum_{i=0}^{k-1}
        \big\lVert a_{kt+i} - \pi_l(s_{kt+i}, \tilde g_i(c)) \big\rVert_2^2,
    \qquad \tilde g_i(c) = c + \phi(s_{kt}) - \phi(s_{kt+i}),

(the Gaussian log-likelihood of the stored noisy actions, up to a constant; :math:`\tilde g_i` follows the goal
transition h inside the segment). The candidates C are the stored g, :math:`\Delta = \phi(s_{k(t+1)}) - \phi(s_{kt})`
and ``n_samples`` draws from :math:`\mathcal N(\Delta, (\tfrac12\,\mathrm{scale})^2)` clipped to ±scale. Only the
first ``length`` steps of a segment count (a segment cut by the episode's end is shorter than k).

For the Maze's categorical controller and absolute subgoals (:class:`CellSubgoalCorrection`) the score is the exact
log-likelihood :math:`\sum_i \log\pi_l(a_i \mid s_i, c)` and the candidates are the stored g and every free cell.

Everything is batched: one controller call on a ``(B, C, k)`` batch, no loop over rows or candidates. TorchRL has no
relabelling of this kind; :class:`SubgoalCorrection` applies it as a replay-buffer transform at sample time (the
role SB3's HER plays for goal relabelling), so a high-level buffer hands out corrected batches.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from tensordict import TensorDictBase
from torchrl.envs.transforms import Transform


def subgoal_candidates(
    subgoal: torch.Tensor,
    displacement: torch.Tensor,
    *,
    n_samples: int = 10,
    scale: torch.Tensor | float = 10.0,
    generator: torch.Generator | None = None,
) -> torch.Tensor:
    r"""(B, 2 + n_samples, d): [g, Δ, clip(Δ + ½·scale·ε_j, ±scale)], ε_j ~ N(0, I)."""
    scale_t = torch.as_tensor(scale, dtype=subgoal.dtype, device=subgoal.device).expand(subgoal.shape[-1])
    eps = torch.randn(
        (*subgoal.shape[:-1], n_samples, subgoal.shape[-1]),
        generator=generator,
        device=subgoal.device,
        dtype=subgoal.dtype,
    )
    samples = displacement.unsqueeze(-2) + 0.5 * scale_t * eps
    samples = torch.maximum(torch.minimum(samples, scale_t), -scale_t)
    return torch.cat([subgoal.unsqueeze(-2), displacement.unsqueeze(-2), samples], dim=-2)


@torch.no_grad()
def action_log_likelihood(
    controller: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
    candidates: torch.Tensor,
    obs_seq: torch.Tensor,
    action_seq: torch.Tensor,
    length: torch.Tensor,
    goal_dim: int = 2,
    precision: torch.dtype = torch.float32,
) -> torch.Tensor:
    r"""(B, C) scores :math:`-\tfrac12\sum_{i<\mathrm{length}} \lVert a_i - \pi_l(s_i, \tilde g_i(c))\rVert^2`.

    Args:
        controller: π_l(s, g) on tensors of any leading shape (it does its own x,y masking).
        candidates: (B, C, d); obs_seq: (B, k+1, S) (s_{kt} … s_{k(t+1)}); action_seq: (B, k, A);
        length: (B,) or (B, 1) number of valid steps.
        precision: ``torch.bfloat16`` runs the controller's B·C·k forward under autocast (the scores are summed in
            float32); it only ranks candidates, so it is meant for hardware with bfloat16 units (timings:
            ``docs/results/micro_benchmarks.md``).
    """
    b, c, _ = candidates.shape
    k = action_seq.shape[-2]
    states = obs_seq[:, :k]  # (B, k, S)
    phi = states[..., :goal_dim]
    offset = phi[:, :1] - phi  # φ(s_kt) − φ(s_kt+i), (B, k, d)
    goals = candidates.unsqueeze(-2) + offset.unsqueeze(1)  # (B, C, k, d)
    s = states.unsqueeze(1).expand(b, c, k, states.shape[-1])
    if precision == torch.float32:
        pred = controller(s, goals)  # (B, C, k, A)
    else:
        with torch.autocast(goals.device.type, dtype=precision):
            pred = controller(s, goals).float()
    sq = (action_seq.unsqueeze(1) - pred).square().sum(-1)  # (B, C, k)
    valid = torch.arange(k, device=sq.device) < length.reshape(b, 1, 1)
    return -0.5 * (sq * valid).sum(-1)


@torch.no_grad()
def off_policy_subgoal_correction(
    controller: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
    subgoal: torch.Tensor,
    obs_seq: torch.Tensor,
    action_seq: torch.Tensor,
    length: torch.Tensor,
    next_observation: torch.Tensor,
    *,
    n_samples: int = 10,
    scale: torch.Tensor | float = 10.0,
    goal_dim: int = 2,
    generator: torch.Generator | None = None,
    precision: torch.dtype = torch.float32,
) -> tuple[torch.Tensor, torch.Tensor]:
    r"""The relabelled subgoals :math:`\tilde g` (B, d) and the index of the chosen candidate (B,).

    Δ is :math:`\phi(s') - \phi(s_{kt})` with s' = ``next_observation`` (the segment's last state, also for a
    segment shorter than k). Ties go to the lowest index, i.e. to the stored subgoal.
    """
    start = obs_seq[:, 0, :goal_dim]
    displacement = next_observation[..., :goal_dim] - start
    cand = subgoal_candidates(subgoal, displacement, n_samples=n_samples, scale=scale, generator=generator)
    score = action_log_likelihood(controller, cand, obs_seq, action_seq, length, goal_dim, precision)
    best = score.argmax(-1)
    chosen = cand.gather(-2, best.reshape(-1, 1, 1).expand(-1, 1, cand.shape[-1])).squeeze(-2)
    return chosen, best


class CellSubgoalCorrection:
    r"""HIRO's correction for the Maze: a categorical controller, absolute subgoals, a finite goal space.

    The score of a candidate c is the exact log-likelihood of the segment's stored actions,
    :math:`\sum_{i<\mathrm{length}} \log\pi_l(a_i \mid s_i, c)` (absolute goals: h is the identity, so one c
    holds for the whole segment). The grid is small, so instead of HIRO's Gaussian draws around the cell reached
    the candidates are the stored g and *every* free cell: :meth:`refresh` tabulates
    :math:`\log\pi_l(\cdot \mid s, c)` for all free (s, c) pairs in one batched call (126² rows), and
    :meth:`correct` then scores a batch by gathering from the table. :meth:`controller_updated` counts the
    controller's updates and drops the table every ``refresh_every`` of them (the next :meth:`correct` rebuilds
    it), so the cells are scored by a controller up to ``refresh_every − 1`` updates old. The stored g is always
    scored by the current one. Both are far younger than the replay rows, which are up to 500 updates old. The
    count and the table are :meth:`state_dict` (a stale table cannot be rebuilt on resume).

    Args:
        logits_fn: (s, g) → logits over the actions, any leading shape.
        cells: (N, 2) the free cells (row, col); grid_shape: the grid's (rows, cols).
        refresh_every: controller updates between rebuilds of the table.
    """

    def __init__(
        self,
        logits_fn: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
        cells: torch.Tensor,
        grid_shape: tuple[int, int],
        refresh_every: int = 1,
    ) -> None:
        if refresh_every < 1:
            raise ValueError(f"refresh_every must be ≥ 1, got {refresh_every}")
        self.logits_fn, self.refresh_every, self.updates = logits_fn, refresh_every, 0
        self.cells = cells.float()
        self.index = torch.full(grid_shape, -1, dtype=torch.long, device=cells.device)
        rc = self.cells.long()
        self.index[rc[:, 0], rc[:, 1]] = torch.arange(len(rc), device=cells.device)
        self.table: torch.Tensor | None = None  # (N_s, N_g, A) log-probabilities

    @torch.no_grad()
    def refresh(self) -> None:
        n = len(self.cells)
        s = self.cells.unsqueeze(1).expand(n, n, 2)
        g = self.cells.unsqueeze(0).expand(n, n, 2)
        self.table = self.logits_fn(s, g).log_softmax(-1)

    def invalidate(self) -> None:
        """The next :meth:`correct` rebuilds the table."""
        self.table = None

    def controller_updated(self, n: int = 1) -> None:
        """The controller took ``n`` more updates: drop the table when a multiple of ``refresh_every`` is passed."""
        before, self.updates = self.updates, self.updates + n
        if before // self.refresh_every != self.updates // self.refresh_every:
            self.invalidate()

    def state_dict(self) -> dict:
        return {"updates": self.updates, "table": self.table}

    def load_state_dict(self, state: dict) -> None:
        self.updates, self.table = state["updates"], state["table"]

    @torch.no_grad()
    def correct(
        self,
        subgoal: torch.Tensor,
        obs_seq: torch.Tensor,
        action_seq: torch.Tensor,
        length: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        r"""The relabelled subgoals (B, 2) and the chosen candidate (B,): 0 = the stored g, 1 + j = free cell j.
        Ties go to the stored g. obs_seq: (B, k+1, 2); action_seq: (B, k) int; length: (B,) or (B, 1)."""
        if self.table is None:
            self.refresh()
        b, k = action_seq.shape
        states = obs_seq[:, :k].float()
        valid = torch.arange(k, device=states.device) < length.reshape(b, 1)  # (B, k)
        rc = states.long()
        s_idx = self.index[
            rc[..., 0].clamp(0, self.index.shape[0] - 1), rc[..., 1].clamp(0, self.index.shape[1] - 1)
        ]
        valid = valid & (s_idx >= 0)  # rows past a short segment hold padding, not a cell
        a = action_seq.long()
        lp_cells = self.table[s_idx.clamp(min=0)]  # (B, k, N_g, A)
        lp_cells = lp_cells.gather(-1, a.reshape(b, k, 1, 1).expand(b, k, lp_cells.shape[2], 1)).squeeze(-1)
        score_cells = (lp_cells * valid.unsqueeze(-1)).sum(1)  # (B, N_g)
        stored = self.logits_fn(states, subgoal.unsqueeze(1).expand(b, k, subgoal.shape[-1])).log_softmax(-1)
        score_stored = (stored.gather(-1, a.unsqueeze(-1)).squeeze(-1) * valid).sum(1, keepdim=True)
        best = torch.cat([score_stored, score_cells], dim=1).argmax(-1)
        cand = torch.cat([subgoal.unsqueeze(1), self.cells.to(subgoal.dtype).expand(b, -1, -1)], dim=1)
        return cand.gather(1, best.reshape(b, 1, 1).expand(b, 1, subgoal.shape[-1])).squeeze(1), best

    def correct_batch(self, batch: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
        """:meth:`correct` of a high-level batch's ``action`` (g), ``obs_seq``, ``action_seq`` and ``length``."""
        return self.correct(batch["action"], batch["obs_seq"], batch["action_seq"], batch["length"])


class SubgoalCorrection(Transform):
    """The off-policy correction as a sample-time transform of a high-level replay buffer (extends TorchRL's
    :class:`~torchrl.envs.transforms.Transform`; ``buffer.append_transform(SubgoalCorrection(fn))``).

    On every ``sample()`` the stored subgoal ``subgoal_key`` of each row is replaced by ``correct(batch)``'s
    relabelled g, and ``kept_key`` marks the rows whose stored g was kept (candidate 0). Nothing is written on
    ``extend``, and the transform has no state of its own (the buffer's checkpoint holds no code or weights of it):
    ``correct`` reads the live controller, e.g. :func:`off_policy_subgoal_correction` or
    :meth:`CellSubgoalCorrection.correct` over the batch's ``obs_seq``, ``action_seq`` and ``length``.
    """

    def __init__(
        self,
        correct: Callable[[TensorDictBase], tuple[torch.Tensor, torch.Tensor]],
        subgoal_key: str = "action",
        kept_key: str = "subgoal_kept",
    ) -> None:
        super().__init__(in_keys=[], out_keys=[kept_key])
        self.correct, self.subgoal_key, self.kept_key = correct, subgoal_key, kept_key

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        g, chosen = self.correct(tensordict)
        tensordict.set(self.subgoal_key, g)
        tensordict.set(self.kept_key, chosen == 0)
        return tensordict

    _call = forward

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        return tensordict
