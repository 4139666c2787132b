"""``hrlfd`` command line: train, config, eval, plot, demo, sweep, report.

Bad input (unknown recipe, variant or key, impossible hyper-parameter, malformed demo) prints one line
``hrlfd: error: …`` and exits with code 2, before any run directory is created. A run stopped by a non-finite
loss, gradient or parameter exits with code 3; one stopped by SIGINT/SIGTERM (after its checkpoint) with 130.
"""

from __future__ import annotations

import argparse
import csv
import importlib
import sys
from pathlib import Path

from hrlfd.errors import DemoError, HrlfdError, NonFiniteError
from hrlfd.registry import RECIPES, build_config, recipe_module, recipe_schema

#: ``hrlfd demo make TASK``: (module, function, *leading args); the function takes (…, quality, seed=…).
DEMO_MAKERS: dict[str, tuple[str, ...]] = {
    "maze": ("hrlfd.data.maze_demos", "make_maze_demo"),
    "ant_maze": ("hrlfd.data.ant_maze_planner", "make_ant_maze_demo"),
    "ant_gather": ("hrlfd.data.ant_gather_planner", "make_ant_gather_demo"),
    "door_open": ("hrlfd.data.metaworld_demos", "make_demo", "door_open"),
    "drawer_open": ("hrlfd.data.metaworld_demos", "make_demo", "drawer_open"),
}
IMPORT_TASKS = ("maze", "ant_maze", "ant_gather")  # demo import (the authors' NumPy files)


def _kv(items: list[str]) -> dict[str, str]:
    out = {}
    for item in items:
        if "=" not in item:
            raise HrlfdError(f"argument {item!r} is not of the form key=value")
        key, value = item.split("=", 1)
        out[key] = value
    return out


def resume_training(run_dir: Path, frames: str | int | None = None) -> Path:
    """Continue the run in ``run_dir`` from its latest checkpoint with its saved config (``hrlfd train --resume``);
    ``frames`` runs it on to that many frames (a finished run is extended; fewer than the run's is an error). A run
    saved by an earlier version gets the keys added since (:data:`hrlfd.config.ADDED_KEYS`) with their earlier
    behaviour; one that lacks any other key of this version is refused."""
    from hrlfd.config import upgrade_saved_config
    from hrlfd.run.directory import load_config

    saved = load_config(run_dir)
    saved = upgrade_saved_config(recipe_schema(saved.get("recipe", "")), saved, run_dir)
    saved["run_dir"] = str(run_dir)
    old_frames = saved.get("frames")
    if frames is not None:
        saved["frames"] = frames
    cfg = build_config(saved.get("recipe", ""), saved)
    if isinstance(old_frames, int) and cfg.frames < old_frames:
        raise HrlfdError(f"frames={cfg.frames} is below the run's {old_frames}: a run can only be extended")
    return recipe_module(cfg.recipe).train(cfg, resume=True)


def cmd_train(args: argparse.Namespace) -> int:
    from hrlfd.run.allocator import keep_freed_memory

    keep_freed_memory()  # large update temporaries reused from the heap, not re-faulted every call
    overrides = list(args.overrides)
    if args.recipe is not None and "=" in args.recipe:  # ``train --resume DIR frames=N``: no recipe given
        overrides.insert(0, args.recipe)
        args.recipe = None
    resume = args.resume
    for item in [o for o in overrides if o.startswith("resume=")]:
        resume = item.split("=", 1)[1]
        overrides.remove(item)
    if resume is not None:
        extra = [o for o in overrides if not o.startswith("frames=")]
        if args.recipe is not None or extra:
            raise HrlfdError(
                "a resumed run takes its config from its run directory: give no recipe and no override "
                "but frames=N (to extend a run)"
            )
        frames = [item.split("=", 1)[1] for item in overrides]  # frames=N: run on to N frames
        run_dir = resume_training(Path(resume), frames[-1] if frames else None)
    else:
        if args.recipe is None:
            raise HrlfdError("name a recipe (hrlfd train maze ...) or give --resume RUN_DIR")
        cfg = build_config(args.recipe, overrides)  # checked before the recipe (and torch) is imported
        run_dir = recipe_module(args.recipe).train(cfg)
    print(f"run_dir: {run_dir}")
    return 0


def cmd_config(args: argparse.Namespace) -> int:
    """Every key of a recipe with its value, doc and range; with overrides or ``--run``, the resolved config."""
    from hrlfd.config import describe

    if args.run is not None:
        from hrlfd.run.directory import load_config

        saved = load_config(Path(args.run))
        cfg = build_config(saved.get("recipe", ""), saved)
    else:
        if args.recipe is None:
            raise HrlfdError("name a recipe (hrlfd config maze [key=value ...]) or give --run RUN_DIR")
        cfg = build_config(args.recipe, list(args.overrides))
    print("\n".join(describe(cfg)))
    return 0


def cmd_eval(args: argparse.Namespace) -> int:
    from hrlfd.run.directory import load_config

    if args.episodes < 1:
        raise HrlfdError(f"episodes must be ≥ 1, got {args.episodes}")
    cfg = load_config(Path(args.run_dir))
    module = recipe_module(cfg.get("recipe", ""))
    from hrlfd.evaluate import evaluate_run

    result = evaluate_run(module, Path(args.run_dir), episodes=args.episodes, seed=args.seed)
    for key, value in result.items():
        print(f"{key}: {value:.4f}")
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    from hrlfd.plots import plot_runs, read_metrics

    for d in args.run_dirs:
        if not (Path(d) / "metrics.csv").is_file():
            raise HrlfdError(f"'{d}' is not a run directory (no metrics.csv)")
        try:
            columns = read_metrics(d)
        except (UnicodeDecodeError, csv.Error) as e:
            raise HrlfdError(f"'{d}/metrics.csv' is not a readable CSV ({type(e).__name__})") from None
        if "frames" not in columns:
            raise HrlfdError(f"'{d}/metrics.csv' has no frames column")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    try:
        paths = plot_runs(
            [Path(d) for d in args.run_dirs], out, by=args.by, metrics=args.metric, log_y=args.logy
        )
    except ValueError as e:  # a --metric that no run logged
        raise HrlfdError(str(e)) from None
    if not paths:
        raise HrlfdError("nothing to plot: no run has an evaluation row yet")
    for path in paths:
        print(path)
    return 0


def _options(items: list[str], allowed: tuple[str, ...], what: str) -> dict[str, str]:
    kv = _kv(items)
    unknown = set(kv) - set(allowed)
    if unknown:
        raise HrlfdError(
            f"unknown {what} option(s) {', '.join(sorted(unknown))}; expected {', '.join(allowed)}"
        )
    return kv


def _ints(kv: dict[str, str], defaults: dict[str, int | None]) -> list[int | None]:
    try:
        return [int(kv[k]) if k in kv else d for k, d in defaults.items()]
    except ValueError:
        raise HrlfdError(f"{' and '.join(defaults)} must be integers") from None


def _save_and_print(demo, out: Path) -> None:
    from hrlfd.data import demo as demos

    demos.save_demo(demo, out)
    print(demos.summarize_demo(demo))
    print(f"demo: {out}")


def _demo_make(args: argparse.Namespace) -> None:
    if args.task not in DEMO_MAKERS:
        raise HrlfdError(f"unknown demo task {args.task!r}; expected one of {', '.join(DEMO_MAKERS)}")
    kv = _options(args.options, ("quality", "seed", "out"), "demo")
    quality, seed = _ints(kv, {"quality": 4, "seed": 0})
    module, name, *task = DEMO_MAKERS[args.task]
    make = getattr(importlib.import_module(module), name)
    try:
        demo = make(*task, quality, seed=seed)
    except ValueError as e:  # DemoError included
        raise HrlfdError(str(e).splitlines()[0]) from None
    _save_and_print(demo, Path(kv.get("out", f"{args.task}_q{quality}.pt")))


def _demo_import(args: argparse.Namespace) -> None:
    from hrlfd.data import demo as demos

    if args.task not in IMPORT_TASKS:
        raise HrlfdError(f"unknown demo task {args.task!r}; expected one of {', '.join(IMPORT_TASKS)}")
    if args.task == "maze":
        if args.actions is None:
            raise HrlfdError("the Maze import needs --actions")
        demo = demos.import_authors_maze(args.states, args.actions, args.subgoals)
    else:
        from hrlfd.data.ant_demos import import_authors_ant
        from hrlfd.envs.ant_registration import ANT_GATHER_ENV_ID, ANT_MAZE_ENV_ID

        env_id = ANT_MAZE_ENV_ID if args.task == "ant_maze" else ANT_GATHER_ENV_ID
        demo = import_authors_ant(args.states, args.subgoals, args.actions, env_id=env_id)
    _save_and_print(demo, Path(args.out))


def _demo_extract(args: argparse.Namespace) -> None:
    from hrlfd.data.extract import PICKS, demo_from_rollout
    from hrlfd.run.directory import load_config

    kv = _options(args.options, ("pick", "episodes", "seed", "out"), "extract")
    pick = kv.get("pick", "median")
    if pick not in PICKS:
        raise HrlfdError(f"unknown pick {pick!r}; expected one of {', '.join(PICKS)}")
    episodes, seed = _ints(kv, {"episodes": 50, "seed": None})
    if episodes < 1:
        raise HrlfdError(f"episodes must be ≥ 1, got {episodes}")
    from hrlfd.data.ant_demos import register_ant_validators
    from hrlfd.data.metaworld_demos import register_metaworld_validators
    from hrlfd.evaluate import rollout_run

    run_dir = Path(args.run_dir)
    module = recipe_module(load_config(run_dir).get("recipe", ""))
    register_ant_validators()  # the extracted demo is validated like every other
    register_metaworld_validators()
    rollout, info = rollout_run(module, run_dir, episodes=episodes, seed=seed)
    _save_and_print(
        demo_from_rollout(rollout, info, pick), Path(kv.get("out", str(run_dir / f"demo_{pick}.pt")))
    )


def _demo_show(args: argparse.Namespace) -> None:
    from hrlfd.data import demo as demos
    from hrlfd.data.ant_demos import register_ant_validators
    from hrlfd.data.metaworld_demos import register_metaworld_validators

    register_ant_validators()
    register_metaworld_validators()
    demo = demos.load_demo(args.demo)
    print(demos.summarize_demo(demo))
    if args.png:
        print(f"picture: {demos.draw_maze_demo(demo, args.png)}")


def cmd_demo(args: argparse.Namespace) -> int:
    {"make": _demo_make, "import": _demo_import, "extract": _demo_extract, "show": _demo_show}[args.demo_cmd](
        args
    )
    return 0


class _Parser(argparse.ArgumentParser):
    """argparse with usage errors on one line (``hrlfd: error: …``, exit code 2) like every other bad input."""

    def error(self, message: str) -> None:  # type: ignore[override]
        print(f"hrlfd: error: {' '.join(message.split())} (see hrlfd --help)", file=sys.stderr)
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="hrlfd", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    t = sub.add_parser("train", help="train a recipe: hrlfd train maze algo=rbrs seed=0 ...")
    t.add_argument("recipe", nargs="?", help=f"one of {', '.join(RECIPES)}")
    t.add_argument("overrides", nargs="*", help="key=value config overrides")
    t.add_argument("--resume", metavar="RUN_DIR", default=None, help="continue a run from its checkpoint")
    t.set_defaults(fn=cmd_train)
    c = sub.add_parser("config", help="every key of a recipe with its value, doc and range (resolved)")
    c.add_argument("recipe", nargs="?", help=f"one of {', '.join(RECIPES)}")
    c.add_argument("overrides", nargs="*", help="key=value config overrides")
    c.add_argument("--run", metavar="RUN_DIR", default=None, help="the resolved config of a run")
    c.set_defaults(fn=cmd_config)
    e = sub.add_parser("eval", help="evaluate a run's checkpoint")
    e.add_argument("run_dir")
    e.add_argument("--episodes", type=int, default=50)
    e.add_argument("--seed", type=int, default=None)
    e.set_defaults(fn=cmd_eval)
    pl = sub.add_parser("plot", help="learning curves (mean, 95%% interval over seeds), heatmaps, paths")
    pl.add_argument("run_dirs", nargs="+")
    pl.add_argument("--out", default="plots")
    pl.add_argument(
        "--by",
        nargs="+",
        default=[],
        metavar="KEY",
        help="config keys that split groups (e.g. --by m shaping)",
    )
    pl.add_argument(
        "--metric",
        nargs="+",
        default=[],
        metavar="KEY",
        help="more metrics.csv columns, one <KEY>.png each (e.g. --metric loss_controller_critic controller_q)",
    )
    pl.add_argument("--logy", action="store_true", help="log y axis for the --metric figures")
    pl.set_defaults(fn=cmd_plot)
    d = sub.add_parser("demo", help="make, import or show demonstrations")
    dsub = d.add_subparsers(dest="demo_cmd", required=True)
    mk = dsub.add_parser(
        "make", help=f"hrlfd demo make {'|'.join(DEMO_MAKERS)} quality=Q [seed=0] [out=PATH]"
    )
    mk.add_argument("task")
    mk.add_argument("options", nargs="*")
    im = dsub.add_parser("import", help="import the authors' three-file NumPy format")
    im.add_argument("task")
    im.add_argument("--states", required=True)
    im.add_argument("--actions", default=None, help="required for the Maze; optional for the Ant tasks")
    im.add_argument("--subgoals", required=True)
    im.add_argument("--out", required=True)
    ex = dsub.add_parser(
        "extract",
        help="a successful episode of a run's agent as a demo: "
        "hrlfd demo extract RUN_DIR [pick=best|median|worst] [episodes=50] [seed=S] [out=PATH]",
    )
    ex.add_argument("run_dir")
    ex.add_argument("options", nargs="*")
    sh = dsub.add_parser("show", help="summary (and picture) of a demo")
    sh.add_argument("demo")
    sh.add_argument("--png", default=None)
    d.set_defaults(fn=cmd_demo)
    from hrlfd.sweep.cli import add_parsers

    add_parsers(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.fn(args)
    except NonFiniteError as e:
        print(f"hrlfd: error: {_line(e)}", file=sys.stderr)
        return 3
    except (HrlfdError, DemoError) as e:
        print(f"hrlfd: error: {_line(e)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as e:
        print(f"hrlfd: interrupted{': ' + _line(e) if str(e) else ''}", file=sys.stderr)
        return 130


def _line(e: BaseException) -> str:
    return str(e).splitlines()[0] if str(e) else type(e).__name__


if __name__ == "__main__":
    sys.exit(main())
