"""Interquartile means over seeds with stratified-bootstrap intervals (rliable) on a common frame grid.

At each grid point the runs' values are summarised by their interquartile mean (IQM), the mean of the middle
50% of runs, and a pointwise percentile interval of the stratified bootstrap of Agarwal et al. (2021,
"Deep RL at the edge of the statistical precipice"), drawn by ``rliable``.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from contextlib import contextmanager

import numpy as np

__all__ = ["BOOTSTRAP_REPS", "BOOTSTRAP_SEED", "interp_curve", "interval_note", "iqm", "iqm_interval"]

#: Bootstrap resamples per interval.
BOOTSTRAP_REPS = 2000
#: Seed of the bootstrap, so that a figure drawn twice from the same runs is the same.
BOOTSTRAP_SEED = 0
# Upper bound on the elements of one batch of tiled resamples (runs × grid points × resamples).
_MAX_BATCH = 4_000_000


def interval_note(confidence: float = 0.95) -> str:
    """The statistic and interval drawn by the learning-curve figures, for their subtitle."""
    return f"IQM, {confidence:.0%} stratified-bootstrap CI (rliable)"


def iqm(values: np.ndarray) -> np.ndarray:
    """Interquartile mean along axis 0 (runs): the values sorted, ⌊n/4⌋ dropped from each end, the remaining
    n − 2⌊n/4⌋ averaged.

    This equals ``scipy.stats.trim_mean(values, 0.25, axis=0)``, i.e. rliable's ``metrics.aggregate_iqm``
    taken per column; for n < 4 nothing is dropped and it is the plain mean.
    """
    values = np.sort(np.asarray(values, dtype=np.float64), axis=0)
    cut = values.shape[0] // 4
    return values[cut : values.shape[0] - cut].mean(axis=0)


def interp_curve(frames: np.ndarray, values: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """``values`` against ``frames`` linearly interpolated onto ``grid`` within the curve's own frame range.

    Non-finite points are dropped first; grid points outside ``[min frames, max frames]`` are NaN.
    Raises ValueError if ``frames`` and ``values`` differ in length.
    """
    frames = np.asarray(frames, dtype=np.float64).ravel()
    values = np.asarray(values, dtype=np.float64).ravel()
    if frames.shape != values.shape:
        raise ValueError(f"frames and values differ in length: {frames.shape} vs {values.shape}")
    ok = np.isfinite(frames) & np.isfinite(values)
    frames, values = frames[ok], values[ok]
    out = np.full(grid.shape, np.nan)
    if frames.size == 0:
        return out
    order = np.argsort(frames, kind="stable")
    frames, values = frames[order], values[order]
    inside = (grid >= frames[0]) & (grid <= frames[-1])
    out[inside] = np.interp(grid[inside], frames, values)
    return out


def iqm_interval(
    curves: Sequence[tuple[np.ndarray, np.ndarray]],
    grid: np.ndarray,
    *,
    reps: int = BOOTSTRAP_REPS,
    seed: int = BOOTSTRAP_SEED,
    confidence: float = 0.95,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """IQM over runs and its stratified-bootstrap interval, pointwise on ``grid``; ``(iqm, lo, hi)``.

    Each curve is ``(frames, values)``, interpolated onto ``grid`` by :func:`interp_curve`. At a grid point
    where n runs have a value x_1..x_n:

    * ``iqm`` is :func:`iqm` of x_1..x_n, the mean of the middle 50% of runs;
    * ``[lo, hi]`` is the percentile interval of the stratified bootstrap: ``reps`` times, n runs are drawn
      with replacement from x_1..x_n, independently at every grid point (rliable's ``StratifiedBootstrap``
      with the grid points as its tasks), and ``lo``, ``hi`` are the (1 − confidence)/2 and
      (1 + confidence)/2 quantiles of the resamples' IQMs.

    Each resample's IQM averages observed values, so ``min x ≤ lo ≤ hi ≤ max x``: the band never leaves the
    metric's range. n = 1 gives ``lo = hi = iqm = x_1``; n = 0 gives NaN. ``seed`` fixes the resamples.
    """
    grid = np.asarray(grid, dtype=np.float64)
    if grid.ndim != 1:
        raise ValueError(f"grid must be 1-D, got shape {grid.shape}")
    if len(curves) == 0:
        raise ValueError("iqm_interval needs at least one curve")
    if reps < 1 or not 0.0 < confidence < 1.0:
        raise ValueError(f"need reps ≥ 1 and 0 < confidence < 1, got reps={reps}, confidence={confidence}")
    ys = np.stack([interp_curve(f, v, grid) for f, v in curves])  # (runs, grid)
    center = np.full(grid.shape, np.nan)
    lo, hi = center.copy(), center.copy()
    valid = np.isfinite(ys)
    patterns, which = np.unique(valid.T, axis=0, return_inverse=True)
    which = which.ravel()
    with _seeded_global_numpy(seed):
        for k, rows in enumerate(patterns):
            if not rows.any():
                continue
            cols = np.flatnonzero(which == k)
            block = ys[np.ix_(rows, cols)]  # (runs with a value here, grid points)
            center[cols] = iqm(block)
            if block.shape[0] == 1:
                lo[cols] = hi[cols] = block[0]
            else:
                lo[cols], hi[cols] = _bootstrap_iqm(block, reps, confidence)
    return center, lo, hi


def _bootstrap_iqm(block: np.ndarray, reps: int, confidence: float) -> tuple[np.ndarray, np.ndarray]:
    """Percentile interval of the IQM of ``block`` (runs, points), resampling runs per point.

    ``StratifiedBootstrap`` resamples every column independently, so one draw of ``block`` tiled ``k`` times
    along the columns is ``k`` independent resamples of it: the resamples are drawn in a few large batches
    instead of one Python-level call per resample.
    """
    try:
        from rliable.library import StratifiedBootstrap
    except ImportError as e:
        raise ImportError(
            "learning-curve intervals need rliable: pip install 'rliable>=1.2' 'pandas<3'"
        ) from e

    n_points = block.shape[1]
    per_batch = max(1, _MAX_BATCH // block.size)
    stats = []
    for start in range(0, reps, per_batch):
        k = min(per_batch, reps - start)
        bootstrap = StratifiedBootstrap(np.tile(block, (1, k)))
        (resample,), _ = next(bootstrap.bootstrap(1))
        stats.append(iqm(resample).reshape(k, n_points))
    tail = 50.0 * (1.0 - confidence)
    lo, hi = np.percentile(np.concatenate(stats), [tail, 100.0 - tail], axis=0)
    return lo, hi


@contextmanager
def _seeded_global_numpy(seed: int) -> Iterator[None]:
    # rliable 1.2's StratifiedBootstrap draws its indices from NumPy's global generator and ignores the
    # generator it is given, so that one is seeded here and restored afterwards.
    saved = np.random.get_state()
    np.random.seed(seed)
    try:
        yield
    finally:
        np.random.set_state(saved)
