import contextlib
import io
import os

import pytest
import torch

#: A Maze run of 2,400 frames (pre-training to 800, evaluations every 800) that still exercises every phase.
TINY_MAZE = [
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
