"""The non-finite guard beyond the Maze controller: the manager's critic, a non-finite gradient of the manager's
actor in the middle of a run, and ψ's training each stop the run with one line naming the term (exit code 3),
leaving a finite last good checkpoint."""

import pytest
import torch
from conftest import TINY_MAZE

import hrlfd.agents.discrete as maze_agents
import hrlfd.recipes.hrl_discrete as maze
from hrlfd import checkpoint as ckpt
from hrlfd.cli import main

TINY = [*TINY_MAZE, "man_buffer=100", "checkpoint_every=400", "logger=none", "algo=rbrs"]


def _after(n: int, original, poison):
    calls = {"n": 0}

    def wrapped(*args, **kwargs):
        out = original(*args, **kwargs)
        calls["n"] += 1
        return poison(out, *args) if calls["n"] >= n else out

    return wrapped


def _nan_critic(out, *_):
    loss, meta = out
    return loss * float("nan"), meta


def _nan_actor_gradient(out, self, *_):
    """A finite loss whose gradient is not: d/dθ √(0·|θ|) = ∞·0."""
    loss, meta = out
    p = next(self.actor.parameters())
    return loss + torch.sqrt(p.abs().sum() * 0), meta


CASES = {
    "manager critic": (
        lambda m: m.setattr(
            maze_agents.ManagerLoss, "value_loss", _after(30, maze_agents.ManagerLoss.value_loss, _nan_critic)
        ),
        ["non-finite loss_manager_critic", "manager update"],
    ),
    "manager actor gradient": (
        lambda m: m.setattr(
            maze_agents.ManagerLoss,
            "actor_loss",
            _after(30, maze_agents.ManagerLoss.actor_loss, _nan_actor_gradient),
        ),
        ["non-finite gradient of loss_manager_actor", "manager update"],
    ),
    "adjacency": (
        lambda m: m.setattr(maze, "train_adjacency", lambda *a, **k: float("inf")),
        ["non-finite loss_adjacency (inf)", "ψ training"],
    ),
}


@pytest.mark.parametrize("case", list(CASES))
def test_non_finite_terms_stop_the_run_naming_them(tmp_path, capsys, monkeypatch, case):
    patch, words = CASES[case]
    patch(monkeypatch)
    run_dir = tmp_path / "run"
    assert main(["train", "maze", *TINY, f"run_dir={run_dir}"]) == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert all(w in err[0] for w in words), err[0]
    assert "at frame" in err[0] and f"--resume {run_dir}" in err[0]
    state = ckpt.load_checkpoint(run_dir)
    for sd in state["modules"].values():
        assert all(torch.isfinite(v).all() for v in sd.values() if v.is_floating_point())
