import contextlib
import hashlib
import io
import json
import os
from pathlib import Path

import pytest
import torch

#: A Maze run of 2,400 frames (pre-training to 800, evaluations every 800) that still exercises every phase, of the
#: paper's method (``algo=rbrs``; the recipe's default, ``rbrs_forger``, adds ForgER's replay: ``test_forger.py``).
TINY_MAZE = [
    "algo=rbrs",
    "frames=2400",
    "adj_init_frames=800",
    "adj_init_epochs=2",
    "adj_retrain_frames=1200",
    "adj_epochs=1",
    "warmup_transitions=40",
    "eval_every=800",
    "eval_episodes=4",
    "hidden=32",
    "num_envs=4",
    "rollout_len=20",
    "ctrl_layout=batch",
    "progress=false",
]

#: A 400-frame Ant run (two evaluations, a checkpoint every 200 frames) on the CPU.
TINY_ANT = [
    "frames=400",
    "num_envs=2",
    "rollout_len=50",
    "max_steps=60",
    "hidden=32",
    "eval_every=200",
    "eval_episodes=2",
    "learning_starts=100",
    "ctrl_batch=16",
    "man_batch=16",
    "ctrl_buffer=1000",
    "man_buffer=100",
    "adj_retrain_frames=200",
    "adj_epochs=1",
    "checkpoint_every=200",
    "logger=none",
    "progress=false",
    "device=cpu",
]
#: A 150-frame Meta-World run (two evaluations, a checkpoint every 75 frames) on the CPU.
TINY_METAWORLD = [
    "frames=150",
    "hidden=32",
    "eval_every=75",
    "eval_episodes=2",
    "learning_starts=50",
    "ctrl_batch=16",
    "man_batch=16",
    "ctrl_buffer=500",
    "man_buffer=100",
    "adj_retrain_frames=75",
    "adj_epochs=1",
    "checkpoint_every=75",
    "logger=none",
    "progress=false",
    "device=cpu",
]

#: The modules that take longest, in that order, run first: xdist (``-n auto --dist worksteal``, pyproject) hands
#: each worker a share of the queue in order and lets a free one steal from the other's tail, so longest-first
#: leaves short tests for the end, where the two workers even out.
LONGEST_FIRST = (
    "test_resume.py",
    "test_metaworld_agent.py",
    "test_sweep_ray.py",
    "test_metaworld_envs.py",
    "test_ant_agent.py",
    "test_cli.py",
    "test_fuzz.py",
    "test_maze_schedule.py",
    "test_maze_workers.py",
)


def pytest_collection_modifyitems(config, items):
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))


os.environ.setdefault("WANDB_MODE", "offline")
os.environ.setdefault("WANDB_SILENT", "true")


@pytest.fixture(autouse=True)
def _one_thread():
    torch.set_num_threads(1)
    torch.manual_seed(0)


@pytest.fixture(scope="module", autouse=True)
def _demo_registry_left_as_found():
    """Validators a test module registers (Ant, Meta-World) must not leak into other modules' registry checks."""
    from hrlfd.data.demo import ENV_VALIDATORS

    saved = dict(ENV_VALIDATORS)
    yield
    ENV_VALIDATORS.clear()
    ENV_VALIDATORS.update(saved)


def stop_of(recipe):
    """The :class:`~hrlfd.run.signals.StopOnSignal` a training loop reads at its batch boundaries (a test sets
    its ``requested`` to deliver a 'signal' at a chosen frame)."""
    return recipe.checkpointer.stop if hasattr(recipe, "checkpointer") else recipe.stop


def run_cli(argv: list[str]) -> tuple[int, str]:
    """``hrlfd`` with ``argv`` in-process: (exit code, stderr); argparse's usage errors exit from inside ``main``
    as in a shell, so SystemExit gives the code."""
    from hrlfd.cli import main

    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = main(argv)
        except SystemExit as e:
            code = e.code
    return code, err.getvalue()


def assert_one_line_error(code: int, err: str, message: str | None = None) -> str:
    """The CLI's contract for bad input: exit 2 and one ``hrlfd: error: ...`` line (holding ``message``), no
    traceback. Returns the line."""
    lines = err.strip().splitlines()
    assert code == 2, err
    assert len(lines) == 1 and lines[0].startswith("hrlfd: error: "), err
    assert "Traceback" not in err
    if message is not None:
        assert message in lines[0], err
    return lines[0]


def maze_corridor_demo(**changes):
    """A valid 4-step Maze demo along the bottom corridor, each step one cell nearer G; ``changes`` replace fields."""
    from hrlfd.data.demo import Demonstration
    from hrlfd.envs.maze import MAZE_ENV_ID

    fields = dict(
        states=torch.tensor([[11.0, 1.0], [10.0, 1.0], [10.0, 2.0], [10.0, 3.0]]),
        subgoals=torch.tensor([[10.0, 3.0]] * 4),
        actions=torch.tensor([0, 3, 3, 3]),
        env_id=MAZE_ENV_ID,
        subgoal_kind="absolute",
        metadata={"source": "test", "quality": 1},
    )
    fields.update(changes)
    return Demonstration(**fields)


def stop_run_at(monkeypatch, recipe_cls, frames: int) -> None:
    """Deliver a 'signal' right after the batch of ``recipe_cls`` that reaches ``frames`` (what the real handler
    sets)."""
    original = recipe_cls._boundary

    def wrapped(self, *args):
        if self.frames == frames and stop_of(self).requested is None:
            stop_of(self).requested = "SIGTERM"
        return original(self, *args)

    monkeypatch.setattr(recipe_cls, "_boundary", wrapped)


def stop_maze_at(monkeypatch, frames: int) -> None:
    """:func:`stop_run_at` for the Maze recipe."""
    import hrlfd.recipes.hrl_discrete as maze

    stop_run_at(monkeypatch, maze.HRLDiscreteRecipe, frames)


@pytest.fixture(scope="session")
def shared_maze_run(tmp_path_factory, request):
    """``get(*overrides, stop_at=None)``: the run directory of ``hrlfd train maze TINY_MAZE + overrides``,
    trained once per test session and shared by every module (and every xdist worker) that asks for the same
    config; ``stop_at``: stopped by a SIGTERM after the batch that reaches that frame (exit 130).

    Runs are keyed by their parsed config, so ``algo=rbrs`` and ``algo=rbrs demo=maze_q4`` (the default demo) are
    one run. A shared run is read-only: a test that changes one copies it first.
    """
    from filelock import FileLock

    from hrlfd.config import to_dict
    from hrlfd.registry import build_config

    worker = getattr(request.config, "workerinput", None)
    root = tmp_path_factory.getbasetemp()
    root = (root.parent if worker is not None else root) / "shared-maze-runs"
    root.mkdir(parents=True, exist_ok=True)

    def get(*overrides: str, stop_at: int | None = None) -> Path:
        argv = [*TINY_MAZE, *overrides]
        config = {k: v for k, v in to_dict(build_config("maze", argv)).items() if k != "run_dir"}
        key = hashlib.sha1(json.dumps([config, stop_at], sort_keys=True, default=str).encode()).hexdigest()[
            :12
        ]
        run_dir = root / key
        with FileLock(str(root / f"{key}.lock")):
            if not (root / f"{key}.done").is_file():
                import shutil

                from hrlfd.cli import main

                torch.set_num_threads(1)
                shutil.rmtree(run_dir, ignore_errors=True)  # what an earlier, failed attempt left

                out = io.StringIO()
                with pytest.MonkeyPatch.context() as m, contextlib.redirect_stdout(out):
                    if stop_at is not None:
                        stop_maze_at(m, stop_at)
                    code = main(["train", "maze", *argv, f"run_dir={run_dir}"])
                assert code == (0 if stop_at is None else 130)
                if stop_at is None:  # the CLI's last line names the run directory
                    assert out.getvalue().strip().splitlines()[-1] == f"run_dir: {run_dir}"
                (root / f"{key}.done").touch()
        return run_dir

    return get


@pytest.fixture(scope="session")
def drawer_demo(tmp_path_factory):
    """A quality-3 drawer-open demo (the noisy expert, seed 0), saved once per session (per xdist worker)."""
    from hrlfd.data.demo import save_demo
    from hrlfd.data.metaworld_demos import make_demo

    return save_demo(make_demo("drawer_open", 3, 0), tmp_path_factory.mktemp("demo") / "drawer_q3.pt")


def metrics_rows(run_dir) -> list[dict[str, str]]:
    """A run's ``metrics.csv`` rows as strings, ``wall_s`` left out (it differs between two equal runs)."""
    import csv

    with open(Path(run_dir) / "metrics.csv", newline="") as f:
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(f)]


def stopped_and_resumed(monkeypatch, recipe_cls, argv: list[str], root, stop_at: int):
    """``hrlfd`` ``argv`` run to its end in ``root/ref``, and again in ``root/run`` stopped after frame ``stop_at``
    (exit 130) then resumed: (the reference's rows, the resumed run's rows, the resumed run's directory)."""
    from hrlfd.cli import main

    assert main([*argv, f"run_dir={root / 'ref'}"]) == 0
    run_dir = root / "run"
    with monkeypatch.context() as m:
        stop_run_at(m, recipe_cls, stop_at)
        assert main([*argv, f"run_dir={run_dir}"]) == 130
    assert main(["train", "--resume", str(run_dir)]) == 0
    return metrics_rows(root / "ref"), metrics_rows(run_dir), run_dir
