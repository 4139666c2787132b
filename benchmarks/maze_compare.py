"""Maze benchmark: named configurations × seeds → frames-to-5.5, final reward, stability, steps, speed.

A preset of ``hrlfd sweep``: each configuration is a named list of ``key=value`` overrides of ``hrlfd train
maze``; each (configuration, seed) is one trial of a Ray Tune sweep (one core each, ``--jobs`` at a time; the sweep
in ``<out>/sweeps/<time>``), its run in ``<out>/runs/<name>-s<seed>``, shared by every invocation with that
``--out``. Runs are resumable: a finished run is reported and not rerun, an unfinished one continues from its
checkpoint (``hrlfd train --resume``), any other is started afresh (:mod:`hrlfd.sweep.trial`). The script asserts nothing: it measures, from each run's ``metrics.csv``,

* frames to the first evaluation with ``eval_reward ≥ 5.5``: the median over seeds with an unreached seed
  counted as +∞ (so "∞" when half the seeds or more never got there), how many seeds reached it, and the IQM
  (interquartile mean) with an unreached seed counted as its frame budget (its last evaluated frame);
* the final evaluation's reward: IQM;
* stability: per seed that reached 5.5, the share of its later evaluations (up to ``--stable-until`` frames)
  with ``eval_reward ≥ 5.0``; the worst seed's share is reported;
* the final evaluation's ``eval_success_steps`` (mean over seeds) against the demo's length;
* frames per second (frames / wall_s at the last evaluation, median over seeds).

Both IQMs come with 95 % stratified-bootstrap percentile intervals from ``rliable`` (``--reps`` resamples,
a fixed seed, so the table is reproducible). It prints one markdown table and writes it to
``<out>/table.md`` (``table_<until/1000>k.md`` with ``--until``), the numbers to ``<out>/summary.json`` and
the learning curves (one group per configuration) via :func:`hrlfd.plots.plot_runs`.

Held-out protocol: settings are picked on seeds 0–4; the final table is reported on seeds 5–14, runs the
choice never saw (a separate ``--out``, so the picking runs do not leak into it)::

    # pick: every reading of the Maze recipe on seeds 0–4
    python benchmarks/maze_compare.py --configs benchmarks/configs/maze_readings.yaml --seeds 0-4 \\
        --frames 500000 --jobs 2 --out benchmarks/out/maze_readings
    # report: the chosen configurations on the held-out seeds 5–14
    python benchmarks/maze_compare.py --configs benchmarks/configs/maze_readings.yaml \\
        --only hrac hrl0 hrl_rs rbrs_today --seeds 5-14 --frames 500000 --out benchmarks/out/maze_heldout
    # re-summarize finished runs at 200k frames, starting none
    python benchmarks/maze_compare.py --configs benchmarks/configs/maze_readings.yaml --seeds 0-4 \\
        --out benchmarks/out/maze_readings --summary-only --until 200000
    # the generated set: algos × demo qualities (names "hrac", "rbrs q4", ...)
    python benchmarks/maze_compare.py --algos rbrs hrac --qualities 4 --seeds 0-4 --frames 500000

Further ``key=value`` arguments are passed to every fresh run (after ``--`` when they follow ``--only``).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import re
import shutil
import statistics
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from hrlfd.errors import HrlfdError
from hrlfd.run.provenance import code_summary
from hrlfd.sweep import stats
from hrlfd.sweep.report import frames_label, interval_label
from hrlfd.sweep.stats import final_value, seeds_label
from hrlfd.sweep.stats import json_safe as _json_num

THRESHOLD = 5.5  # the Maze's return is 5.8 at the goal
STABLE_LEVEL = 5.0
#: Overrides the script sets itself; a configuration may not set them.
RESERVED_KEYS = frozenset({"seed", "frames", "run_dir", "logger", "progress"})
NO_DEMO_ALGOS = ("hrl0", "hrac")

Row = Mapping[str, Any]


# ------------------------------------------------------------------------------------------ configuration sets
def load_config_set(path: str | Path) -> dict[str, list[str]]:
    """A YAML mapping ``name: [key=value, ...]`` as ``{name: overrides}``, in the file's order.

    Raises ValueError naming the problem: not a non-empty mapping, a value that is not a list, an entry that is
    not a ``key=value`` string, a key given twice in one configuration, a key the script sets itself
    (:data:`RESERVED_KEYS`), or two names that map to the same run directory.
    """
    import yaml

    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as e:
        raise ValueError(f"{path}: not valid YAML: {e}") from e
    if not isinstance(data, dict) or not data:
        raise ValueError(
            f"{path}: expected a non-empty mapping 'name: [key=value, ...]', got {type(data).__name__}"
        )
    configs: dict[str, list[str]] = {}
    for name, overrides in data.items():
        name = str(name).strip()
        if not name:
            raise ValueError(f"{path}: a configuration has an empty name")
        if not isinstance(overrides, list):
            raise ValueError(
                f"{path}: configuration {name!r} must be a list of key=value strings, "
                f"got {type(overrides).__name__} {overrides!r}"
            )
        configs[name] = check_overrides(name, overrides, where=str(path))
    check_dir_names(configs)
    return configs


def check_overrides(name: str | None, overrides: Sequence[Any], where: str = "") -> list[str]:
    """``overrides`` as a list of ``key=value`` strings; ValueError on a malformed, repeated or reserved key.

    ``name`` is the configuration's (None: the extra overrides of the command line), ``where`` its file.
    """
    what = ("" if not where else f"{where}: ") + (f"configuration {name!r}" if name else "extra overrides")
    out, seen = [], set()
    for item in overrides:
        if not isinstance(item, str) or "=" not in item or not item.split("=", 1)[0].strip():
            raise ValueError(f"{what}: entry {item!r} is not a key=value string")
        key = item.split("=", 1)[0].strip()
        if key in RESERVED_KEYS:
            raise ValueError(f"{what}: {key!r} is set by the script (per run), not here")
        if key in seen:
            raise ValueError(f"{what}: key {key!r} is given twice")
        seen.add(key)
        out.append(item.strip())
    return out


def check_dir_names(configs: Mapping[str, Sequence[str]]) -> None:
    """ValueError if two configuration names sanitise to the same run-directory name."""
    by_dir: dict[str, str] = {}
    for name in configs:
        d = safe_name(name)
        if d in by_dir:
            raise ValueError(f"configurations {by_dir[d]!r} and {name!r} share the run directory name {d!r}")
        by_dir[d] = name


def generated_config_set(algos: Sequence[str], qualities: Sequence[int]) -> dict[str, list[str]]:
    """The ``--algos/--qualities`` set: ``hrl0``/``hrac`` once without a demo (name ``algo``), every other algo
    once per demo quality (name ``algo q{Q}``, ``demo=maze_q{Q}``)."""
    configs: dict[str, list[str]] = {}
    for algo in algos:
        if algo in NO_DEMO_ALGOS:
            configs[algo] = [f"algo={algo}", "demo=null"]
        else:
            for q in qualities:
                configs[f"{algo} q{q}"] = [f"algo={algo}", f"demo=maze_q{q}"]
    return configs


def select_configs(configs: Mapping[str, list[str]], only: Sequence[str] | None) -> dict[str, list[str]]:
    """The configurations named in ``only`` (in that order), all of them when ``only`` is empty or None."""
    if not only:
        return dict(configs)
    unknown = [n for n in only if n not in configs]
    if unknown:
        hint = (
            " (key=value overrides must come before --only, or after --)"
            if any("=" in n for n in unknown)
            else ""
        )
        raise ValueError(f"unknown configuration(s) {unknown}{hint}; known: {list(configs)}")
    return {n: configs[n] for n in dict.fromkeys(only)}


def safe_name(name: str) -> str:
    """A configuration name as a directory name, as a sweep names its trials (:func:`hrlfd.sweep.grid.safe_name`)."""
    from hrlfd.sweep.grid import safe_name as sweep_safe_name

    return sweep_safe_name(name)


def run_dir_for(out: Path, name: str, seed: int) -> Path:
    return out / "runs" / safe_name(f"{name}-s{seed}")


def demo_quality(overrides: Sequence[str]) -> int | None:
    """N of a ``demo=maze_qN`` override (the last ``demo=`` wins), else None (no demo, or another one)."""
    demo = None
    for item in overrides:
        key, value = item.split("=", 1)
        if key.strip() == "demo":
            demo = value.strip()
    m = re.fullmatch(r"maze_q(\d+)", demo or "")
    return int(m.group(1)) if m else None


def parse_seeds(items: Sequence[str]) -> list[int]:
    """Seeds from ``["0", "1"]`` or ranges ``["5-14"]`` (inclusive), duplicates dropped, order kept."""
    seeds: list[int] = []
    for item in items:
        m = re.fullmatch(r"(\d+)[-–](\d+)", item.strip())
        seeds.extend(range(int(m.group(1)), int(m.group(2)) + 1) if m else [int(item)])
    return list(dict.fromkeys(seeds))


# ---------------------------------------------------------------------------------------------------- running
def run_state(run_dir: Path) -> str:
    """``"done"``, ``"resume"`` or ``"fresh"``, as a sweep trial decides (:func:`hrlfd.sweep.trial.run_state`)."""
    from hrlfd.sweep.trial import run_state as trial_state

    return trial_state(run_dir)


def run_configs(
    out: Path,
    configs: Mapping[str, Sequence[str]],
    seeds: Sequence[int],
    frames: int,
    extra: Sequence[str],
    jobs: int,
) -> list[str]:
    """Every (configuration, seed) as a trial of one ``hrlfd sweep`` (Ray Tune, ``jobs`` at a time), its run in
    ``<out>/runs``; returns the trials that errored or did not finish."""
    from hrlfd.sweep import create_sweep, failed_trials, make_trials, run_sweep

    grid = [f"seed={','.join(map(str, seeds))}", f"frames={frames}", "logger=none", *extra]
    trials = make_trials("maze", grid, configs)
    sweep_dir = create_sweep(
        out / "sweeps" / time.strftime("%Y%m%d-%H%M%S"), trials, jobs, runs_dir=out / "runs"
    )
    statuses = run_sweep(sweep_dir, max_concurrent=jobs)
    for name, status in statuses.items():
        print(f"{name}: {status}", flush=True)
    return failed_trials(statuses)


# ------------------------------------------------------------------------------------------------- statistics
def read_rows(run_dir: Path, until: int | None = None) -> list[dict[str, float]]:
    """``metrics.csv`` as rows of floats (NaN for empty cells, as a sweep trial reads them), those up to ``until``
    frames when given."""
    from hrlfd.sweep.trial import read_rows as trial_rows

    return [r for r in trial_rows(run_dir / "metrics.csv") if until is None or r["frames"] <= until]


def frames_to_threshold(rows: Sequence[Row], threshold: float = THRESHOLD) -> float:
    """Frames of the first evaluation with ``eval_reward ≥ threshold``; NaN if none reached it."""
    return stats.frames_to_target(rows, "eval_reward", threshold)


def stability(
    rows: Sequence[Row], until: float = 500_000, threshold: float = THRESHOLD, level: float = STABLE_LEVEL
) -> float:
    """Share of the evaluations after the first ``eval_reward ≥ threshold`` (up to ``until`` frames) with
    ``eval_reward ≥ level``; NaN if the threshold was never reached or no evaluation follows it."""
    return stats.stability(rows, "eval_reward", threshold, level, until)


def summarize_config(
    runs: Mapping[int, Sequence[Row]], reps: int = 2000, seed: int = 0, stable_until: float = 500_000
) -> dict[str, Any]:
    """The table's numbers for one configuration from its runs' rows (``{seed: rows}``, runs with rows only)."""
    base = stats.summarize(runs, "eval_reward", THRESHOLD, reps, seed)
    seeds = base["seeds"]
    stab = {s: stability(runs[s], stable_until) for s in seeds}
    stab_ok = [v for v in stab.values() if math.isfinite(v)]
    steps = [v for v in (final_value(runs[s], "eval_success_steps") for s in seeds) if math.isfinite(v)]
    return {
        "seeds": seeds,
        "frames_to_threshold": base["frames_to_target"],
        "budget": base["budget"],
        "reached": base["reached"],
        "median_frames_to_threshold": base["median_frames_to_target"],
        "iqm_frames_to_threshold": base["iqm_frames_to_target"],
        "final_reward": base["final"],
        "iqm_final_reward": base["iqm_final"],
        "stability": stab,
        "stability_worst": min(stab_ok) if stab_ok else math.nan,
        "stability_seeds": len(stab_ok),
        "final_success_steps_mean": statistics.mean(steps) if steps else math.nan,
        "final_success_steps_seeds": len(steps),
        "fps_median": base["fps_median"],
    }


# ------------------------------------------------------------------------------------------------------ output
def table_row(name: str, s: Mapping[str, Any], demo: str) -> str:
    n = len(s["seeds"])
    stab = "–" if math.isnan(s["stability_worst"]) else f"{s['stability_worst']:.2f} ({s['stability_seeds']})"
    steps = s["final_success_steps_mean"]
    steps_txt = "–" if math.isnan(steps) else f"{steps:.1f}"
    if 0 < s["final_success_steps_seeds"] < n:
        steps_txt += f" ({s['final_success_steps_seeds']}/{n})"
    med = s["median_frames_to_threshold"]
    return (
        f"| {name} | {n} ({seeds_label(s['seeds'])}) | {'∞ (not reached)' if math.isinf(med) else frames_label(med)} | "
        f"{s['reached']}/{n} | {interval_label(s['iqm_frames_to_threshold'], frames_label)} | "
        f"{interval_label(s['iqm_final_reward'], lambda v: f'{v:.2f}')} | {stab} | {steps_txt} | {demo} | "
        f"{'–' if math.isnan(s['fps_median']) else format(s['fps_median'], '.0f')} |"
    )


def markdown_table(rows: Sequence[str]) -> str:
    head = (
        f"| config | seeds | frames to {THRESHOLD} (median, unreached = ∞) | reached | "
        f"frames to {THRESHOLD}: IQM (unreached = budget) [95 % CI] | final reward: IQM [95 % CI] | "
        f"stable ≥ {STABLE_LEVEL} after {THRESHOLD} (worst seed; seeds) | final steps to goal (mean) | "
        "demo steps | frames/s (median) |"
    )
    return "\n".join([head, "|---" * 10 + "|", *rows])


def demo_steps(quality: int | None) -> str:
    """The shipped demo's steps, and whether it reached the goal (for the "fewer steps than the demo" check)."""
    if quality is None:
        return "–"
    from hrlfd.data.demo import load_demo, maze_reached_goal

    demo = load_demo(f"maze_q{quality}")
    return f"{len(demo)}" + ("" if maze_reached_goal(demo) else " (timeout)")


def _peak_rss(run_dir: Path) -> float:
    """From ``system.csv`` (runs since resumable checkpoints), else the older ``metrics.csv`` column."""
    path = run_dir / "system.csv" if (run_dir / "system.csv").is_file() else run_dir / "metrics.csv"
    rows = list(csv.DictReader(path.read_text().splitlines()))
    return max(
        (v for v in (stats.value(r, "peak_rss_mb") for r in rows) if math.isfinite(v)), default=math.nan
    )


def plot_by_config(dirs_by_config: Mapping[str, Mapping[int, Path]], out: Path) -> list[Path]:
    """Learning curves with one group per configuration, plus per-run heatmaps and paths.

    :func:`hrlfd.plots.plot_runs` groups runs by their config's ``algo (demo)``, which would pool configurations
    that differ only in other keys. A run directory without ``config.yaml`` is labelled by its directory name, so
    the curves are drawn from views ``<out>/plot_view/s<seed>/<name>/metrics.csv`` (links to the runs'), pooling
    the seeds of each name; the per-run figures come from the run directories themselves.
    """
    from hrlfd.plots import plot_run_figures, plot_runs

    view = out / "plot_view"
    if view.exists():
        shutil.rmtree(view)
    views, runs = [], []
    for name, dirs in dirs_by_config.items():
        for seed, d in dirs.items():
            v = view / f"s{seed}" / safe_name(name)
            v.mkdir(parents=True)
            try:
                os.symlink((d / "metrics.csv").resolve(), v / "metrics.csv")
            except OSError:
                shutil.copyfile(d / "metrics.csv", v / "metrics.csv")
            views.append(v)
            runs.append(d)
    return plot_runs(views, out, threshold=THRESHOLD) + plot_run_figures(runs, out)


# --------------------------------------------------------------------------------------------------------- main
def main(argv: Sequence[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--configs", type=Path, default=None, help="YAML mapping name: [key=value, ...]")
    p.add_argument("--only", nargs="+", default=None, metavar="NAME", help="run/summarize only these configs")
    p.add_argument("--algos", nargs="+", default=None, help="without --configs: algos (default all four)")
    p.add_argument("--qualities", nargs="+", type=int, default=None, help="without --configs (default 3 4 5)")
    p.add_argument("--seeds", nargs="+", default=["0-4"], help="seeds or ranges, e.g. 0 1 2 or 5-14")
    p.add_argument("--frames", type=int, default=500_000)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--out", type=Path, default=Path("benchmarks/out/maze_compare"))
    p.add_argument("--until", type=int, default=None, help="summarize the evaluations up to this many frames")
    p.add_argument(
        "--stable-until", type=int, default=500_000, help="stability counts evaluations up to here"
    )
    p.add_argument("--reps", type=int, default=2000, help="bootstrap resamples of the IQM intervals")
    p.add_argument("--bootstrap-seed", type=int, default=0)
    p.add_argument("--summary-only", action="store_true", help="summarize finished runs; start none")
    p.add_argument("extra", nargs="*", help="key=value overrides passed to every fresh run")
    a = p.parse_args(argv)
    try:
        if a.configs is not None:
            if a.algos is not None or a.qualities is not None:
                p.error("--configs replaces --algos/--qualities; give one or the other")
            configs = load_config_set(a.configs)
        else:
            configs = generated_config_set(
                a.algos or ["hrl0", "hrac", "hrl_rs", "rbrs"], a.qualities or [3, 4, 5]
            )
        configs = select_configs(configs, a.only)
        extra = check_overrides(None, a.extra)
        seeds = parse_seeds(a.seeds)
    except ValueError as e:
        p.error(str(e))
    jobs = [(name, overrides, s) for name, overrides in configs.items() for s in seeds]
    try:
        failed = [] if a.summary_only else run_configs(a.out, configs, seeds, a.frames, extra, a.jobs)
    except HrlfdError as e:  # a sweep directory in use (another maze_compare on the same --out), say
        raise SystemExit(f"maze_compare: {e}") from None
    dirs = [run_dir_for(a.out, name, s) for name, _, s in jobs]

    runs: dict[str, dict[int, list[dict[str, float]]]] = {name: {} for name in configs}
    run_dirs: dict[str, dict[int, Path]] = {name: {} for name in configs}
    unfinished = []
    for (name, _, s), d in zip(jobs, dirs):
        if not (d / "metrics.csv").is_file():
            continue
        rows = read_rows(d, a.until)
        if rows:
            runs[name][s] = rows
            run_dirs[name][s] = d
            if run_state(d) != "done":
                unfinished.append(d.name)
    summaries: dict[str, dict[str, Any]] = {}
    lines = []
    for name, overrides in configs.items():
        if not runs[name]:
            continue
        summ = summarize_config(runs[name], a.reps, a.bootstrap_seed, a.stable_until)
        summ["overrides"] = overrides
        summ["demo_steps"] = demo_steps(demo_quality(overrides))
        rss = [v for v in (_peak_rss(d) for d in run_dirs[name].values()) if math.isfinite(v)]
        summ["peak_rss_mb"] = max(rss, default=math.nan)
        summaries[name] = summ
        lines.append(table_row(name, summ, summ["demo_steps"]))
    used = sorted({s for r in runs.values() for s in r})
    header = (
        f"Seeds used: {seeds_label(used) or 'none'} (asked: {seeds_label(seeds)}); "
        f"evaluations up to {f'{a.until} frames' if a.until else 'the end'}; "
        f"IQM intervals: 95 % stratified bootstrap (rliable), {a.reps} resamples, seed {a.bootstrap_seed}."
    )
    missing = [n for n in configs if not runs[n]]
    code_line, by_code = code_summary((d.name, d) for ds in run_dirs.values() for d in ds.values())
    notes = [code_line, *([f"No runs yet: {', '.join(missing)}."] if missing else [])]
    if unfinished:
        notes.append(f"Unfinished (no curve.png): {', '.join(unfinished)}.")
    table = "\n".join([header, *notes, "", markdown_table(lines)])
    print(table)
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / (f"table_{a.until // 1000}k.md" if a.until else "table.md")).write_text(table + "\n")
    summary = {
        "threshold": THRESHOLD,
        "stable_level": STABLE_LEVEL,
        "stable_until": a.stable_until,
        "until": a.until,
        "frames": a.frames,
        "reps": a.reps,
        "bootstrap_seed": a.bootstrap_seed,
        "note": "IQM entries are [point, lo, hi]; 'inf' = not reached; null = NaN (undefined)",
        "configs": summaries,
        "code": by_code,
    }
    summary_name = f"summary_{a.until // 1000}k.json" if a.until else "summary.json"
    (a.out / summary_name).write_text(json.dumps(_json_num(summary), indent=2, ensure_ascii=False) + "\n")
    if any(run_dirs.values()):
        for path in plot_by_config({n: ds for n, ds in run_dirs.items() if ds}, a.out):
            print(path)
    if failed:  # the table above holds what they ran; a queue rerunning this command resumes them
        raise SystemExit(
            f"maze_compare: {len(failed)} trial(s) errored or did not finish: {', '.join(failed)}"
        )


if __name__ == "__main__":
    main()
