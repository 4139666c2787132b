"""Every CLI error path a user can reach: one line ``hrlfd: error: …`` naming the problem, exit code 2, and the
installed ``hrlfd`` console script itself."""

import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
import yaml
from conftest import assert_one_line_error

from hrlfd.cli import main


def _one_line(capsys, code: int, message: str) -> None:
    assert_one_line_error(code, capsys.readouterr().err, message)


@pytest.fixture
def run_without_checkpoint(tmp_path):
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    (run_dir / "config.yaml").write_text(yaml.safe_dump({"recipe": "maze", "seed": 0}))
    (run_dir / "metrics.csv").write_text("frames,eval_reward\n")
    return run_dir


def test_train_refuses_a_non_empty_run_dir(tmp_path, capsys):
    run_dir = tmp_path / "taken"
    run_dir.mkdir()
    (run_dir / "notes.txt").write_text("someone's files")
    _one_line(capsys, main(["train", "maze", "logger=none", f"run_dir={run_dir}"]), str(run_dir))
    assert (run_dir / "notes.txt").read_text() == "someone's files"


def test_eval_and_extract_need_a_checkpoint(run_without_checkpoint, capsys):
    _one_line(capsys, main(["eval", str(run_without_checkpoint)]), "has no checkpoint")
    _one_line(capsys, main(["demo", "extract", str(run_without_checkpoint)]), "has no checkpoint")


@pytest.mark.parametrize("episodes", ["0", "-3"])
def test_eval_and_extract_refuse_no_episodes(run_without_checkpoint, capsys, episodes):
    _one_line(
        capsys, main(["eval", str(run_without_checkpoint), "--episodes", episodes]), "episodes must be ≥ 1"
    )
    code = main(["demo", "extract", str(run_without_checkpoint), f"episodes={episodes}"])
    _one_line(capsys, code, "episodes must be ≥ 1")


@pytest.mark.skipif(torch.cuda.is_available(), reason="checks the message of a machine without a GPU")
def test_device_cuda_without_a_gpu(tmp_path, capsys):
    run_dir = tmp_path / "never"
    code = main(["train", "maze", "logger=none", "device=cuda", f"run_dir={run_dir}"])
    _one_line(capsys, code, "cuda")
    assert not run_dir.exists()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["demo", "make", "moon"], "unknown demo task 'moon'"),
        (["demo", "make", "maze", "quality=high"], "must be integers"),
        (["demo", "make", "maze", "colour=red"], "unknown demo option(s) colour"),
        (["demo", "make", "maze", "quality"], "key=value"),
        (["demo", "extract", "RUN", "pick=first"], "unknown pick 'first'"),
        (["demo", "extract", "RUN", "episodes=many"], "must be integers"),
    ],
)
def test_demo_command_errors(tmp_path, capsys, argv, message):
    argv = [str(tmp_path) if a == "RUN" else a for a in argv]
    _one_line(capsys, main(argv), message)


def test_demo_import_errors(tmp_path, capsys):
    import numpy as np

    np.save(tmp_path / "s.npy", np.zeros((4, 2)))
    np.save(tmp_path / "g.npy", np.zeros((4, 2)))
    files = ["--states", str(tmp_path / "s.npy"), "--subgoals", str(tmp_path / "g.npy")]
    out = ["--out", str(tmp_path / "x.pt")]
    _one_line(capsys, main(["demo", "import", "moon", *files, *out]), "unknown demo task 'moon'")
    _one_line(capsys, main(["demo", "import", "maze", *files, *out]), "the Maze import needs --actions")
    assert not (tmp_path / "x.pt").exists()


def test_installed_console_script():
    """The ``hrlfd`` executable that installing the package put beside this interpreter (``<venv>/bin/hrlfd``, not
    ``python -m`` and not whichever ``hrlfd`` comes first on PATH), run as a user's shell runs it."""
    bin_dir = Path(sys.executable).parent
    exe = bin_dir / "hrlfd"
    assert exe.is_file() and os.access(exe, os.X_OK), f"no executable console script at {exe}"
    head = exe.read_text().splitlines()[:3]  # its interpreter is this environment's python
    assert head[0].startswith("#!") and any(str(bin_dir / "python") in line for line in head), head
    res = subprocess.run([str(exe), "train", "maze", "k=0"], capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and res.stderr.strip().splitlines() == ["hrlfd: error: k must be ≥ 1, got 0"]
    res = subprocess.run([str(exe), "--help"], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0 and "train" in res.stdout and "demo" in res.stdout


def test_bad_input_and_help_are_answered_before_torch_loads():
    """A bad override, an unknown recipe or algo, ``hrlfd config`` and ``--help`` are answered from the schemas
    (:mod:`hrlfd.agents.discrete_config`, :mod:`hrlfd.agents.continuous_config`) and the YAML files alone: the
    CLI has imported no torch by then, so a typo is not answered only after the seconds torch takes to load."""
    code = """if True:
        import contextlib, io, sys
        from hrlfd.cli import main
        for argv in (["train", "maze", "k=0"], ["train", "drawer_open", "frames=-1"],
                     ["train", "ant_gather", "algo=bogus"], ["train", "nope"], ["config", "door_open", "algo=hrac"], ["--help"]):
            err = io.StringIO()
            with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
                try:
                    status = main(argv)
                except SystemExit as e:
                    status = e.code
            print(status, "torch" in sys.modules, err.getvalue().strip().splitlines()[:1])
        print(all(f"hrlfd.agents.{f}_config" in sys.modules for f in ("discrete", "continuous")))
    """
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    lines = res.stdout.strip().splitlines()
    assert lines == [
        "2 False ['hrlfd: error: k must be ≥ 1, got 0']",
        "2 False ['hrlfd: error: frames must be > 0, got -1']",
        "2 False [\"hrlfd: error: unknown algo 'bogus'; expected one of "
        'hrl0, hrac, hrl_rs, rbrs, lfd_hrl, lfd_hrl_ac, forger, a2, uof, rbrs_forger"]',
        "2 False [\"hrlfd: error: unknown recipe 'nope'; expected one of "
        'maze, ant_maze, ant_gather, door_open, drawer_open"]',
        "0 False []",
        "0 False []",
        "True",  # the check sees what was imported: both schemas were
    ], res.stdout


def test_the_registry_schema_is_each_recipe_modules_config():
    """The registry names each recipe's schema apart from its module (so a config is checked without torch);
    both must be the one class that ``hrlfd eval`` and ``--resume`` rebuild a saved config with."""
    from hrlfd.registry import RECIPES, recipe_module, recipe_schema

    for name in RECIPES:
        assert recipe_schema(name) is recipe_module(name).Config, name
