"""Per-configuration statistics over seeds, the field's way (Agarwal et al. 2021): interquartile means with
95 % stratified-bootstrap intervals from ``rliable``, and medians with an unreached target counted as +∞."""

from __future__ import annotations

import math
import statistics
import warnings
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

Row = Mapping[str, Any]


def value(row: Row, key: str) -> float:
    """``row[key]`` as a float; NaN when absent, empty or not a number."""
    v = row.get(key)
    if v is None:
        return math.nan
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def frames_to_target(rows: Sequence[Row], metric: str, target: float) -> float:
    """Frames of the first evaluation with ``metric ≥ target``; NaN if none reached it."""
    for r in rows:
        if value(r, metric) >= target:
            return value(r, "frames")
    return math.nan


def median_inf(xs: Sequence[float]) -> float:
    """Median with NaN (not reached) counted as +∞; NaN for no values."""
    if len(xs) == 0:
        return math.nan
    return float(statistics.median([math.inf if math.isnan(x) else float(x) for x in xs]))


def iqm_interval(values: Sequence[float], reps: int = 2000, seed: int = 0) -> tuple[float, float, float]:
    """``(IQM, lo, hi)``: the interquartile mean (25 % trimmed mean) of ``values`` and its 95 % stratified-
    bootstrap percentile interval (``rliable``, ``reps`` resamples, seeded by ``seed``).

    rliable 1.2's ``StratifiedBootstrap`` draws its resample indices from NumPy's global generator, not from the
    ``random_state`` it is given, so the global generator is seeded for the call (and its state restored after)
    to make the interval reproducible. Non-finite values are dropped; NaNs for none left.
    """
    from rliable import library as rly
    from rliable import metrics

    x = np.asarray([v for v in values if math.isfinite(v)], dtype=np.float64)
    if x.size == 0:
        return math.nan, math.nan, math.nan
    saved = np.random.get_state()
    np.random.seed(seed)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FutureWarning)  # arch: random_state → generator
            point, interval = rly.get_interval_estimates(
                {"x": x[:, None]},  # (runs, tasks = 1)
                lambda s: np.array([metrics.aggregate_iqm(s)]),
                reps=reps,
                random_state=np.random.RandomState(seed),
            )
    finally:
        np.random.set_state(saved)
    return float(point["x"][0]), float(interval["x"][0, 0]), float(interval["x"][1, 0])


def stability(
    rows: Sequence[Row], metric: str, target: float, level: float, until: float = math.inf
) -> float:
    """Share of the evaluations after the first ``metric ≥ target`` (up to ``until`` frames) with
    ``metric ≥ level``; NaN if the target was never reached or no evaluation follows it."""
    hit = next((i for i, r in enumerate(rows) if value(r, metric) >= target), None)
    if hit is None:
        return math.nan
    later = [value(r, metric) for r in rows[hit + 1 :] if value(r, "frames") <= until]
    if not later:
        return math.nan
    return sum(v >= level for v in later) / len(later)


def final_value(rows: Sequence[Row], key: str) -> float:
    """``key`` at the last evaluation (NaN if absent or empty there)."""
    return value(rows[-1], key) if rows else math.nan


def frames_per_second(rows: Sequence[Row]) -> float:
    """frames / wall_s at the last evaluation."""
    if not rows:
        return math.nan
    wall = value(rows[-1], "wall_s")
    return value(rows[-1], "frames") / wall if wall > 0 else math.nan


def summarize(
    runs: Mapping[int, Sequence[Row]], metric: str, target: float, reps: int = 2000, seed: int = 0
) -> dict[str, Any]:
    """One configuration's numbers from its runs' rows (``{seed: rows}``, runs with rows only): frames to the
    target (median with unreached = ∞; IQM with unreached = the run's last evaluated frame) and the final
    ``metric`` (IQM and median), each IQM with its interval."""
    seeds = sorted(runs)
    hit = {s: frames_to_target(runs[s], metric, target) for s in seeds}
    budget = {s: max(value(r, "frames") for r in runs[s]) for s in seeds}
    capped = [hit[s] if math.isfinite(hit[s]) else budget[s] for s in seeds]
    final = [final_value(runs[s], metric) for s in seeds]
    fps = [v for v in (frames_per_second(runs[s]) for s in seeds) if math.isfinite(v)]
    finite = [v for v in final if math.isfinite(v)]
    return {
        "seeds": seeds,
        "frames_to_target": hit,
        "budget": budget,
        "reached": sum(math.isfinite(v) for v in hit.values()),
        "median_frames_to_target": median_inf(list(hit.values())),
        "iqm_frames_to_target": iqm_interval(capped, reps, seed),
        "final": dict(zip(seeds, final)),
        "iqm_final": iqm_interval(final, reps, seed),
        "median_final": statistics.median(finite) if finite else math.nan,
        "fps_median": statistics.median(fps) if fps else math.nan,
    }


def json_safe(x: Any) -> Any:
    """JSON has no ∞/NaN: +∞ → ``"inf"``, NaN → null; containers recursively."""
    if isinstance(x, dict):
        return {str(k): json_safe(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [json_safe(v) for v in x]
    if isinstance(x, float):
        return None if math.isnan(x) else "inf" if math.isinf(x) else x
    return x


def seeds_label(seeds: Sequence[int]) -> str:
    """``[0, 1, 2, 3, 4]`` → ``"0–4"``, ``[0, 2, 3, 4, 7]`` → ``"0, 2–4, 7"``."""
    s = sorted(set(seeds))
    parts, i = [], 0
    while i < len(s):
        j = i
        while j + 1 < len(s) and s[j + 1] == s[j] + 1:
            j += 1
        parts.append(f"{s[i]}" if i == j else f"{s[i]}–{s[j]}")
        i = j + 1
    return ", ".join(parts)


__all__ = [
    "final_value",
    "frames_per_second",
    "frames_to_target",
    "iqm_interval",
    "json_safe",
    "median_inf",
    "seeds_label",
    "stability",
    "summarize",
    "value",
]
