"""A real sweep on a local Ray: killed with SIGKILL mid-way, ``hrlfd sweep --resume`` reruns nothing that
finished, continues the unfinished trial from its checkpoint, and every trial's ``metrics.csv`` equals a plain
``hrlfd train`` run's on every column but ``wall_s``."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from conftest import TINY_MAZE

from hrlfd.run.lock import RunLock, _pid_alive

#: 2,400 frames, evaluations every 800, a checkpoint every 400: test_resume's runs, whose seeds 0 (its reference)
#: and 1 are shared (the sweep's trials name their own algo and progress)
EXTRA = ["man_buffer=100", "checkpoint_every=400", "logger=none", "algo=rbrs"]
RUN = [*(o for o in TINY_MAZE if not o.startswith(("progress=", "algo="))), *EXTRA]


def rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(f)]


def _sweep(*argv: str) -> subprocess.Popen:
    env = dict(os.environ, WANDB_MODE="offline", OMP_NUM_THREADS="1")
    return subprocess.Popen(
        [sys.executable, "-m", "hrlfd.cli", "sweep", *argv],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
        start_new_session=True,
    )


def _training_pid(run_dir: Path) -> int:
    """The pid of the live ``hrlfd train`` process that holds ``run_dir``'s lock."""
    pid = RunLock(run_dir).owner()
    assert pid is not None and _pid_alive(pid), "the trial's run holds no live lock"
    return pid


def test_killed_sweep_resumes_without_rerunning_and_matches_plain_runs(tmp_path, shared_maze_run):
    sweep = tmp_path / "sw"
    grid = ["seed=0,1", *RUN]
    proc = _sweep("maze", *grid, "max_concurrent=1", "--dir", str(sweep))
    first, second = sweep / "runs" / "s0", sweep / "runs" / "s1"
    deadline = time.monotonic() + 600
    parents = {}  # trial → the parent of its training process
    while not ((first / "curve.png").is_file() and len(rows_or_empty(second / "metrics.csv")) >= 1):
        assert proc.poll() is None, proc.stdout.read()
        assert time.monotonic() < deadline, "the sweep did not reach its second trial's first evaluation"
        for run in (first, second):
            owner = RunLock(run).owner() if run.name not in parents else None
            if owner is not None and _pid_alive(owner):
                parents[run.name] = _parent(owner)
        time.sleep(0.1)
    training = _training_pid(second)
    # the second trial ran on the first one's Ray worker, forked from the fork server that worker started
    assert parents.get("s0") is not None and parents.get("s1") == parents["s0"], parents
    server = Path(f"/proc/{parents['s0']}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    assert "multiprocessing.forkserver" in server, server
    # The Ray worker has a process group of its own and outlives the killed driver by a moment, in which this
    # short run could train to its end: it is killed at once, as its raylet would kill it.
    worker = _parent(parents["s1"])
    os.killpg(proc.pid, signal.SIGKILL)
    os.kill(worker, signal.SIGKILL)
    proc.wait()
    deadline = time.monotonic() + 60
    while _pid_alive(training):  # the fork server exits with its worker, and the run with the server
        assert time.monotonic() < deadline, "a trial's training process outlived the killed sweep"
        time.sleep(0.2)
    assert not (second / "curve.png").is_file()  # killed with its trial unfinished
    finished = (first / "metrics.csv").read_bytes()

    resumed = _sweep("--resume", str(sweep))
    out, _ = resumed.communicate(timeout=600)
    assert resumed.returncode == 0, out
    assert (first / "metrics.csv").read_bytes() == finished  # not rerun
    assert (sweep / "logs" / "s0.log").read_text().count("# ") == 1
    log = (sweep / "logs" / "s1.log").read_text()
    assert log.count(" fresh: ") == 1 and log.count(" resume: ") == 1
    assert "interrupted: SIGTERM" in log  # its server's death stopped it, after a checkpoint where it stood
    for seed, run in ((0, first), (1, second)):
        plain = shared_maze_run(*EXTRA, f"seed={seed}")  # `hrlfd train maze`, TINY_MAZE's progress=false
        assert rows(run / "metrics.csv") == rows(plain / "metrics.csv")
    assert "| maze | 2 of 2 (0–1) |" in out  # the report printed at the end


def _parent(pid: int) -> int | None:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return int(f.read().rsplit(")", 1)[1].split()[1])
    except (OSError, IndexError, ValueError):
        return None


def rows_or_empty(path: Path) -> list[dict[str, str]]:
    try:
        return rows(path)
    except FileNotFoundError:
        return []
