"""Figures from training run directories: learning curves with 95% intervals, Maze heatmaps, evaluation paths.

A run directory holds ``config.yaml`` (``recipe``, ``algo``, ``seed``, ``demo``), ``metrics.csv`` (one row per
evaluation: ``frames``, ``wall_s``, ``eval_reward``, ``eval_success``, ...) and optionally ``eval_paths.pt`` (the
final evaluation's paths: Maze cells, or the continuous tasks' goal-space coordinates), ``demo.pt`` (the
demonstration, key ``"states"``) and, for the Maze, ``visits.pt`` (visitation counts at 0/50/100% of training).

Every figure is a :class:`matplotlib.figure.Figure` rendered by the Agg canvas: pyplot is never imported, so
nothing needs a display, no global figure state is kept and plotting from a training process leaks nothing.
:mod:`hrlfd.envs.maze` (which pulls in TorchRL) is imported only by the Maze figures, the MuJoCo arenas only by
the Ant paths.
"""

from __future__ import annotations

import csv
import math
import warnings
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure

__all__ = [
    "REWARD_THRESHOLDS",
    "group_runs",
    "mean_ci",
    "plot_heatmaps",
    "plot_learning_curves",
    "plot_paths",
    "plot_runs",
    "plot_single_curve",
    "read_metrics",
    "run_label",
    "t_quantile",
]

#: Default horizontal line on ``eval_reward`` curves per recipe (the Maze's return is 5.8 at the goal).
REWARD_THRESHOLDS: dict[str, float] = {"maze": 5.5}

# Two-sided 95% Student-t quantiles t_{0.975, df} for df = 1..30.
_T975 = (
    12.706205, 4.302653, 3.182446, 2.776445, 2.570582, 2.446912, 2.364624, 2.306004, 2.262157, 2.228139,
    2.200985, 2.178813, 2.160369, 2.144787, 2.131450, 2.119905, 2.109816, 2.100922, 2.093024, 2.085963,
    2.079614, 2.073873, 2.068658, 2.063899, 2.059539, 2.055529, 2.051831, 2.048407, 2.045230, 2.042272,
)  # fmt: skip
_Z975 = 1.959963985
_MAX_GRID = 400


# ----------------------------------------------------------------------------------------------------------- io
def read_metrics(run_dir: str | Path) -> dict[str, np.ndarray]:
    """Columns of ``run_dir/metrics.csv`` as float arrays (NaN for empty or non-numeric cells).

    A header-only file gives empty arrays. Raises FileNotFoundError if the file is missing.
    """
    path = Path(run_dir) / "metrics.csv"
    with path.open(newline="") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        if header is None:
            return {}
        names = [h.strip() for h in header]
        cols: list[list[float]] = [[] for _ in names]
        for row in reader:
            if not row or all(not c.strip() for c in row):
                continue
            for i in range(len(names)):
                cols[i].append(_to_float(row[i]) if i < len(row) else math.nan)
    return {n: np.asarray(c, dtype=np.float64) for n, c in zip(names, cols)}


def _to_float(cell: str) -> float:
    try:
        return float(cell)
    except ValueError:
        return math.nan


def _load_config(run_dir: Path) -> dict[str, Any]:
    path = run_dir / "config.yaml"
    if not path.is_file():
        return {}
    from omegaconf import OmegaConf

    cfg = OmegaConf.to_container(OmegaConf.load(path), resolve=False)
    return cfg if isinstance(cfg, dict) else {}


def _demo_name(demo: Any) -> str | None:
    if demo is None:
        return None
    s = str(demo).strip()
    if not s or s.lower() in ("null", "none"):
        return None
    return Path(s).stem if s.endswith(".pt") or "/" in s else s


def run_label(run_dir: str | Path, *, with_recipe: bool = False, by: Sequence[str] = ()) -> str:
    """Group label of a run: ``algo``, plus ``" (demo)"`` when a demo is set, e.g. ``"rbrs (maze_q4)"``.

    With ``with_recipe`` the recipe is prefixed (``"maze/rbrs (maze_q4)"``). ``by`` appends those config keys'
    values (``"rbrs (maze_q4) m=25"``; floats to 12 significant digits, ``0.005`` not ``0.005000000000000001``;
    a key the run's config lacks reads ``m=?``), so that runs differing in them form separate groups. A run
    without ``config.yaml`` is labelled by its directory name.
    """
    run_dir = Path(run_dir)
    cfg = _load_config(run_dir)
    if "algo" not in cfg:
        return run_dir.name
    label = str(cfg["algo"])
    demo = _demo_name(cfg.get("demo"))
    if demo:
        label = f"{label} ({demo})"
    if with_recipe and cfg.get("recipe") is not None:
        label = f"{cfg['recipe']}/{label}"
    for key in by:
        value = cfg.get(key, "?")
        label += f" {key}={value:.12g}" if isinstance(value, float) else f" {key}={value}"
    return label


def group_runs(run_dirs: Iterable[str | Path], by: Sequence[str] = ()) -> dict[str, list[Path]]:
    """Group run directories by :func:`run_label` (with the config keys ``by``), pooling seeds; labels sorted,
    runs in the given order.

    When the runs span more than one recipe, labels are prefixed with the recipe.
    """
    dirs = [Path(d) for d in run_dirs]
    recipes = {_load_config(d).get("recipe") for d in dirs}
    with_recipe = len(recipes) > 1
    groups: dict[str, list[Path]] = {}
    for d in dirs:
        groups.setdefault(run_label(d, with_recipe=with_recipe, by=by), []).append(d)
    return {k: groups[k] for k in sorted(groups)}


# ---------------------------------------------------------------------------------------------------- statistics
def t_quantile(df: int) -> float:
    """Quantile t_{0.975, df} of Student's t (the half-width factor of a two-sided 95% interval).

    Exact table for df ≤ 30, Cornish–Fisher expansion beyond (error < 1e-6).
    """
    if df < 1:
        raise ValueError(f"df must be ≥ 1, got {df}")
    if df <= len(_T975):
        return _T975[df - 1]
    z = _Z975
    return (
        z
        + (z**3 + z) / (4 * df)
        + (5 * z**5 + 16 * z**3 + 3 * z) / (96 * df**2)
        + (3 * z**7 + 19 * z**5 + 17 * z**3 - 15 * z) / (384 * df**3)
    )


def _interp_curve(frames: np.ndarray, values: np.ndarray, grid: np.ndarray) -> np.ndarray:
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


def mean_ci(
    curves: Sequence[tuple[np.ndarray, np.ndarray]], grid: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean over runs and 95% Student-t interval of curves interpolated onto a common ``grid``.

    Each curve is ``(frames, values)``; it is linearly interpolated only within its own frame range (NaN
    outside; NaN points are dropped first). At each grid point with ``n`` runs, the interval is
    ``mean ± t_{0.975, n−1} · s / √n`` (``s`` the sample standard deviation); ``n = 1`` gives
    ``lo = hi = mean``, ``n = 0`` gives NaN. Returns ``(mean, lo, hi)``, each shaped like ``grid``.
    """
    grid = np.asarray(grid, dtype=np.float64)
    if grid.ndim != 1:
        raise ValueError(f"grid must be 1-D, got shape {grid.shape}")
    if len(curves) == 0:
        raise ValueError("mean_ci needs at least one curve")
    ys = np.stack([_interp_curve(f, v, grid) for f, v in curves])  # (runs, grid)
    valid = np.isfinite(ys)
    n = valid.sum(0)
    total = np.where(valid, ys, 0.0).sum(0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(n > 0, total / np.maximum(n, 1), np.nan)
        sq = np.where(valid, (ys - mean) ** 2, 0.0).sum(0)
        std = np.sqrt(sq / np.maximum(n - 1, 1))
    tq = np.array([t_quantile(int(k) - 1) if k > 1 else 0.0 for k in n])
    half = np.where(n > 1, tq * std / np.sqrt(np.maximum(n, 1)), 0.0)
    return mean, mean - half, mean + half


def _grid_for(curves: Sequence[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    frames = np.concatenate([np.asarray(f, dtype=np.float64).ravel() for f, _ in curves])
    frames = np.unique(frames[np.isfinite(frames)])
    if frames.size > _MAX_GRID:
        frames = np.linspace(frames[0], frames[-1], _MAX_GRID)
    return frames


def _curve(metrics: dict[str, np.ndarray], metric: str) -> tuple[np.ndarray, np.ndarray] | None:
    if "frames" not in metrics or metric not in metrics:
        return None
    f, v = metrics["frames"], metrics[metric]
    ok = np.isfinite(f) & np.isfinite(v)
    if not ok.any():
        return None
    return f[ok], v[ok]


# ------------------------------------------------------------------------------------------------------ figures
def _save(fig: Figure, out_path: str | Path) -> Path:
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    FigureCanvasAgg(fig)
    fig.savefig(out_path, format="png")
    return out_path


def plot_learning_curves(
    run_dirs: Iterable[str | Path],
    out_path: str | Path,
    metric: str = "eval_reward",
    threshold: float | None = None,
    by: Sequence[str] = (),
    log_y: bool = False,
) -> Path:
    """One mean curve per :func:`group_runs` group (``by``: config keys that split groups), shaded with its 95%
    interval, against frames.

    The legend gives each group's number of seeds (runs with data for ``metric``); ``threshold`` adds a
    dashed horizontal line; ``log_y`` a logarithmic y axis (symmetric-log when some value is ≤ 0, e.g. a
    critic's Q). Runs whose ``metrics.csv`` lacks the metric are skipped; ValueError if none has it.
    Returns the written PNG's path.
    """
    run_dirs = [Path(d) for d in run_dirs]
    groups = group_runs(run_dirs, by)
    fig = Figure(figsize=(7.0, 4.5), dpi=110)
    ax = fig.add_subplot()
    colors = [f"C{i}" for i in range(10)]
    plotted, positive = 0, True
    for i, (label, dirs) in enumerate(groups.items()):
        curves = [c for c in (_curve(read_metrics(d), metric) for d in dirs) if c is not None]
        if not curves:
            continue
        positive = positive and all(bool(np.all(v > 0)) for _, v in curves)
        grid = _grid_for(curves)
        mean, lo, hi = mean_ci(curves, grid)
        color = colors[i % len(colors)]
        marker = "o" if grid.size <= 3 else None
        ax.plot(grid, mean, color=color, lw=1.8, marker=marker, label=f"{label} (n={len(curves)})")
        if len(curves) > 1:
            ax.fill_between(grid, lo, hi, color=color, alpha=0.2, lw=0)
        plotted += 1
    if plotted == 0:
        raise ValueError(f"no run among {len(run_dirs)} has data for {metric!r}")
    if threshold is not None:
        ax.axhline(threshold, color="k", ls="--", lw=1.0, label=f"threshold {threshold:g}")
    if log_y:
        ax.set_yscale("log" if positive else "symlog")
    recipes = sorted({str(_load_config(d).get("recipe", "")) for d in run_dirs} - {""})
    ax.set_title(f"{metric} vs frames" + (f" ({', '.join(recipes)})" if recipes else "") + ", mean ± 95% CI")
    ax.set_xlabel("frames")
    ax.set_ylabel(metric)
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small", loc="best")
    fig.tight_layout()
    return _save(fig, out_path)


def _load_pt(path: Path) -> dict[str, Any] | None:
    if not path.is_file():
        return None
    import torch

    data = torch.load(path, map_location="cpu", weights_only=True)
    if not isinstance(data, dict):
        raise ValueError(f"{path} should hold a dict, got {type(data).__name__}")
    return data


def _np(x: Any) -> np.ndarray:
    if hasattr(x, "detach"):
        x = x.detach().cpu().numpy()
    return np.asarray(x)


def _draw_walls(ax: Any, walls: np.ndarray) -> None:
    cmap = ListedColormap(["#404040"])
    ax.imshow(
        np.ma.masked_where(~walls, np.ones(walls.shape)), cmap=cmap, vmin=0, vmax=1, interpolation="nearest"
    )


def _maze_start_goal() -> tuple[tuple[int, int], tuple[int, int]]:
    """The Maze's start and goal as plot (x, y): its (row, col) cells are drawn as (col, row)."""
    from hrlfd.envs.maze import MAZE_GOAL, MAZE_START

    return (MAZE_START[1], MAZE_START[0]), (MAZE_GOAL[1], MAZE_GOAL[0])


def _mark_start_goal(ax: Any, start: Sequence[float] | None, goal: Sequence[float] | None) -> None:
    """Start and goal markers at (x, y); either may be None (not drawn)."""
    if start is not None:
        ax.plot(*start, marker="o", ms=9, color="tab:green", mec="k", ls="", label="start")
    if goal is not None:
        ax.plot(*goal, marker="*", ms=14, color="gold", mec="k", ls="", label="goal")


def _style_maze_axes(ax: Any, shape: tuple[int, int]) -> None:
    ax.set_xlim(-0.5, shape[1] - 0.5)
    ax.set_ylim(shape[0] - 0.5, -0.5)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])


def plot_heatmaps(run_dir: str | Path, out_path: str | Path) -> Path | None:
    """Panels of log(1 + visits) over the Maze at 0/50/100% of training, from ``run_dir/visits.pt``.

    One shared colour scale; walls drawn in grey, start and goal marked. Returns None if visits.pt is missing.
    """
    run_dir = Path(run_dir)
    data = _load_pt(run_dir / "visits.pt")
    if data is None:
        return None
    from hrlfd.envs.maze import wall_grid

    counts = _np(data["counts"]).astype(np.float64)
    if counts.ndim == 2:
        counts = counts[None]
    if counts.ndim != 3:
        raise ValueError(f"visits counts should be (K, H, W), got shape {counts.shape}")
    fractions = list(data.get("fractions", [k / max(len(counts) - 1, 1) for k in range(len(counts))]))
    walls = wall_grid().numpy()
    logc = np.log1p(np.clip(counts, 0.0, None))
    vmax = max(float(logc.max()), 1e-9)
    k = counts.shape[0]
    fig = Figure(figsize=(3.4 * k + 1.0, 3.3), dpi=110, layout="constrained")
    axes = fig.subplots(1, k, squeeze=False)[0]
    im = None
    for j, ax in enumerate(axes):
        im = ax.imshow(logc[j], cmap="viridis", vmin=0.0, vmax=vmax, interpolation="nearest")
        if walls.shape == logc.shape[1:]:
            _draw_walls(ax, walls)
        _mark_start_goal(ax, *_maze_start_goal())
        _style_maze_axes(ax, logc.shape[1:])
        frac = float(fractions[j]) if j < len(fractions) else math.nan
        ax.set_title(f"{frac:.0%} of training" if math.isfinite(frac) else f"panel {j}")
    fig.colorbar(im, ax=list(axes), shrink=0.85, label="log(1 + visits)")
    fig.suptitle(f"State visitation: {run_label(run_dir)} ({run_dir.name})")
    return _save(fig, out_path)


def _read_paths(data: dict[str, Any], grid: bool) -> tuple[np.ndarray, np.ndarray]:
    """``eval_paths.pt``'s ``(paths (N, T, D), mask (N, T))``; D = 2 on the Maze grid, D ≥ 2 elsewhere."""
    paths = _np(data["paths"]).astype(np.float64)
    if paths.ndim == 2:
        paths = paths[None]
    if paths.ndim != 3 or (paths.shape[-1] != 2 if grid else paths.shape[-1] < 2):
        want = "(N, T, 2)" if grid else "(N, T, D ≥ 2)"
        raise ValueError(f"eval paths should be {want}, got shape {paths.shape}")
    mask = _np(data["mask"]).astype(bool) if "mask" in data else np.ones(paths.shape[:2], dtype=bool)
    return paths, mask.reshape(paths.shape[:2])


def plot_paths(run_dir: str | Path, out_path: str | Path) -> Path | None:
    """The final evaluation's paths (thin, translucent, slightly jittered) over the demonstration (thick).

    Reads ``run_dir/eval_paths.pt`` and, if present, ``run_dir/demo.pt``; start and goal are marked. Maze runs are
    drawn on the grid; the other recipes in world (x, y) over their arena (:func:`world_arena`), unjittered.
    Returns None if eval_paths.pt is missing.
    """
    run_dir = Path(run_dir)
    data = _load_pt(run_dir / "eval_paths.pt")
    if data is None:
        return None
    recipe = str(_load_config(run_dir).get("recipe", "maze"))
    if recipe != "maze":
        return _plot_world_paths(run_dir, data, recipe, out_path)
    from hrlfd.envs.maze import wall_grid

    paths, mask = _read_paths(data, grid=True)
    walls = wall_grid().numpy()
    fig = Figure(figsize=(7.0, 4.6), dpi=110, layout="constrained")
    ax = fig.add_subplot()
    ax.imshow(np.where(walls, 0.25, 1.0), cmap="gray", vmin=0.0, vmax=1.0, interpolation="nearest")
    rng = np.random.default_rng(0)
    segments = []
    for i in range(paths.shape[0]):
        rc = paths[i][mask[i]]
        rc = rc[np.isfinite(rc).all(-1)]
        if len(rc) == 0:
            continue
        jitter = rng.uniform(-0.2, 0.2, size=2) + rng.normal(0.0, 0.03, size=rc.shape)
        xy = (rc + jitter)[:, ::-1]  # (col, row) → (x, y)
        segments.append(xy if len(xy) > 1 else np.repeat(xy, 2, axis=0))
    n = len(segments)
    alpha = float(np.clip(8.0 / max(n, 1), 0.08, 0.6))
    if segments:
        ax.add_collection(LineCollection(segments, colors="tab:blue", linewidths=0.8, alpha=alpha))
        ax.plot([], [], color="tab:blue", lw=0.8, label=f"agent ({n} episodes)")
    demo = _load_pt(run_dir / "demo.pt")
    if demo is not None and "states" in demo:
        states = _np(demo["states"]).astype(np.float64).reshape(-1, 2)
        ax.plot(states[:, 1], states[:, 0], color="tab:red", lw=3.5, alpha=0.85, label="demonstration")
    _mark_start_goal(ax, *_maze_start_goal())
    _style_maze_axes(ax, walls.shape)
    ax.legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title(f"Evaluation paths: {run_label(run_dir)} ({run_dir.name})")
    return _save(fig, out_path)


def world_arena(recipe: str) -> tuple[tuple[Any, ...], tuple[float, float] | None, float]:
    """``(walls, evaluation goal, success radius)`` of a continuous task in world (x, y): the Ant Maze's U blocks,
    goal (0, 16) and radius 5; the Ant Gather's four walls; nothing for Meta-World (its goal varies per variation).
    Walls are :class:`hrlfd.envs.ant_model.WallBox` (centre ``pos``, half-sizes ``size``)."""
    if recipe == "ant_maze":
        from hrlfd.envs.ant_maze import ANT_MAZE_EVAL_GOAL, ANT_MAZE_SUCCESS_DISTANCE
        from hrlfd.envs.ant_model import maze_walls

        return maze_walls(), ANT_MAZE_EVAL_GOAL, ANT_MAZE_SUCCESS_DISTANCE
    if recipe == "ant_gather":
        from hrlfd.envs.ant_model import gather_walls

        return gather_walls(), None, 0.0
    return (), None, 0.0


def _plot_world_paths(run_dir: Path, data: dict[str, Any], recipe: str, out_path: str | Path) -> Path:
    """:func:`plot_paths` for the continuous tasks: paths (N, T, D) and the demo's states drawn as their world
    (x, y) — the ant's torso, Meta-World's hand from above — over the arena of :func:`world_arena`."""
    from matplotlib.patches import Circle, Rectangle

    paths, mask = _read_paths(data, grid=False)
    walls, goal, radius = world_arena(recipe)
    fig = Figure(figsize=(6.4, 4.8), dpi=110, layout="constrained")
    ax = fig.add_subplot()
    for w in walls:
        corner = (w.pos[0] - w.size[0], w.pos[1] - w.size[1])
        ax.add_patch(Rectangle(corner, 2 * w.size[0], 2 * w.size[1], color="#404040", lw=0))
    segments = []
    for path, keep in zip(paths, mask):
        xy = path[keep][:, :2]
        xy = xy[np.isfinite(xy).all(-1)]
        if len(xy):
            segments.append(xy if len(xy) > 1 else np.repeat(xy, 2, axis=0))
    n = len(segments)
    if segments:
        alpha = float(np.clip(8.0 / n, 0.15, 0.8))
        ax.add_collection(LineCollection(segments, colors="tab:blue", linewidths=0.9, alpha=alpha))
        ax.plot([], [], color="tab:blue", lw=0.9, label=f"agent ({n} episodes)")
    demo = _load_pt(run_dir / "demo.pt")
    if demo is not None and "states" in demo:
        states = _np(demo["states"]).astype(np.float64)
        ax.plot(states[:, 0], states[:, 1], color="tab:red", lw=2.5, alpha=0.8, label="demonstration")
    start = np.mean([seg[0] for seg in segments], axis=0) if segments else None
    _mark_start_goal(ax, start, goal)
    if goal is not None:
        ax.add_patch(
            Circle(goal, radius, fill=False, ls="--", color="goldenrod", label=f"success radius {radius:g}")
        )
    ax.autoscale_view()
    ax.set_aspect("equal", adjustable="datalim")  # the box keeps its size, so the legend beside it fits
    hand = recipe not in ("ant_maze", "ant_gather")
    ax.set_xlabel("hand x (m)" if hand else "x")
    ax.set_ylabel("hand y (m)" if hand else "y")
    ax.legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title(f"Evaluation paths: {run_label(run_dir)} ({run_dir.name})")
    return _save(fig, out_path)


def _unique_names(run_dirs: Sequence[Path]) -> list[str]:
    names: list[str] = []
    seen: dict[str, int] = {}
    for d in run_dirs:
        name = d.resolve().name or "run"
        if name in seen:
            seen[name] += 1
            name = f"{name}_{seen[name]}"
        else:
            seen[name] = 0
        names.append(name)
    return names


def plot_runs(
    run_dirs: Iterable[str | Path],
    out_dir: str | Path,
    threshold: float | None = None,
    by: Sequence[str] = (),
    metrics: Sequence[str] = (),
    log_y: bool = False,
) -> list[Path]:
    """All figures for a set of runs: ``curves.png`` (eval_reward), ``success.png`` (eval_success, when any run
    has it), and per run ``heatmaps_<name>.png`` / ``paths_<name>.png`` when visits.pt / eval_paths.pt exist.
    Each of ``metrics`` (other metrics.csv columns, e.g. ``loss_controller_critic``) gets ``<metric>.png``, on a
    log axis with ``log_y``; a requested metric that no run logged raises ValueError.

    ``threshold`` defaults to :data:`REWARD_THRESHOLDS` of the runs' recipe when they all share one.
    Returns the written paths. Figures that cannot be drawn are skipped with a warning.
    """
    run_dirs = [Path(d) for d in run_dirs]
    if not run_dirs:
        raise ValueError("plot_runs needs at least one run directory")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if threshold is None:
        recipes = {_load_config(d).get("recipe") for d in run_dirs}
        if len(recipes) == 1:
            threshold = REWARD_THRESHOLDS.get(str(next(iter(recipes))))
    written: list[Path] = []
    for metric, name, thr in (
        ("eval_reward", "curves.png", threshold),
        ("eval_success", "success.png", None),
    ):
        try:
            written.append(
                plot_learning_curves(run_dirs, out_dir / name, metric=metric, threshold=thr, by=by)
            )
        except (ValueError, FileNotFoundError) as e:
            warnings.warn(f"skipped {name}: {e}", stacklevel=2)
    for metric in metrics:
        written.append(
            plot_learning_curves(run_dirs, out_dir / f"{metric}.png", metric=metric, by=by, log_y=log_y)
        )
    written += plot_run_figures(run_dirs, out_dir, _unique_names(run_dirs))
    return written


def plot_run_figures(
    run_dirs: Sequence[Path], out_dir: Path, names: Sequence[str] | None = None
) -> list[Path]:
    """Each run's visitation heatmaps and evaluation paths (``heatmaps_<name>.png``, ``paths_<name>.png``); a run
    that lacks what a figure needs is skipped with a warning."""
    written: list[Path] = []
    for d, name in zip(run_dirs, names or [Path(d).name for d in run_dirs]):
        for fn, prefix in ((plot_heatmaps, "heatmaps"), (plot_paths, "paths")):
            try:
                p = fn(d, Path(out_dir) / f"{prefix}_{name}.png")
            except (ValueError, KeyError, RuntimeError) as e:
                warnings.warn(f"skipped {prefix} of {d}: {e}", stacklevel=2)
                continue
            if p is not None:
                written.append(p)
    return written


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
    cfg = _load_config(run_dir)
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
    return _save(fig, run_dir / "curve.png")
