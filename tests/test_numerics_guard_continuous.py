"""The non-finite guard in the continuous trainer (Ant Maze, Meta-World drawer-open): a non-finite controller or
manager loss, a non-finite gradient, ψ's training and a non-finite parameter, each hit after the first periodic
checkpoint, stop the run with one line naming the term and the frame (exit code 3), and leave that checkpoint as
it was, finite; resuming from it (the line's advice) finishes the run.

Frame counts of the tiny runs: Ant Maze batches of 2 × 50 frames, learning from frame 100 (the controller 1 update
per frame, the manager 0.1), ψ rounds every 200 states, evaluations and checkpoints every 200 frames. Meta-World
(paper protocol) batches of 25 frames, learning from 50 (controller 1, manager 0.2 per frame), ψ rounds every 75
states, evaluations and checkpoints every 75 frames.
"""

import csv
from pathlib import Path

import pytest
import torch
from conftest import TINY_ANT, TINY_METAWORLD, run_cli

import hrlfd.recipes.hrl_continuous as continuous
from hrlfd import checkpoint as ckpt
from hrlfd.losses.controller_td3 import ControllerTD3Loss
from hrlfd.losses.manager import ManagerLoss

ANT = [*TINY_ANT, "algo=hrac"]
METAWORLD = [*TINY_METAWORLD, "algo=hrac"]
TASKS = {"ant_maze": (ANT, 200), "drawer_open": (METAWORLD, 75)}  # (overrides, the first periodic checkpoint)


def _from_call(n: int, original, poison):
    """``original`` with its output passed through ``poison(out, self)`` from its ``n``-th call on."""
    calls = {"n": 0}

    def wrapped(self, *args, **kwargs):
        out = original(self, *args, **kwargs)
        calls["n"] += 1
        return poison(out, self) if calls["n"] >= n else out

    return wrapped


def _inf_loss(out, _self):
    """A loss whose value is +inf but whose gradient is the finite one (only the logged value can catch it)."""
    loss, meta = out
    return loss + torch.tensor(float("inf")), meta


def _nan_loss(out, _self):
    loss, meta = out
    return loss * float("nan"), meta


def _nan_actor_gradient(out, self):
    """A finite loss whose gradient is not: d/dθ √(0·|θ|) = ∞·0."""
    loss, meta = out
    p = next(self.actor.parameters())
    return loss + torch.sqrt(p.abs().sum() * 0), meta


def _nan_target(_out, self):
    """After a Polyak step: a NaN in the first target-actor weight, which no later loss of the run reads."""
    with torch.no_grad():
        next(self.actor_target.parameters()).view(-1)[0] = float("nan")


def _psi_inf_from_round(n: int):
    original = continuous.train_adjacency
    calls = {"n": 0}

    def wrapped(*args, **kwargs):
        loss = original(*args, **kwargs)
        calls["n"] += 1
        return float("inf") if calls["n"] >= n else loss

    return wrapped


def _patch(m, cls, name, n, poison):
    m.setattr(cls, name, _from_call(n, getattr(cls, name), poison))


# (task, case): (patch, the words of the line, the frame of the stop)
CASES = {
    ("ant_maze", "controller critic loss"): (
        lambda m: _patch(m, ControllerTD3Loss, "value_loss", 150, _inf_loss),
        ["non-finite loss_controller_critic (inf)", "(controller update)"],
        300,
    ),
    ("ant_maze", "controller actor gradient"): (
        lambda m: _patch(m, ControllerTD3Loss, "actor_loss", 150, _nan_actor_gradient),
        ["non-finite gradient of loss_controller_actor", "(controller update)"],
        300,
    ),
    ("ant_maze", "manager critic loss"): (
        lambda m: _patch(m, ManagerLoss, "value_loss", 15, _nan_loss),
        ["non-finite loss_manager_critic (nan)", "(manager update)"],
        300,
    ),
    # the 30th manager update is the last of the run (frame 400): only the evaluation's parameter check sees it
    ("ant_maze", "manager target parameter"): (
        lambda m: _patch(m, ManagerLoss, "update_targets", 30, _nan_target),
        ["non-finite parameter in manager_loss", "(evaluation)"],
        400,
    ),
    ("drawer_open", "controller actor gradient"): (
        lambda m: _patch(m, ControllerTD3Loss, "actor_loss", 30, _nan_actor_gradient),
        ["non-finite gradient of loss_controller_actor", "(controller update)"],
        100,
    ),
    ("drawer_open", "manager critic loss"): (
        lambda m: _patch(m, ManagerLoss, "value_loss", 7, _nan_loss),
        ["non-finite loss_manager_critic (nan)", "(manager update)"],
        100,
    ),
    # (the tiny Ant Maze run never trains ψ: its ant visits fewer than two cells)
    ("drawer_open", "ψ training"): (
        lambda m: m.setattr(continuous, "train_adjacency", _psi_inf_from_round(2)),
        ["non-finite loss_adjacency (inf)", "(ψ training)"],
        150,
    ),
}


def _frames(run_dir: Path) -> list[int]:
    with open(run_dir / "metrics.csv", newline="") as f:
        return [int(r["frames"]) for r in csv.DictReader(f)]


def _assert_stopped(run_dir: Path, code: int, err: str, words: list[str], stop: int, last_good: int) -> None:
    lines = err.strip().splitlines()
    assert code == 3, err
    assert len(lines) == 1 and lines[0].startswith("hrlfd: error: "), err
    line = lines[0]
    assert all(w in line for w in words), line
    assert f"at frame {stop} (" in line, line
    assert f"the last good checkpoint is at frame {last_good}: hrlfd train --resume {run_dir}" in line, line
    state = ckpt.load_checkpoint(run_dir)
    assert state["frames"] == last_good
    for sd in state["modules"].values():
        assert all(torch.isfinite(v).all() for v in sd.values() if v.is_floating_point())
    assert _frames(run_dir) == [last_good]  # no evaluation row after the last good checkpoint


@pytest.mark.parametrize(("task", "case"), list(CASES), ids=[f"{t}: {c}" for t, c in CASES])
def test_non_finite_terms_stop_the_continuous_run_naming_them(tmp_path, monkeypatch, task, case):
    overrides, last_good = TASKS[task]
    patch, words, stop = CASES[task, case]
    patch(monkeypatch)
    run_dir = tmp_path / "run"
    code, err = run_cli(["train", task, *overrides, f"run_dir={run_dir}"])
    _assert_stopped(run_dir, code, err, words, stop, last_good)


def test_the_stop_lines_resume_advice_finishes_the_run(tmp_path):
    """A non-finite gradient at frame 300 of Ant Maze, then ``hrlfd train --resume`` without the fault: the run
    finishes from the frame-200 checkpoint, its frame-200 row untouched and the frame-400 row added."""
    run_dir = tmp_path / "run"
    with pytest.MonkeyPatch.context() as m:
        _patch(m, ControllerTD3Loss, "actor_loss", 150, _nan_actor_gradient)
        code, err = run_cli(["train", "ant_maze", *ANT, f"run_dir={run_dir}"])
    words = ["non-finite gradient of loss_controller_actor"]
    _assert_stopped(run_dir, code, err, words, 300, 200)
    first_row = (run_dir / "metrics.csv").read_text()
    assert run_cli(["train", "--resume", str(run_dir)])[0] == 0
    assert _frames(run_dir) == [200, 400]
    assert (run_dir / "metrics.csv").read_text().startswith(first_row)
    state = ckpt.load_checkpoint(run_dir)
    assert state["phase"] == "done" and state["frames"] == 400
