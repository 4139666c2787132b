"""``hrlfd sweep`` and ``hrlfd report``: the command-line side of :mod:`hrlfd.sweep`."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from hrlfd.errors import HrlfdError


def _max_concurrent(items: list[str]) -> tuple[list[str], int | None]:
    rest, value = [], None
    for item in items:
        if item.startswith("max_concurrent="):
            text = item.split("=", 1)[1]
            try:
                value = int(text)
            except ValueError:
                raise HrlfdError(f"max_concurrent must be an integer, got {text!r}") from None
            if value < 1:
                raise HrlfdError(f"max_concurrent must be ≥ 1, got {value}")
        else:
            rest.append(item)
    return rest, value


def _print_report(sweep_dir: Path) -> None:
    """The sweep's closing table (``hrlfd report`` draws the curves too)."""
    from hrlfd.sweep.report import report

    try:
        table, out = report(sweep_dir, plot=False)
        print(f"{table}\n{out['code_summary']}", flush=True)
    except HrlfdError as e:  # several recipes: the report needs --metric/--target
        print(f"(report: {e})", flush=True)


def cmd_sweep(args: argparse.Namespace) -> int:
    from hrlfd.registry import build_config
    from hrlfd.sweep.driver import create_sweep, failed_trials, run_sweep
    from hrlfd.sweep.grid import load_config_set, make_trials

    items = list(args.items)
    if args.resume is not None:
        if args.recipe is not None and "=" in args.recipe:
            items.insert(0, args.recipe)
        elif args.recipe is not None or args.configs is not None:
            raise HrlfdError(
                "a resumed sweep takes its trials from its directory: give no recipe or --configs"
            )
        items, max_concurrent = _max_concurrent(items)
        if items:
            raise HrlfdError(f"a resumed sweep takes no overrides but max_concurrent=N, got {items}")
        sweep_dir = Path(args.resume)
        statuses = run_sweep(
            sweep_dir,
            address=args.address,
            max_concurrent=max_concurrent,
            resume=True,
            then=lambda: _print_report(sweep_dir),
        )
    else:
        if args.recipe is None or "=" in args.recipe:
            raise HrlfdError(
                "name a recipe (hrlfd sweep maze seed=0-4 algo=hrac,rbrs) or give --resume SWEEP_DIR"
            )
        items, max_concurrent = _max_concurrent(items)
        configs = load_config_set(args.configs) if args.configs is not None else None
        if configs is not None and args.only:
            unknown = [n for n in args.only if n not in configs]
            if unknown:
                raise HrlfdError(f"unknown configuration(s) {unknown}; known: {list(configs)}")
            configs = {n: configs[n] for n in dict.fromkeys(args.only)}
        trials = make_trials(args.recipe, items, configs)
        for t in trials:  # every trial's config checked before Ray starts
            build_config(t.recipe, list(t.overrides))
        sweep_dir = Path(args.dir or f"runs/sweeps/{args.recipe}-{time.strftime('%Y%m%d-%H%M%S')}")
        create_sweep(sweep_dir, trials, max_concurrent)
        print(f"sweep_dir: {sweep_dir} ({len(trials)} trials)", flush=True)
        statuses = run_sweep(
            sweep_dir,
            address=args.address,
            max_concurrent=max_concurrent,
            then=lambda: _print_report(sweep_dir),
        )
    failed = failed_trials(statuses)
    if failed:
        listed = ", ".join(f"{n} ({statuses[n].lower()})" for n in failed)
        print(f"hrlfd: {len(failed)} trial(s) failed or did not finish: {listed}; logs: {sweep_dir}/logs/")
        return 1
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from hrlfd.sweep.report import report

    if args.reps < 1:
        raise HrlfdError(f"--reps must be ≥ 1, got {args.reps}")
    table, out = report(args.sweep_dir, metric=args.metric, target=args.target, reps=args.reps)
    print(f"{table}\n{out['code_summary']}")
    if "figure" in out:
        print(f"curves: {out['figure']}")
    return 0


def add_parsers(sub: argparse._SubParsersAction) -> None:
    s = sub.add_parser(
        "sweep",
        help="runs × seeds on Ray Tune: hrlfd sweep maze seed=0-4 algo=hrac,rbrs [key=value ...]",
    )
    s.add_argument("recipe", nargs="?", help="the recipe every trial trains")
    s.add_argument(
        "items", nargs="*", help="key=value or key=v1,v2 (integer ranges: seed=0-4); max_concurrent=N"
    )
    s.add_argument(
        "--configs", type=Path, default=None, help="YAML mapping name: [key=value, ...], × the grid"
    )
    s.add_argument(
        "--only", nargs="+", default=None, metavar="NAME", help="configurations of --configs to run"
    )
    s.add_argument("--dir", default=None, help="the sweep directory (default runs/sweeps/<recipe>-<time>)")
    s.add_argument(
        "--address", default=None, help="a Ray cluster to join (default: a local Ray on this machine)"
    )
    s.add_argument("--resume", metavar="SWEEP_DIR", default=None, help="continue a sweep")
    s.set_defaults(fn=cmd_sweep)
    r = sub.add_parser("report", help="IQM and median tables with rliable intervals, and curves, of a sweep")
    r.add_argument("sweep_dir")
    r.add_argument(
        "--metric", default=None, help="metrics.csv column (default: the recipe's headline metric)"
    )
    r.add_argument("--target", type=float, default=None, help="the value frames-to-target counts to")
    r.add_argument("--reps", type=int, default=2000, help="bootstrap resamples")
    r.set_defaults(fn=cmd_report)
