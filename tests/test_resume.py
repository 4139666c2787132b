"""Runs that survive: bit-for-bit seeds, resume after SIGTERM/SIGKILL, atomic checkpoints, lock, numerics guard."""

import csv
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
from conftest import TINY_MAZE, stop_maze_at

import hrlfd
import hrlfd.agents.discrete as maze_agents
import hrlfd.recipes.hrl_discrete as maze
from hrlfd import checkpoint as ckpt
from hrlfd.cli import main
from hrlfd.evaluate import load_run_agent

# pre-training to 800, the phase change at 800, warm-up 40 transitions, the HL buffer (100) wraps around
EXTRA = ["man_buffer=100", "checkpoint_every=400", "logger=none", "algo=rbrs"]
TINY = [*TINY_MAZE, *EXTRA]


def rows(run_dir: Path, drop=("wall_s",)) -> list[dict[str, str]]:
    if not (run_dir / "metrics.csv").is_file():
        return []
    with open(run_dir / "metrics.csv", newline="") as f:
        return [{k: v for k, v in r.items() if k not in drop} for r in csv.DictReader(f)]


def train(run_dir: Path, *extra: str) -> int:
    return main(["train", "maze", *TINY, f"run_dir={run_dir}", *extra])


@pytest.fixture(scope="module")
def reference(shared_maze_run) -> Path:
    """The uninterrupted run every resume is compared with (shared with test_cli's rbrs run; read-only)."""
    return shared_maze_run(*EXTRA)


@pytest.fixture(scope="module")
def stopped(shared_maze_run) -> Path:
    """The reference's run with ``logger=wandb``, stopped by a SIGTERM at frame 1200 (read-only: copy it)."""
    return shared_maze_run(*EXTRA, "logger=wandb", stop_at=1200)


def test_same_seed_same_metrics_bit_for_bit(tmp_path, reference, shared_maze_run):
    """The reference's seed again, with no checkpoint (the reference saves one every 400 frames), logs the same
    metrics bit for bit: a run is deterministic and its checkpoints do not perturb it. Another seed differs."""
    assert train(tmp_path / "again", "checkpoint_every=0") == 0
    assert rows(tmp_path / "again") == rows(reference)
    other = shared_maze_run(*EXTRA, "seed=1")  # test_sweep_ray's plain seed 1
    assert rows(other) != rows(reference)  # the comparison can fail


def test_a_finished_run_is_extended_with_frames(tmp_path, capsys, reference):
    """``--resume RUN_DIR frames=N``: learning goes on from the final state; the first 2,400 frames' rows stay."""
    import shutil

    from hrlfd.run.directory import load_config

    run_dir = tmp_path / "run"
    shutil.copytree(reference, run_dir)
    capsys.readouterr()
    assert main(["train", "--resume", str(run_dir), "frames=4000"]) == 0
    assert "extending the run from frame 2400 to 4000" in capsys.readouterr().err
    got = rows(run_dir)
    assert got[: len(rows(reference))] == rows(reference)
    assert [int(r["frames"]) for r in got[len(rows(reference)) :]] == [3200, 4000]
    assert all(math.isfinite(float(r["loss_manager_critic"])) for r in got[-2:])
    assert load_config(run_dir)["frames"] == 4000  # a later resume knows the new length
    state = ckpt.load_state(run_dir / "checkpoint" / "state.pt")  # weights_only=True
    assert [at for at, _ in state["visits"]] == [int(r["frames"]) for r in got]  # heatmaps keyed by frame
    assert main(["train", "--resume", str(run_dir)]) == 0
    assert "run already finished at frame 4000" in capsys.readouterr().err
    assert main(["train", "--resume", str(run_dir), "frames=1000"]) == 2
    assert "can only be extended" in capsys.readouterr().err
    assert main(["train", "--resume", str(run_dir), "seed=3"]) == 2


def test_resume_continues_as_if_never_stopped(tmp_path, capsys, monkeypatch, reference):
    """One run stopped in every phase in turn (pre-training, the phase change, the main phase, the last batch),
    resumed after each stop: every stop keeps exactly the reference's rows up to its frame, and the finished run
    equals the uninterrupted one (no duplicate, no missing row, same losses)."""
    run_dir = tmp_path / "run"
    ref = rows(reference)
    argv = ["train", "maze", *TINY, f"run_dir={run_dir}"]
    for stop in (400, 800, 1360, 2400):  # pretrain, phase-change, main, last
        with monkeypatch.context() as m:
            stop_maze_at(m, stop)
            assert main(argv) == 130, stop
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and f"at frame {stop}" in err[0] and f"--resume {run_dir}" in err[0], err
        got, want = rows(run_dir), [r for r in ref if int(r["frames"]) <= stop]
        assert len(got) == len(want), stop
        for g, w in zip(got, want):  # the header gains the columns first logged after the stop
            assert g == {k: w[k] for k in g} and not any(w[k] for k in w.keys() - g.keys()), stop
        assert not (run_dir / "curve.png").is_file()
        argv = ["train", "--resume", str(run_dir)]
    assert main(argv) == 0
    assert rows(run_dir) == ref
    assert (run_dir / "curve.png").is_file()


def _popen(run_dir: Path) -> subprocess.Popen:
    env = {**os.environ, "WANDB_MODE": "offline", "PYTHONWARNINGS": "ignore"}
    cmd = [sys.executable, "-m", "hrlfd.cli", "train", "maze", *TINY, f"run_dir={run_dir}"]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)


def _wait_for_rows(proc: subprocess.Popen, run_dir: Path, n: int, timeout: float = 120) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end and proc.poll() is None:
        if (run_dir / "metrics.csv").is_file() and len(rows(run_dir)) >= n:
            return
        time.sleep(0.05)
    raise AssertionError(f"run produced fewer than {n} rows (exit {proc.poll()})")


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL], ids=["SIGTERM", "SIGKILL"])
def test_real_signal_then_resume(tmp_path, reference, sig):
    run_dir = tmp_path / "run"
    proc = _popen(run_dir)
    _wait_for_rows(proc, run_dir, 1)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    if sig == signal.SIGTERM:
        assert proc.returncode == 130
        assert "checkpoint saved" in err.strip().splitlines()[-1]
    else:
        assert proc.returncode == -signal.SIGKILL
        assert (run_dir / "run.lock").is_file()  # left behind by the killed run: stale, taken over below
    assert main(["train", "--resume", str(run_dir)]) == 0
    assert rows(run_dir) == rows(reference)
    assert not (run_dir / "run.lock").exists()


def test_resume_of_a_finished_run_changes_nothing(tmp_path, capsys, reference):
    import shutil

    run_dir = tmp_path / "run"
    shutil.copytree(reference, run_dir)
    before = (run_dir / "metrics.csv").read_bytes()
    assert main(["train", "--resume", str(run_dir)]) == 0
    assert "already finished" in capsys.readouterr().err
    assert (run_dir / "metrics.csv").read_bytes() == before


def test_resume_bad_inputs(tmp_path, capsys, reference):
    assert main(["train", "--resume", str(tmp_path)]) == 2
    assert "not a run directory" in capsys.readouterr().err
    assert main(["train", "--resume", str(reference), "seed=3"]) == 2
    assert "takes its config from its run directory" in capsys.readouterr().err
    assert main(["train", "maze", f"resume={reference}"]) == 2
    assert main(["train"]) == 2


# ---------------------------------------------------------------------------------------------- checkpoints
def _buffer(n: int):
    from tensordict import TensorDict
    from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(8), batch_size=2)
    rb.extend(TensorDict({"x": torch.arange(n, dtype=torch.float32)}, batch_size=[n]))
    return rb


def test_checkpoint_write_is_atomic(tmp_path, monkeypatch):
    size, secs = ckpt.save_checkpoint(tmp_path, {"frames": 1}, {"rb": _buffer(11)})  # wraps around
    assert size > 0 and secs >= 0
    fresh = _buffer(1)
    assert ckpt.load_checkpoint(tmp_path, {"rb": fresh})["frames"] == 1
    assert len(fresh) == 8 and fresh.storage["x"].tolist() == [8, 9, 10, 3, 4, 5, 6, 7]
    assert fresh.writer._cursor == 3

    def broken(*_a, **_k):
        raise OSError("disk full")

    monkeypatch.setattr(ckpt.torch, "save", broken)
    with pytest.raises(OSError, match="disk full"):
        ckpt.save_checkpoint(tmp_path, {"frames": 2}, {"rb": _buffer(2)})
    monkeypatch.undo()
    assert ckpt.load_checkpoint(tmp_path)["frames"] == 1  # the previous checkpoint survived
    # killed between the two renames: only checkpoint.old/ is complete
    os.replace(tmp_path / "checkpoint", tmp_path / "checkpoint.old")
    assert ckpt.load_checkpoint(tmp_path)["frames"] == 1
    (tmp_path / "checkpoint.old" / "state.pt").write_bytes(b"garbage")
    from hrlfd.errors import HrlfdError

    with pytest.raises(HrlfdError, match="cannot be read"):
        ckpt.load_checkpoint(tmp_path)


def test_checkpoint_holds_what_a_run_needs(reference):
    state = ckpt.load_checkpoint(reference)
    assert state["phase"] == "done" and state["frames"] == 2400
    man = state["modules"]["manager_loss"]
    assert any(k.startswith("actor_target.") for k in man) and any(
        k.startswith("critics_target.") for k in man
    )
    assert set(state["optimizers"]) == {"man_actor", "man_critic", "controller", "adjacency"}
    assert state["buffers"] == {"hl_buffer": True} and (reference / "checkpoint" / "hl_buffer").is_dir()
    assert {"torch", "numpy", "python"} <= set(state["rng"])
    assert state["eval_env"]["pos"].shape == (4, 2) and state["graph"]["cells"].shape[1] == 2
    rows_ = list(csv.DictReader((reference / "system.csv").read_text().splitlines()))
    assert float(rows_[-1]["checkpoint_mb"]) > 0 and float(rows_[-1]["rss_mb"]) > 0


# ---------------------------------------------------------------------------------------------- lock
def test_live_run_dir_is_refused_and_stale_lock_taken_over(tmp_path, capsys, reference, stopped):
    import shutil

    from hrlfd.run.lock import RunLock

    run_dir = tmp_path / "run"
    shutil.copytree(stopped, run_dir)
    capsys.readouterr()
    lock = run_dir / "run.lock"
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        lock.write_text(f"{sleeper.pid}\n")
        assert main(["train", "--resume", str(run_dir)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and f"in use by a live run (pid {sleeper.pid})" in err[0]
    finally:
        sleeper.kill()
        sleeper.wait()
    assert main(["train", "--resume", str(run_dir)]) == 0  # the dead pid's lock is taken over
    assert rows(run_dir) == rows(reference)
    with RunLock(run_dir) as held:
        assert held.owner() == os.getpid()
    assert not lock.exists()


# ---------------------------------------------------------------------------------------------- numerics, W&B
def test_non_finite_loss_stops_the_run_naming_term_and_step(tmp_path, capsys, monkeypatch):
    calls = {"n": 0}
    original = maze_agents.ControllerA2CLoss.forward

    def poisoned(self, td):
        out = original(self, td)
        calls["n"] += 1
        if calls["n"] >= 5:
            out.set("loss_critic", out["loss_critic"] * float("nan"))
        return out

    monkeypatch.setattr(maze_agents.ControllerA2CLoss, "forward", poisoned)
    run_dir = tmp_path / "run"
    assert train(run_dir) == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "non-finite loss_critic" in err[0] and "controller update" in err[0] and "at frame" in err[0]
    assert "last good checkpoint is at frame" in err[0] and f"--resume {run_dir}" in err[0]
    state = ckpt.load_checkpoint(run_dir)
    for sd in state["modules"].values():
        assert all(torch.isfinite(v).all() for v in sd.values() if v.is_floating_point())


def test_wandb_that_cannot_start_stops_before_training(tmp_path, capsys, monkeypatch):
    import wandb

    def no_wandb(*_a, **_k):
        raise RuntimeError("wandb backend unavailable")

    monkeypatch.setattr(wandb, "init", no_wandb)
    run_dir = tmp_path / "run"
    assert train(run_dir, "logger=wandb") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "W&B could not start" in err[0] and "logger=csv" in err[0]
    assert not (run_dir / "metrics.csv").exists()


def test_wandb_resumes_the_same_run_id(tmp_path, stopped):
    import shutil

    run_dir = tmp_path / "run"
    shutil.copytree(stopped, run_dir)
    assert [int(r["frames"]) for r in rows(run_dir)] == [880]  # stopped mid-run
    assert main(["train", "--resume", str(run_dir)]) == 0
    info = json.loads((run_dir / "run.json").read_text())
    runs = sorted((run_dir / "wandb").glob("offline-run-*"))
    assert len(runs) == 2 and all(r.name.endswith(info["wandb_id"]) for r in runs)
    # one provenance record per life, naming the code it ran
    assert [life["resumed"] for life in info["lives"]] == [False, True]
    repo = Path(__file__).resolve().parents[1]
    head = subprocess.run(["git", "-C", str(repo), "rev-parse", "HEAD"], capture_output=True, text=True)
    editable = Path(hrlfd.__file__).resolve().is_relative_to(repo / "src")
    expected = head.stdout.strip() if head.returncode == 0 and editable else None
    assert all(life["git_commit"] == expected for life in info["lives"])
    assert all(life["torch"] == torch.__version__ and life["hrlfd"] for life in info["lives"])


def test_a_run_saved_before_a_key_existed_resumes_and_evaluates_with_its_earlier_behaviour(
    tmp_path, stopped, reference
):
    """A key added since (``hrlfd.config.ADDED_KEYS``) is filled with the value of the code before it; the resumed
    run then logs what the run would have logged had it never stopped."""
    import shutil

    from omegaconf import OmegaConf

    from hrlfd.config import ADDED_KEYS

    run_dir = tmp_path / "run"
    shutil.copytree(stopped, run_dir)
    keys = ("reach_goal_radius", "reach_lead", "ctrl_max_grad_norm")
    added = [k for k in keys if k in ADDED_KEYS]
    assert added == list(keys)
    saved = OmegaConf.to_container(OmegaConf.load(run_dir / "config.yaml"))
    assert all(saved[k] == ADDED_KEYS[k] for k in added)  # the stopped run used the earlier behaviour
    OmegaConf.save({k: v for k, v in saved.items() if k not in added}, run_dir / "config.yaml")
    state_file = ckpt.checkpoint_path(run_dir) / "state.pt"
    state = ckpt.load_state(state_file)
    for k in added:
        del state["config"][k]
    torch.save(state, state_file)
    assert main(["eval", str(run_dir), "--episodes", "2"]) == 0
    assert main(["train", "--resume", str(run_dir)]) == 0
    assert rows(run_dir) == rows(reference)  # as if it had never stopped


def test_multiprocess_collector_run_resumes_without_gaps(tmp_path, reference):
    """With worker processes the in-flight episodes restart on resume (not bit-exact), but no row is lost or
    doubled, the rows written before the stop stay as they were, every later row logs what the uninterrupted
    run's row at that frame logs (each metric, finite where that one is; the episode returns where episodes
    ended), and the run's clock goes on."""
    run_dir = tmp_path / "run"
    with pytest.MonkeyPatch.context() as m:
        stop_maze_at(m, 1200)
        assert train(run_dir, "num_workers=1") == 130
    before = rows(run_dir, drop=())
    assert [int(r["frames"]) for r in before] == [880]
    assert main(["train", "--resume", str(run_dir)]) == 0
    got, ref = rows(run_dir, drop=()), rows(reference, drop=())
    assert [int(r["frames"]) for r in got] == [int(r["frames"]) for r in ref]
    for b, g in zip(before, got):  # (the header gains the columns first logged after the stop)
        assert {k: g[k] for k in b} == b and not any(g[k] for k in g.keys() - b.keys())
    assert list(got[0]) == list(ref[0])  # the same columns, in the same order
    for g, r in zip(got, ref):  # train_reward: where an episode ended, and the restart moved the ends
        filled = [[k for k, v in row.items() if v and k != "train_reward"] for row in (g, r)]
        assert filled[0] == filled[1], g["frames"]
        for k, v in g.items():
            if v and math.isfinite(float(r[k])):
                assert math.isfinite(float(v)), (g["frames"], k, v)
        assert 0.0 <= float(g["eval_success"]) <= 1.0 and -20 <= float(g["eval_reward"]) <= 5.8
    assert math.isfinite(float(got[-1]["train_reward"]))  # the restarted episodes end and are logged
    wall = [float(r["wall_s"]) for r in got]
    assert wall == sorted(wall) and len(set(wall)) == len(wall)  # continued from the checkpoint's wall_s
    state = ckpt.load_checkpoint(run_dir)
    assert state["phase"] == "done" and state["frames"] == 2400


def test_numerics_checks_name_the_term():
    from hrlfd.numerics import NonFiniteError, check_grads, check_loss, check_params

    net = torch.nn.Linear(2, 1)
    assert check_loss("loss_x", 1.5, "frame 3") == 1.5
    with pytest.raises(NonFiniteError, match=r"non-finite loss_x \(nan\) at frame 3"):
        check_loss("loss_x", float("nan"), "frame 3")
    net(torch.ones(1, 2)).sum().backward()
    check_grads("loss_y", net.parameters(), "frame 4")
    net.weight.grad[0, 0] = float("inf")
    with pytest.raises(NonFiniteError, match="gradient of loss_y at frame 4"):
        check_grads("loss_y", net.parameters(), "frame 4")
    check_params({"critic": net}, "frame 5")
    with torch.no_grad():
        net.bias.fill_(float("nan"))
    with pytest.raises(NonFiniteError, match="parameter in critic at frame 5"):
        check_params({"critic": net}, "frame 5")


def test_resume_with_off_policy_correction_is_exact(tmp_path, capsys, monkeypatch, shared_maze_run):
    # refresh every 3 controller updates; the stop at 1520 falls 2 updates after a rebuild, so the resumed run
    # needs the checkpointed table (one rebuilt from the resumed controller would differ)
    extra = ("off_policy_correction=true", "correction_refresh=3")
    ref = shared_maze_run(*EXTRA, *extra)  # test_cli's correction run
    run_dir = tmp_path / "run"
    with monkeypatch.context() as m:
        stop_maze_at(m, 1520)
        assert train(run_dir, *extra) == 130
    capsys.readouterr()
    state = ckpt.load_checkpoint(run_dir)
    _, agent = load_run_agent(maze, run_dir)
    from hrlfd.envs.maze import MAZE_SHAPE, free_cells
    from hrlfd.modules.correction import CellSubgoalCorrection

    rebuilt = CellSubgoalCorrection(agent.ctrl_net, free_cells(), MAZE_SHAPE)
    rebuilt.refresh()
    saved = state["correction"]
    assert saved["updates"] == 5 and not torch.equal(saved["table"], rebuilt.table)
    assert main(["train", "--resume", str(run_dir)]) == 0
    assert rows(run_dir) == rows(ref)
