"""One sweep trial as a Ray Tune function trainable: ``hrlfd train`` in a child process, its evaluations reported
to Tune as they land in ``metrics.csv``.

The run directory is the trial's checkpoint (Tune keeps none of its own): a finished run is reported and not
rerun, an unfinished one continues with ``hrlfd train --resume`` from its latest checkpoint (exactly, so its
``metrics.csv`` equals an uninterrupted run's), and a directory left without a saved config starts afresh. The
child stops with its Ray worker, however that ends (SIGTERM, which makes it checkpoint and stop). A child
process rather than the Tune worker itself, because a run installs signal handlers (the main thread's only, and
Tune runs a function trainable in a thread) and sets its process's threads and allocator.

The child is forked from a fork server (:mod:`multiprocessing`'s ``forkserver``) that the Ray worker starts with
its first trial and that has imported torch, TorchRL and the recipe's modules once: with Tune reusing a worker
for the next trial, each later trial's run starts without those seconds of imports. The child watches the Ray
worker itself (the server outlives the worker while the server's children run); the server exits after its last
child, or with the worker when it has none.
"""

from __future__ import annotations

import csv
import math
import multiprocessing as mp
import os
import select
import shutil
import signal
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from hrlfd.sweep.grid import Trial

POLL_S = 2.0


def run_state(run_dir: Path) -> str:
    """``"done"`` (``curve.png`` written at the end and the saved frames reached), ``"resume"`` (a saved config)
    or ``"fresh"``."""
    if (run_dir / "config.yaml").is_file():
        if (run_dir / "curve.png").is_file():
            from hrlfd.run.directory import load_config

            frames = load_config(run_dir).get("frames")
            rows = read_rows(run_dir / "metrics.csv")
            if rows and isinstance(frames, int) and rows[-1]["frames"] >= frames:
                return "done"
        return "resume"
    return "fresh"


def trial_command(trial: Trial, run_dir: Path, group: str, state: str) -> list[str]:
    """The ``hrlfd`` arguments (``train …``) of the trial in ``state`` (``"resume"`` or ``"fresh"``)."""
    base = ["train"]
    if state == "resume":  # the saved config, run on to the trial's frames (extending a shorter finished run)
        frames = [o for o in trial.overrides if o.split("=", 1)[0] == "frames"]
        return [*base, "--resume", str(run_dir), *frames[-1:]]
    return [
        *base,
        trial.recipe,
        *trial.overrides,
        "progress=false",
        f"wandb_group={group}",
        f"run_dir={run_dir}",
    ]


def read_rows(path: Path) -> list[dict[str, float]]:
    """Complete rows of a ``metrics.csv`` as floats (NaN for empty cells); a half-written last line is left out."""
    try:
        text = path.read_text()
    except FileNotFoundError:
        return []
    lines = text.splitlines(keepends=True)
    if lines and not lines[-1].endswith("\n"):
        lines = lines[:-1]
    rows = []
    for r in csv.DictReader(lines):
        row = {k: _float(v) for k, v in r.items() if k is not None}
        if math.isfinite(row.get("frames", math.nan)):
            rows.append(row)
    return rows


def _float(value: Any) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def new_rows(path: Path, after: float) -> Iterator[dict[str, float]]:
    """The rows of ``path`` past ``after`` frames."""
    yield from (r for r in read_rows(path) if r["frames"] > after)


def _die_with_parent() -> None:
    if sys.platform.startswith("linux"):
        import ctypes

        ctypes.CDLL(None).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG


#: One thread per run: the child's environment, and the fork server's (its torch reads them at import).
ONE_THREAD = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def child_env() -> dict[str, str]:
    env = dict(os.environ)
    env.setdefault("WANDB_MODE", "offline")
    env.setdefault("WANDB_SILENT", "true")
    return {**env, **ONE_THREAD}


def _stop_with(pid: int) -> None:
    """SIGTERM to this process (checkpoint and stop) once process ``pid`` has exited, whatever ended it: a thread
    waits on a pidfd (polling each second where there is none). The fork server cannot carry a Ray worker's death
    to its children: it runs until each of them has closed its copy of the server's "alive" pipe, which
    :mod:`multiprocessing` hands to every process the server forks."""

    def wait_and_stop() -> None:
        from hrlfd.run.lock import _pid_alive

        try:
            fd = os.pidfd_open(pid)
        except (AttributeError, OSError):  # no pidfds here, or ``pid`` is gone already
            while _pid_alive(pid):
                time.sleep(1.0)
        else:
            select.select([fd], [], [])
        os.kill(os.getpid(), signal.SIGTERM)

    threading.Thread(target=wait_and_stop, name=f"stop-with-{pid}", daemon=True).start()


def train_in_child(argv: list[str], log: str, env: dict[str, str], cwd: str, worker: int) -> None:
    """The child's body: ``hrlfd`` ``argv`` with its output appended to ``log``; exits with the CLI's code, and
    stops when its parent or the Ray worker ``worker`` (the process that started it) exits."""
    _die_with_parent()
    if os.getppid() == 1:  # the server died before the line above
        raise SystemExit(1)
    _stop_with(worker)
    fd = os.open(log, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    os.close(fd)
    os.environ.clear()
    os.environ.update(env)
    os.chdir(cwd)
    sys.argv = ["hrlfd", *argv]
    from hrlfd.cli import main

    raise SystemExit(main(argv))


def start_child(trial: Trial, argv: list[str], log: Path) -> mp.process.BaseProcess:
    """``hrlfd argv`` in a process forked from this worker's fork server (started at the first call, importing
    torch, TensorDict, TorchRL and the trial's recipe module), or spawned where there is no fork server."""
    from hrlfd.registry import RECIPES
    from hrlfd.run.workers import LIBRARIES, fork_server_context

    env = child_env()
    os.environ.update(ONE_THREAD)  # read by the fork server's torch when it starts
    entry = RECIPES.get(trial.recipe)
    ctx = fork_server_context([*LIBRARIES, "hrlfd.cli", *([entry.module] if entry else [])])
    proc = ctx.Process(
        target=train_in_child,
        args=(argv, str(log), env, os.getcwd(), os.getpid()),
        name=f"trial-{trial.name}",
    )
    proc.start()
    return proc


def run_trial(config: dict[str, Any]) -> None:
    """The Tune trainable. ``config``: ``trial`` (:meth:`Trial.as_dict`), ``sweep_dir``, ``runs_dir``, ``group``.

    Reports every row of the run's ``metrics.csv`` once, in order, with ``frames`` as Tune's progress; raises
    when ``hrlfd train`` fails, so Tune marks the trial errored (``hrlfd sweep --resume`` continues it)."""
    from ray import tune

    trial = Trial.from_dict(config["trial"])
    sweep_dir = Path(config["sweep_dir"])
    run_dir = Path(config["runs_dir"]) / trial.name
    log = sweep_dir / "logs" / f"{trial.name}.log"
    log.parent.mkdir(parents=True, exist_ok=True)
    state = run_state(run_dir)
    reported = -math.inf

    def report_new() -> None:
        nonlocal reported
        for row in new_rows(run_dir / "metrics.csv", reported):
            tune.report({k: v for k, v in row.items() if math.isfinite(v)})
            reported = row["frames"]

    if state == "done":
        report_new()
        return
    if state == "fresh" and run_dir.exists():  # a start that died before it saved its config
        shutil.rmtree(run_dir)
    argv = trial_command(trial, run_dir, config["group"], state)
    with log.open("a") as out:
        out.write(f"# {time.strftime('%Y-%m-%dT%H:%M:%S')} {state}: hrlfd {' '.join(argv)}\n")
    proc = start_child(trial, argv, log)
    try:
        while proc.is_alive():
            proc.join(timeout=POLL_S)
            report_new()
    finally:
        if proc.is_alive():  # Tune stopped this trial: let the run checkpoint, then stop
            proc.terminate()
            proc.join()
    report_new()
    if proc.exitcode != 0:
        raise RuntimeError(f"hrlfd train exited with code {proc.exitcode} (log: {log})")


__all__ = ["read_rows", "run_state", "run_trial", "start_child", "trial_command"]
