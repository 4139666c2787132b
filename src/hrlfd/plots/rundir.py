"""Reading a training run directory: ``metrics.csv``, ``config.yaml`` labels and groups, ``*.pt`` payloads."""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "group_runs",
    "load_config",
    "load_pt",
    "read_metrics",
    "read_metrics_csv",
    "read_paths",
    "run_label",
    "to_numpy",
    "unique_names",
]


def read_metrics(run_dir: str | Path) -> dict[str, np.ndarray]:
    """Columns of ``run_dir/metrics.csv`` as float arrays: :func:`read_metrics_csv` of that file."""
    return read_metrics_csv(Path(run_dir) / "metrics.csv")


def read_metrics_csv(path: str | Path) -> dict[str, np.ndarray]:
    """Columns of one metrics CSV file (a run's ``metrics.csv``, or a copy of it under another name) as float
    arrays, keyed by the header's names (NaN for empty or non-numeric cells).

    A header-only file gives empty arrays. Raises FileNotFoundError if the file is missing.
    """
    path = Path(path)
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


def load_config(run_dir: Path) -> dict[str, Any]:
    """``run_dir/config.yaml`` as a plain dict (interpolations unresolved); ``{}`` if it is missing."""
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
    cfg = load_config(run_dir)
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
    recipes = {load_config(d).get("recipe") for d in dirs}
    with_recipe = len(recipes) > 1
    groups: dict[str, list[Path]] = {}
    for d in dirs:
        groups.setdefault(run_label(d, with_recipe=with_recipe, by=by), []).append(d)
    return {k: groups[k] for k in sorted(groups)}


def unique_names(run_dirs: Sequence[Path]) -> list[str]:
    """The runs' directory names, with ``_1``, ``_2``, … appended to repeats so that none collide."""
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


def load_pt(path: Path) -> dict[str, Any] | None:
    """The dict saved at ``path`` by ``torch.save`` (tensors only), or None if the file is missing."""
    if not path.is_file():
        return None
    import torch

    data = torch.load(path, map_location="cpu", weights_only=True)
    if not isinstance(data, dict):
        raise ValueError(f"{path} should hold a dict, got {type(data).__name__}")
    return data


def to_numpy(x: Any) -> np.ndarray:
    """A tensor or array-like as a NumPy array (tensors detached and moved to the CPU)."""
    if hasattr(x, "detach"):
        x = x.detach().cpu().numpy()
    return np.asarray(x)


def read_paths(data: dict[str, Any], grid: bool) -> tuple[np.ndarray, np.ndarray]:
    """``eval_paths.pt``'s ``(paths (N, T, D), mask (N, T))``; D = 2 on the Maze grid, D ≥ 2 elsewhere.

    A missing mask keeps every step. Raises ValueError for any other shape.
    """
    paths = to_numpy(data["paths"]).astype(np.float64)
    if paths.ndim == 2:
        paths = paths[None]
    if paths.ndim != 3 or (paths.shape[-1] != 2 if grid else paths.shape[-1] < 2):
        want = "(N, T, 2)" if grid else "(N, T, D ≥ 2)"
        raise ValueError(f"eval paths should be {want}, got shape {paths.shape}")
    mask = to_numpy(data["mask"]).astype(bool) if "mask" in data else np.ones(paths.shape[:2], dtype=bool)
    return paths, mask.reshape(paths.shape[:2])
