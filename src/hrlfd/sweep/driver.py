"""``hrlfd sweep``: a sweep's trials as Ray Tune trials, one CPU each, on a Ray this process starts and stops
(or on a cluster at ``address``).

A sweep directory holds ``sweep.json`` (the trials, written once), ``runs/<trial>/`` (each trial's run directory,
the only state a resume needs; another folder with ``runs_dir``), ``logs/<trial>.log`` and ``tune/`` (Tune's experiment state). ``resume=True``
restores Tune's experiment where it can (finished trials stay finished, unfinished and errored ones rerun); where
Tune's state is missing or unreadable (a SIGKILL before its first save), the trials are started anew, and each
trial still skips or resumes its run from its run directory (:func:`hrlfd.sweep.trial.run_trial`).
"""

from __future__ import annotations

import concurrent.futures
import json
import os
import shutil
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from hrlfd.errors import HrlfdError
from hrlfd.sweep.grid import Trial, check_unique
from hrlfd.sweep.trial import run_state

SPEC = "sweep.json"
TUNE_NAME = "tune"


def create_sweep(
    sweep_dir: str | Path,
    trials: Sequence[Trial],
    max_concurrent: int | None = None,
    runs_dir: str | Path | None = None,
) -> Path:
    """Write ``sweep.json`` into a new (or empty) ``sweep_dir``; HrlfdError for a non-empty one or no trials.

    ``runs_dir`` holds the trials' run directories (default ``<sweep_dir>/runs``): several sweeps may share one,
    and a trial whose run there is finished is reported, not rerun."""
    sweep_dir = Path(sweep_dir).resolve()
    if not trials:
        raise HrlfdError("the sweep has no trials")
    check_unique(trials)
    if max_concurrent is not None and max_concurrent < 1:
        raise HrlfdError(f"max_concurrent must be ≥ 1, got {max_concurrent}")
    if sweep_dir.exists() and any(sweep_dir.iterdir()):
        raise HrlfdError(
            f"sweep directory '{sweep_dir}' is not empty (hrlfd sweep --resume {sweep_dir} continues it)"
        )
    sweep_dir.mkdir(parents=True, exist_ok=True)
    spec = {
        "trials": [t.as_dict() for t in trials],
        "max_concurrent": max_concurrent,
        "group": sweep_dir.name,
        "runs_dir": str(Path(runs_dir).resolve() if runs_dir is not None else sweep_dir / "runs"),
    }
    (sweep_dir / SPEC).write_text(json.dumps(spec, indent=1) + "\n")
    return sweep_dir


def load_sweep(sweep_dir: str | Path) -> dict[str, Any]:
    """The sweep's spec with its trials as :class:`Trial`; HrlfdError when ``sweep_dir`` is no sweep directory."""
    path = Path(sweep_dir) / SPEC
    try:
        spec = json.loads(path.read_text())
        spec["trials"] = [Trial.from_dict(t) for t in spec["trials"]]
        spec["runs_dir"] = Path(spec["runs_dir"])
    except FileNotFoundError:
        raise HrlfdError(f"'{sweep_dir}' is not a sweep directory (no {SPEC})") from None
    except (json.JSONDecodeError, KeyError, TypeError) as e:
        raise HrlfdError(f"'{path}' is not a readable sweep spec ({type(e).__name__})") from None
    return spec


def trial_status(error: BaseException | None, run_dir: Path) -> str:
    """``"ERROR"`` when the trainable raised, else ``"TERMINATED"`` when the trial's run is finished
    (:func:`hrlfd.sweep.trial.run_state`) and ``"UNFINISHED"`` when it is not: Tune ends ``fit()`` without an
    error, its trial still pending, when the local Ray loses its node (a stopped raylet, say)."""
    if error is not None:
        return "ERROR"
    return "TERMINATED" if run_state(run_dir) == "done" else "UNFINISHED"


def grid_statuses(grid, trials: list[Trial], runs_dir: Path) -> dict[str, str]:
    """Every trial's :func:`trial_status`, from its result in Tune's result ``grid`` (``.config``, ``.error``)
    where it has one, else from its run directory alone: an interrupted ``fit()`` returns results without a
    config for the trials it never started."""
    errors = {r.config["trial"]["name"]: r.error for r in grid if r.config}
    return {t.name: trial_status(errors.get(t.name), runs_dir / t.name) for t in trials}


def failed_trials(statuses: dict[str, str]) -> list[str]:
    """The names, sorted, of the trials in ``statuses`` (:func:`run_sweep`'s) that errored or did not finish."""
    return sorted(n for n, s in statuses.items() if s != "TERMINATED")


def run_sweep(
    sweep_dir: str | Path,
    *,
    address: str | None = None,
    max_concurrent: int | None = None,
    resume: bool = False,
    num_cpus: int | None = None,
    then: Callable[[], None] | None = None,
) -> dict[str, str]:
    """Run (or with ``resume``, continue) the sweep in ``sweep_dir``; returns each trial's status by name
    (:func:`trial_status`). ``num_cpus`` caps a local Ray (default: every core it sees).
    ``then()`` runs once every trial has ended, while the local Ray shuts down (the closing table)."""
    import ray
    from ray import tune
    from ray.tune.logger import JsonLoggerCallback

    from hrlfd.sweep.callbacks import PreloadReport
    from hrlfd.sweep.trial import run_trial

    sweep_dir = Path(sweep_dir).resolve()
    spec = load_sweep(sweep_dir)
    trials: list[Trial] = spec["trials"]
    if max_concurrent is None:
        max_concurrent = spec.get("max_concurrent")
    os.environ.setdefault("RAY_AIR_NEW_OUTPUT", "0")
    # of Tune's per-trial loggers only the JSON one (its result grid reads it): loading the TensorBoard one
    # delays the first trial by seconds, and each run's metrics.csv is the record anyway
    os.environ.setdefault("TUNE_DISABLE_AUTO_CALLBACK_LOGGERS", "1")
    # Ray starts its workers at niceness 15; a trial's run is the work here, on equal terms with any other process
    os.environ.setdefault("RAY_worker_niceness", "0")
    started = not ray.is_initialized()
    if started:
        kwargs: dict[str, Any] = {
            "include_dashboard": False,
            "log_to_driver": False,
            "configure_logging": False,
        }
        if address is None:
            kwargs["num_cpus"] = num_cpus
        ray.init(address=address, **kwargs)
    pool = concurrent.futures.ThreadPoolExecutor(1)
    try:
        trainable = tune.with_resources(run_trial, {"cpu": 1})
        path = sweep_dir / TUNE_NAME
        if resume and tune.Tuner.can_restore(str(path)):
            tuner = tune.Tuner.restore(str(path), trainable, resume_unfinished=True, resume_errored=True)
        else:
            if path.exists():  # Tune's state from a start that died before its first save
                shutil.rmtree(path)
            tuner = tune.Tuner(
                trainable,
                param_space={
                    "trial": tune.grid_search([t.as_dict() for t in trials]),
                    "sweep_dir": str(sweep_dir),
                    "runs_dir": str(spec["runs_dir"]),
                    "group": spec["group"],
                },
                tune_config=tune.TuneConfig(
                    max_concurrent_trials=max_concurrent,
                    reuse_actors=True,  # a finished trial's Ray worker takes the next trial (no new process)
                    trial_name_creator=lambda t: t.config["trial"]["name"],
                    trial_dirname_creator=lambda t: t.config["trial"]["name"],
                ),
                run_config=tune.RunConfig(
                    storage_path=str(sweep_dir),
                    name=TUNE_NAME,
                    verbose=0,
                    callbacks=[JsonLoggerCallback(), PreloadReport()],
                ),
            )
        grid = tuner.fit()
        runs_dir = Path(spec["runs_dir"])
        statuses = grid_statuses(grid, trials, runs_dir)
        closing = pool.submit(then) if then is not None else None  # beside Ray's shutdown below
    finally:
        if started:
            ray.shutdown()
        pool.shutdown(wait=False)
    if closing is not None:
        closing.result()
    return statuses


__all__ = ["create_sweep", "failed_trials", "grid_statuses", "load_sweep", "run_sweep", "trial_status"]
