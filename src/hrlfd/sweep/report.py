"""``hrlfd report <sweep_dir>``: per configuration of a sweep (its trials pooled over seeds), the IQM and median
of the final metric and of the frames to a target, with 95 % stratified-bootstrap intervals (``rliable``), as a
markdown table (``report.md``), numbers (``report.json``) and learning curves (``curves_<metric>.png``), with the
code the runs ran (the commits their ``run.json`` records, :func:`hrlfd.run.provenance.code_summary`)."""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from hrlfd.errors import HrlfdError
from hrlfd.run.provenance import code_summary
from hrlfd.sweep.driver import load_sweep
from hrlfd.sweep.grid import Trial
from hrlfd.sweep.stats import json_safe, seeds_label, summarize
from hrlfd.sweep.trial import read_rows

#: Each recipe's headline metric and the target its frames-to-target counts to: the Maze's 5.5 (its return is
#: 5.8 at the goal) and Meta-World's success rates as the benchmarks use them; for Ant, our choice (half the
#: episodes reach the goal; two thirds of HRAC's published 3.0 gather return). ``--metric/--target`` override.
TARGETS: dict[str, tuple[str, float]] = {
    "maze": ("eval_reward", 5.5),
    "ant_maze": ("eval_success", 0.5),
    "ant_gather": ("eval_reward", 2.0),
    "door_open": ("eval_success", 0.8),
    "drawer_open": ("eval_success", 0.9),
}


def config_label(trial: Trial) -> str:
    """A trial's configuration as a label: its name without the trailing ``s<seed>``."""
    label = re.sub(r"(^|-)s\d+$", "", trial.name)
    return label or trial.recipe


def group_trials(trials: Sequence[Trial]) -> dict[str, list[Trial]]:
    """Trials by configuration (recipe and overrides but the seed), labelled by :func:`config_label`."""
    groups: dict[tuple, list[Trial]] = {}
    for t in trials:
        groups.setdefault(t.group(), []).append(t)
    return {config_label(ts[0]): ts for ts in groups.values()}


def frames_label(x: float) -> str:
    """Frames as ``"420k"`` (one decimal below 10k), ``"∞"`` for never, ``"–"`` for no value."""
    if math.isnan(x):
        return "–"
    if math.isinf(x):
        return "∞"
    return f"{x / 1000:.{0 if x >= 10_000 else 1}f}k"


def interval_label(est: Sequence[float], fmt: Callable[[float], str]) -> str:
    """(point, low, high) as ``"point [low, high]"`` through ``fmt``; ``"–"`` without a point."""
    point, lo, hi = est
    return "–" if math.isnan(point) else f"{fmt(point)} [{fmt(lo)}, {fmt(hi)}]"


def value_label(x: float) -> str:
    """A metric's value to 3 significant digits, ``"∞"`` / ``"–"`` as :func:`frames_label`."""
    return frames_label(x) if math.isnan(x) or math.isinf(x) else f"{x:.3g}"


def report(
    sweep_dir: str | Path,
    metric: str | None = None,
    target: float | None = None,
    reps: int = 2000,
    plot: bool = True,
) -> tuple[str, dict[str, Any]]:
    """The table and numbers of a sweep's finished and unfinished runs (a run without an evaluation is left
    out and counted); ``metric``/``target`` default to :data:`TARGETS` of the trials' recipe."""
    sweep_dir = Path(sweep_dir)
    spec = load_sweep(sweep_dir)
    trials = spec["trials"]
    recipes = {t.recipe for t in trials}
    if metric is None or target is None:
        if len(recipes) != 1 or next(iter(recipes)) not in TARGETS:
            raise HrlfdError(f"name --metric and --target for a sweep over recipes {sorted(recipes)}")
        default_metric, default_target = TARGETS[next(iter(recipes))]
        metric = default_metric if metric is None else metric
        target = default_target if target is None else target
    rows_md, numbers, curves, with_rows = [], {}, {}, []
    for label, ts in group_trials(trials).items():
        runs = {}
        for i, t in enumerate(ts):
            rows = read_rows(spec["runs_dir"] / t.name / "metrics.csv")
            if rows:
                runs[t.seed() if t.seed() is not None else i] = rows
                with_rows.append((t.name, spec["runs_dir"] / t.name))
        if not runs:
            numbers[label] = {"trials": len(ts), "seeds": []}
            rows_md.append(f"| {label} | 0 of {len(ts)} | – | – | – | – | – | – |")
            continue
        s = summarize(runs, metric, target, reps=reps)
        s["trials"] = len(ts)
        numbers[label] = s
        curves[label] = [
            ([r["frames"] for r in rows], [r.get(metric, math.nan) for r in rows]) for rows in runs.values()
        ]
        med = s["median_frames_to_target"]
        rows_md.append(
            f"| {label} | {len(s['seeds'])} of {len(ts)} ({seeds_label(s['seeds'])}) | {frames_label(med)} | "
            f"{s['reached']}/{len(s['seeds'])} | {interval_label(s['iqm_frames_to_target'], frames_label)} | "
            f"{interval_label(s['iqm_final'], value_label)} | {value_label(s['median_final'])} | "
            f"{'–' if math.isnan(s['fps_median']) else format(s['fps_median'], '.0f')} |"
        )
    head = (
        f"| configuration | seeds with rows | frames to {metric} ≥ {target:g} (median, unreached = ∞) | reached | "
        f"frames to target: IQM (unreached = last frame) [95 % CI] | final {metric}: IQM [95 % CI] | "
        f"final {metric}: median | frames/s (median) |"
    )
    table = "\n".join([head, "|---" * 8 + "|", *rows_md])
    code_line, by_code = code_summary(with_rows)
    out = {"metric": metric, "target": target, "reps": reps, "configurations": numbers, "code": by_code}
    out["code_summary"] = code_line
    (sweep_dir / "report.md").write_text(
        f"Sweep `{sweep_dir.name}`: IQM intervals are 95 % stratified-bootstrap percentile intervals (rliable, "
        f"{reps} resamples, seed 0). {code_line}\n\n{table}\n"
    )
    (sweep_dir / "report.json").write_text(json.dumps(json_safe(out), indent=1) + "\n")
    if plot and curves:
        import numpy as np

        from hrlfd.plots import plot_curve_groups

        groups = {k: [(np.asarray(f, float), np.asarray(v, float)) for f, v in c] for k, c in curves.items()}
        out["figure"] = str(
            plot_curve_groups(groups, sweep_dir / f"curves_{metric}.png", metric=metric, threshold=target)
        )
    return table, out


__all__ = ["TARGETS", "config_label", "group_trials", "report"]
