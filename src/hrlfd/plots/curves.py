"""Learning curves against frames: one run's curve, and per group of seeds the IQM with its bootstrap band."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from hrlfd.plots.intervals import interval_note, iqm_interval
from hrlfd.plots.rundir import group_runs, load_config, read_metrics, run_label
from hrlfd.plots.save import save_figure

__all__ = ["REWARD_THRESHOLDS", "plot_curve_groups", "plot_learning_curves", "plot_single_curve"]

#: Default horizontal line on ``eval_reward`` curves per recipe (the Maze's return is 5.8 at the goal).
REWARD_THRESHOLDS: dict[str, float] = {"maze": 5.5}

_MAX_GRID = 400


def _grid_for(curves: Sequence[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """The union of the curves' frames, or ``_MAX_GRID`` evenly spaced frames over their span if longer."""
    frames = np.concatenate([np.asarray(f, dtype=np.float64).ravel() for f, _ in curves])
    frames = np.unique(frames[np.isfinite(frames)])
    if frames.size > _MAX_GRID:
        frames = np.linspace(frames[0], frames[-1], _MAX_GRID)
    return frames


def _finite_curve(frames: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """The curve's finite points as float arrays, or None if it has none."""
    f = np.asarray(frames, dtype=np.float64).ravel()
    v = np.asarray(values, dtype=np.float64).ravel()
    if f.shape != v.shape:
        raise ValueError(f"frames and values differ in length: {f.shape} vs {v.shape}")
    ok = np.isfinite(f) & np.isfinite(v)
    if not ok.any():
        return None
    return f[ok], v[ok]


def _curve(metrics: dict[str, np.ndarray], metric: str) -> tuple[np.ndarray, np.ndarray] | None:
    if "frames" not in metrics or metric not in metrics:
        return None
    return _finite_curve(metrics["frames"], metrics[metric])


def plot_curve_groups(
    groups: Mapping[str, Sequence[tuple[np.ndarray, np.ndarray]]],
    out_path: str | Path,
    metric: str = "eval_reward",
    threshold: float | None = None,
    log_y: bool = False,
    title: str | None = None,
) -> Path:
    """One curve per group against frames: the IQM over the group's runs (mean of the middle 50% of runs) with
    its 95% stratified-bootstrap band (:func:`iqm_interval`, rliable, fixed seed), which stays within the runs'
    range.

    ``groups`` maps a legend label to its runs' ``(frames, values)`` curves (one per seed), drawn in the given
    order, colour ``Ck`` for the k-th label. Non-finite points are dropped; a curve left empty does not count,
    and a group left without curves is not drawn (it keeps its colour slot). The legend gives each group's
    number of curves n; a group with n = 1 is drawn without a band. The title is ``title`` (default
    ``"<metric> vs frames"``) over a second line naming the statistic and interval, or saying that no group has
    an interval. ``metric`` labels the y axis. ``threshold`` adds a dashed horizontal line; ``log_y`` a
    logarithmic y axis (symmetric-log when some value is ≤ 0). Raises ValueError if no group has a curve, or if
    a curve's frames and values differ in length. Returns the written PNG's path.
    """
    cleaned: list[tuple[str, list[tuple[np.ndarray, np.ndarray]]]] = []
    for label, curves in groups.items():
        kept = []
        for frames, values in curves:
            curve = _finite_curve(frames, values)
            if curve is not None:
                kept.append(curve)
        cleaned.append((label, kept))
    if not any(curves for _, curves in cleaned):
        raise ValueError(f"no group among {len(cleaned)} has a curve with finite points for {metric!r}")
    fig = Figure(figsize=(7.0, 4.5), dpi=110)
    ax = fig.add_subplot()
    positive, banded = True, False
    for i, (label, curves) in enumerate(cleaned):
        if not curves:
            continue
        positive = positive and all(bool(np.all(v > 0)) for _, v in curves)
        grid = _grid_for(curves)
        center, lo, hi = iqm_interval(curves, grid)
        color = f"C{i % 10}"
        marker = "o" if grid.size <= 3 else None
        ax.plot(grid, center, color=color, lw=1.8, marker=marker, label=f"{label} (n={len(curves)})")
        if len(curves) > 1:
            ax.fill_between(grid, lo, hi, color=color, alpha=0.2, lw=0)
            banded = True
    if threshold is not None:
        ax.axhline(threshold, color="k", ls="--", lw=1.0, label=f"threshold {threshold:g}")
    if log_y:
        ax.set_yscale("log" if positive else "symlog")
    note = interval_note() if banded else "one seed per group: no interval"
    ax.set_title(f"{title if title is not None else f'{metric} vs frames'}\n{note}", fontsize="medium")
    ax.set_xlabel("frames")
    ax.set_ylabel(metric)
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small", loc="best")
    fig.tight_layout()
    return save_figure(fig, out_path)


def plot_learning_curves(
    run_dirs: Iterable[str | Path],
    out_path: str | Path,
    metric: str = "eval_reward",
    threshold: float | None = None,
    by: Sequence[str] = (),
    log_y: bool = False,
) -> Path:
    """One curve per :func:`group_runs` group (``by``: config keys that split groups) against frames: the IQM
    over the group's seeds (mean of the middle 50% of runs) with its 95% stratified-bootstrap band
    (:func:`iqm_interval`, rliable, fixed seed), which stays within the seeds' range; drawn by
    :func:`plot_curve_groups` from each run's ``metrics.csv``.

    The legend gives each group's number of seeds n (runs with data for ``metric``); a group with n = 1 is
    drawn without a band. The title's second line names the statistic and interval. ``threshold`` adds a
    dashed horizontal line; ``log_y`` a logarithmic y axis (symmetric-log when some value is ≤ 0, e.g. a
    critic's Q). Runs whose ``metrics.csv`` lacks the metric are skipped; ValueError if none has it.
    Returns the written PNG's path.
    """
    run_dirs = [Path(d) for d in run_dirs]
    groups = {
        label: [c for c in (_curve(read_metrics(d), metric) for d in dirs) if c is not None]
        for label, dirs in group_runs(run_dirs, by).items()
    }
    if not any(groups.values()):
        raise ValueError(f"no run among {len(run_dirs)} has data for {metric!r}")
    recipes = sorted({str(load_config(d).get("recipe", "")) for d in run_dirs} - {""})
    title = f"{metric} vs frames" + (f" ({', '.join(recipes)})" if recipes else "")
    return plot_curve_groups(groups, out_path, metric=metric, threshold=threshold, log_y=log_y, title=title)


def plot_single_curve(run_dir: str | Path) -> Path:
    """Write ``run_dir/curve.png``: eval_reward against frames of one run (cheap; called after training).

    A single row is drawn as a marker. Raises ValueError if metrics.csv has no rows (or no eval_reward data).
    """
    run_dir = Path(run_dir)
    metrics = read_metrics(run_dir)
    n_rows = len(next(iter(metrics.values()))) if metrics else 0
    if n_rows == 0:
        raise ValueError(f"{run_dir / 'metrics.csv'} has no rows")
    curve = _curve(metrics, "eval_reward")
    if curve is None:
        raise ValueError(f"{run_dir / 'metrics.csv'} has no eval_reward data against frames")
    frames, values = curve
    order = np.argsort(frames, kind="stable")
    cfg = load_config(run_dir)
    fig = Figure(figsize=(6.0, 4.0), dpi=100)
    ax = fig.add_subplot()
    ax.plot(frames[order], values[order], marker="o", ms=3, lw=1.5)
    title = run_label(run_dir)
    if cfg.get("seed") is not None:
        title += f", seed {cfg['seed']}"
    if cfg.get("recipe") is not None:
        title = f"{cfg['recipe']}: {title}"
    ax.set_title(title)
    ax.set_xlabel("frames")
    ax.set_ylabel("eval_reward")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, run_dir / "curve.png")
