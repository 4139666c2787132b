"""Checkpoints cannot run code: ``state.pt`` holds tensors and plain values and loads with ``weights_only=True``;
a pickle that would run code (in ``state.pt`` or a replay buffer's files) is refused with one line and exit 2."""

import os
import pickle
import shlex
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import TINY_MAZE, assert_one_line_error, stop_of
from tensordict import TensorDict
from test_ant_agent import TINY as ANT_TINY
from test_metaworld_agent import TINY as METAWORLD_TINY

import hrlfd.recipes.hrl_continuous as continuous
import hrlfd.recipes.hrl_discrete as maze
from hrlfd import checkpoint as ckpt
from hrlfd.cli import main
from hrlfd.errors import HrlfdError
from hrlfd.registry import build_config

MAZE = [*TINY_MAZE, "logger=none", "algo=hrac", "demo=null"]


class RunsCode:
    """Unpickling this runs a shell command that creates ``marker`` (what a hostile run directory would do)."""

    def __init__(self, marker: Path):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {shlex.quote(str(self.marker))}",))


def _stop_after_a_batch(monkeypatch, trainer_cls, after: int = 0) -> None:
    """A 'signal' right after the first collector batch beyond ``after`` frames: the checkpoint holds the
    collector in flight (its carrier, the env's runtime state, the RNG states), the parts that were not plain."""
    original = trainer_cls._boundary

    def wrapped(self, collector, *args):
        if collector is not None and self.frames > after and stop_of(self).requested is None:
            stop_of(self).requested = "SIGTERM"
        return original(self, collector, *args)

    monkeypatch.setattr(trainer_cls, "_boundary", wrapped)


def _state_file(run_dir: Path) -> Path:
    return run_dir / "checkpoint" / ckpt.STATE_FILE


@pytest.fixture(scope="module")
def maze_run(tmp_path_factory) -> Path:
    torch.set_num_threads(1)
    run_dir = tmp_path_factory.mktemp("maze") / "run"
    with pytest.MonkeyPatch.context() as m:
        _stop_after_a_batch(m, maze.HRLDiscreteRecipe, after=800)  # in the main phase: both buffers hold data
        assert main(["train", "maze", *MAZE, f"run_dir={run_dir}"]) == 130
    return run_dir


@pytest.fixture
def hostile(tmp_path, maze_run) -> tuple[Path, Path]:
    """A copy of the Maze run whose ``state.pt`` runs code when unpickled, and the file that code creates."""
    run_dir, marker = tmp_path / "shared", tmp_path / "pwned"
    shutil.copytree(maze_run, run_dir)
    state = ckpt.load_state(_state_file(run_dir))
    state["modules"]["policy"]["payload"] = RunsCode(marker)
    torch.save(state, _state_file(run_dir))
    return run_dir, marker


def _one_line(capsys, code: int) -> str:
    return assert_one_line_error(code, capsys.readouterr().err)


# ---------------------------------------------------------------------------------------------- refused
def test_the_payload_runs_code_when_unpickled_unsafely(tmp_path):
    """The check can fail: the same payload, unpickled without a restriction on globals, does run."""
    marker = tmp_path / "ran"
    pickle.loads(pickle.dumps({"x": RunsCode(marker)}))
    assert marker.exists()


@pytest.mark.parametrize("command", ["eval", "resume", "extract"])
def test_a_checkpoint_that_runs_code_is_refused_by_the_cli(capsys, hostile, command):
    run_dir, marker = hostile
    argv = {
        "eval": ["eval", str(run_dir), "--episodes", "2"],
        "resume": ["train", "--resume", str(run_dir)],
        "extract": ["demo", "extract", str(run_dir), "episodes=2", f"out={run_dir.parent / 'x.pt'}"],
    }[command]
    err = _one_line(capsys, main(argv))
    assert "is not a plain-tensor checkpoint (refusing to unpickle posix.system)" in err, err
    assert str(_state_file(run_dir)) in err
    assert not marker.exists()
    assert not (run_dir.parent / "x.pt").exists()


def test_a_refused_checkpoint_does_not_fall_back_to_the_old_one(capsys, maze_run, hostile):
    run_dir, marker = hostile
    shutil.copytree(maze_run / "checkpoint", run_dir / "checkpoint.old")  # a good older checkpoint
    assert "refusing to unpickle posix.system" in _one_line(capsys, main(["train", "--resume", str(run_dir)]))
    assert not marker.exists()
    assert ckpt.load_state(run_dir / "checkpoint.old" / ckpt.STATE_FILE)["frames"] > 0


def _buffer_dir(run_dir: Path) -> Path:
    filled = [name for name, full in ckpt.load_state(_state_file(run_dir))["buffers"].items() if full]
    assert filled
    return run_dir / "checkpoint" / filled[0]


def test_a_replay_buffer_that_runs_code_is_refused(tmp_path, capsys, maze_run):
    """TorchRL's ``ReplayBuffer.loads`` calls ``pickle.load`` on ``prefetch.pkl``; it is checked first."""
    run_dir, marker = tmp_path / "shared", tmp_path / "pwned"
    shutil.copytree(maze_run, run_dir)
    (_buffer_dir(run_dir) / "prefetch.pkl").write_bytes(pickle.dumps(RunsCode(marker)))
    err = _one_line(capsys, main(["train", "--resume", str(run_dir)]))
    assert "prefetch.pkl' is not a plain-tensor checkpoint (refusing to unpickle posix.system)" in err, err
    assert not marker.exists()


def test_a_replay_buffer_with_a_pickle_sidecar_is_refused(tmp_path, capsys, maze_run):
    """``TensorDict.load_memmap`` (TorchRL's storage checkpointer) would unpickle ``other.pickle``."""
    run_dir, marker = tmp_path / "shared", tmp_path / "pwned"
    shutil.copytree(maze_run, run_dir)
    sidecar = _buffer_dir(run_dir) / "storage" / "other.pickle"
    sidecar.write_bytes(pickle.dumps(RunsCode(marker)))
    err = _one_line(capsys, main(["train", "--resume", str(run_dir)]))
    assert "is not a plain-tensor checkpoint (refusing to unpickle" in err and "other.pickle" in err, err
    assert not marker.exists()


def test_an_older_format_and_a_broken_file_are_one_line_each(tmp_path, maze_run):
    run_dir = tmp_path / "run"
    shutil.copytree(maze_run, run_dir)
    state = ckpt.load_state(_state_file(run_dir))
    state["rng"]["numpy"] = np.random.get_state()  # what format 1 stored: an ndarray inside
    torch.save({**state, "format": 1}, _state_file(run_dir))
    with pytest.raises(HrlfdError, match=r"not a plain-tensor checkpoint \(refusing to unpickle numpy\."):
        ckpt.load_checkpoint(run_dir)
    torch.save({**ckpt.load_state(_state_file(maze_run)), "format": 1}, _state_file(run_dir))
    with pytest.raises(HrlfdError, match="has format 1, expected 2"):
        ckpt.load_checkpoint(run_dir)
    data = _state_file(maze_run).read_bytes()
    _state_file(run_dir).write_bytes(data[: len(data) // 2])  # truncated: unreadable, as before
    with pytest.raises(HrlfdError, match="cannot be read"):
        ckpt.load_checkpoint(run_dir)


# ---------------------------------------------------------------------------------------------- incomplete
def _resume_refused(capsys, run_dir: Path) -> str:
    """``train --resume`` of ``run_dir`` fails with one line and leaves its ``metrics.csv`` as it was."""
    rows = (run_dir / "metrics.csv").read_bytes()
    assert rows.count(b"\n") > 1
    err = _one_line(capsys, main(["train", "--resume", str(run_dir)]))
    assert "is incomplete" in err and "cannot resume" in err, err
    assert (run_dir / "metrics.csv").read_bytes() == rows
    assert not (run_dir / "checkpoint.tmp").exists()
    return err


def test_a_checkpoint_without_its_state_is_refused_not_restarted(tmp_path, capsys, maze_run):
    """A ``checkpoint/`` whose ``state.pt`` was lost: before, ``--resume`` started again from frame 0 and
    rewrote ``metrics.csv``; the rows are the run's record and stay."""
    run_dir = tmp_path / "run"
    shutil.copytree(maze_run, run_dir, ignore=shutil.ignore_patterns("run.lock"))
    _state_file(run_dir).unlink()
    err = _resume_refused(capsys, run_dir)
    assert f"checkpoint '{run_dir / 'checkpoint'}' is incomplete (state.pt is missing)" in err, err
    for argv in (["eval", str(run_dir), "--episodes", "1"], ["demo", "extract", str(run_dir), "episodes=1"]):
        assert "is incomplete (state.pt is missing)" in _one_line(capsys, main(argv))


@pytest.mark.parametrize("loss", ["missing", "short"])
def test_a_replay_buffer_with_lost_data_is_refused(tmp_path, capsys, maze_run, loss):
    """A copy that dropped large files (or a full disk) leaves a buffer whose memmaps do not match its
    ``meta.json``; TorchRL would fail deep inside ``loads`` or read garbage."""
    run_dir = tmp_path / "run"
    shutil.copytree(maze_run, run_dir, ignore=shutil.ignore_patterns("run.lock"))
    storage = _buffer_dir(run_dir) / "storage"
    file = max(storage.rglob("*.memmap"), key=lambda f: f.stat().st_size)
    size = file.stat().st_size
    if loss == "missing":
        file.unlink()
        what = "is missing"
    else:
        with open(file, "r+b") as f:
            f.truncate(size - 1)
        what = f"holds {size - 1} of its {size} bytes"
    err = _resume_refused(capsys, run_dir)
    assert f"({file.relative_to(run_dir / 'checkpoint')} {what})" in err, err


def test_a_complete_buffer_passes_the_size_check(maze_run):
    """The sizes the check expects are the ones TorchRL writes (shape × dtype size, every field)."""
    path = maze_run / "checkpoint"
    for name, full in ckpt.load_state(path / ckpt.STATE_FILE)["buffers"].items():
        if full:
            ckpt._check_buffer_dir(path, name)
            assert any((path / name).rglob("*.memmap"))


def test_a_state_that_is_not_plain_is_not_written(tmp_path):
    with pytest.raises(TypeError, match=r"state\['means'\]\['x'\]: numpy.float64"):
        ckpt.save_checkpoint(tmp_path, {"means": {"x": np.float64(1.0)}})
    assert not (tmp_path / "checkpoint").exists()


# ---------------------------------------------------------------------------------------------- plain
def test_plain_values_round_trip_exactly():
    gen = np.random.default_rng(7)
    gen.random(3)
    value = {
        "numpy_rng": np.random.get_state(),
        "generator": gen.bit_generator.state,  # 128-bit Python ints
        "arrays": [
            np.arange(6).astype(dt).reshape(2, 3) for dt in ("f8", "f4", "i8", "u4", "u8", "?", "c16")
        ],
        "odd": (np.array(["ab", "c"]), np.array([], dtype=np.float32), np.array(2.5)),
        "scalars": (np.float32(0.1), np.int64(3), np.bool_(True), 1.5, None, "s"),
        "td": TensorDict({"a": torch.ones(2, 3), "b": {"c": torch.arange(2)}}, batch_size=[2]),
    }
    plain = ckpt.to_plain(value)
    assert ckpt._find_non_plain(plain, "value") is None
    back = ckpt.from_plain(plain)
    assert back["numpy_rng"][0] == "MT19937" and back["numpy_rng"][2:] == value["numpy_rng"][2:]
    np.testing.assert_array_equal(back["numpy_rng"][1], value["numpy_rng"][1])
    assert back["numpy_rng"][1].dtype == np.uint32 and back["generator"] == value["generator"]
    for got, want in zip([*back["arrays"], *back["odd"]], [*value["arrays"], *value["odd"]]):
        assert type(got) is np.ndarray and got.dtype == want.dtype and got.shape == want.shape
        np.testing.assert_array_equal(got, want)
    assert [type(s) for s in back["scalars"]] == [type(s) for s in value["scalars"]]
    assert back["scalars"] == value["scalars"]
    assert (back["td"] == value["td"]).all() and back["td"]["b"].batch_size == torch.Size([2])
    np.random.set_state(back["numpy_rng"])  # accepted as NumPy's own
    with pytest.raises(TypeError, match="dtype object"):
        ckpt.to_plain(np.array([object()]))


def _loads_plain(run_dir: Path) -> dict:
    state = torch.load(_state_file(run_dir), weights_only=True)
    assert state["format"] == ckpt.FORMAT_VERSION
    assert state["collector"]["exact"]  # the carrier and the env's runtime state are in it
    return state


def test_a_maze_checkpoint_loads_with_weights_only(maze_run, capsys):
    state = _loads_plain(maze_run)
    assert isinstance(state["collector"]["env"]["generator"], torch.Tensor)
    assert main(["eval", str(maze_run), "--episodes", "2"]) == 0  # the control: a plain checkpoint is used
    assert "eval_reward:" in capsys.readouterr().out


def test_an_ant_checkpoint_loads_with_weights_only(tmp_path, monkeypatch):
    run_dir = tmp_path / "run"
    _stop_after_a_batch(monkeypatch, continuous.HRLContinuousRecipe)
    with pytest.raises(KeyboardInterrupt, match="SIGTERM at frame 100: checkpoint saved"):
        continuous.train(build_config("ant_maze", [*ANT_TINY, f"run_dir={run_dir}", "algo=hrac"]))
    env = _loads_plain(run_dir)["collector"]["env"]
    assert env["sim_state"]["data"].dtype == torch.float64  # MuJoCo's state, bit for bit


def test_a_metaworld_checkpoint_loads_with_weights_only(tmp_path, monkeypatch):
    run_dir = tmp_path / "run"
    _stop_after_a_batch(monkeypatch, continuous.HRLContinuousRecipe)  # Meta-World runs on it too
    with pytest.raises(KeyboardInterrupt, match="SIGTERM at frame 25: checkpoint saved"):
        continuous.train(build_config("drawer_open", [*METAWORLD_TINY, f"run_dir={run_dir}", "algo=hrac"]))
    envs = _loads_plain(run_dir)["collector"]["env"]["envs"]
    assert envs and "mj" in envs[0] and "attrs" in envs[0]
