"""The real CLI: smoke runs of every variant at a tiny budget, the run directory, and every bad input."""

import csv
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import TINY_MAZE

from hrlfd.cli import main

#: The runs' overrides beyond TINY_MAZE: those of test_resume's reference, so that its rbrs run is shared.
EXTRA = ["man_buffer=100", "checkpoint_every=400"]
TINY = [*TINY_MAZE, *EXTRA]
#: the logger of the variant test's ``hrl0`` run, which test_csv_logger reads
CSV_RUN_LOGGER = "logger=csv"


def _train(tmp_path: Path, capsys, *extra: str) -> Path:
    run_dir = tmp_path / "run"
    assert main(["train", "maze", *TINY, f"run_dir={run_dir}", *extra]) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last == f"run_dir: {run_dir}"
    return run_dir


@pytest.mark.parametrize("algo", ["hrl0", "hrac", "hrl_rs", "rbrs"])
def test_every_variant_trains_and_writes_its_run_dir(shared_maze_run, algo):
    demo = "demo=null" if algo in ("hrl0", "hrac") else "demo=maze_q4"
    run_dir = shared_maze_run(
        *EXTRA, f"algo={algo}", demo, CSV_RUN_LOGGER if algo == "hrl0" else "logger=none"
    )
    for name in (
        "config.yaml",
        "metrics.csv",
        "checkpoint/state.pt",
        "curve.png",
        "visits.pt",
        "eval_paths.pt",
    ):
        assert (run_dir / name).is_file(), name
    rows = list(csv.DictReader((run_dir / "metrics.csv").read_text().splitlines()))
    assert len(rows) >= 2
    assert [int(r["frames"]) for r in rows] == sorted(int(r["frames"]) for r in rows)
    assert {"frames", "wall_s", "eval_reward", "eval_success", "adjacency_accuracy"} <= set(rows[0])
    last = rows[-1]
    assert 0.0 <= float(last["eval_success"]) <= 1.0 and -20 <= float(last["eval_reward"]) <= 5.8
    assert int(last["frames"]) == 2400
    # the coefficients of the variant are the ones used
    reach = [float(r["reachability_hinge"]) for r in rows if r.get("reachability_hinge")]
    if algo in ("hrl0", "hrac"):
        assert all(v == 0.0 for v in reach)
    if algo in ("hrl_rs", "rbrs"):
        assert any(r.get("demo_potential") for r in rows)


def test_wandb_offline_run_and_eval_and_plot(tmp_path, capsys):
    run_dir = _train(tmp_path, capsys, "algo=hrac", "demo=null", "logger=wandb")
    assert list((run_dir / "wandb").glob("offline-run-*")), "no offline W&B run written"
    assert main(["eval", str(run_dir), "--episodes", "4"]) == 0
    out = capsys.readouterr().out
    assert "eval_reward:" in out and "eval_success:" in out
    assert main(["eval", str(run_dir), "--episodes", "4"]) == 0
    assert capsys.readouterr().out == out  # seeded: the same figures every time
    assert main(["plot", str(run_dir), "--out", str(tmp_path / "plots")]) == 0
    assert (tmp_path / "plots" / "curves.png").stat().st_size > 5000


def test_off_policy_correction_relabels_the_critics_subgoals(shared_maze_run):
    # the run test_resume resumes with the correction (its table rebuilt every 3 controller updates)
    run_dir = shared_maze_run(*EXTRA, "logger=none", "off_policy_correction=true", "correction_refresh=3")
    rows = list(csv.DictReader((run_dir / "metrics.csv").read_text().splitlines()))
    kept = [float(r["correction_kept_stored"]) for r in rows if r.get("correction_kept_stored")]
    # the warm-up's uniform subgoals rarely explain what the controller did: most are replaced
    assert kept and all(0.0 <= v < 0.5 for v in kept)
    plain = shared_maze_run(*EXTRA, "algo=hrac", "demo=null", "logger=none")
    assert "correction_kept_stored" not in (plain / "metrics.csv").read_text().splitlines()[0]


def test_csv_logger(shared_maze_run):
    """TorchRL's CSVLogger gets every evaluation row: one ``step,value`` file per logged column, equal to
    ``metrics.csv`` at the same frames."""
    run_dir = shared_maze_run(*EXTRA, "algo=hrl0", "demo=null", CSV_RUN_LOGGER)
    rows = list(csv.DictReader((run_dir / "metrics.csv").read_text().splitlines()))
    scalars = {p.stem: p for p in (run_dir / "logs").rglob("scalars/*.csv")}
    assert {"eval_reward", "eval_success", "loss_controller", "loss_manager_critic"} <= set(scalars)
    for name in ("eval_reward", "loss_manager_critic"):
        logged = [line.split(",") for line in scalars[name].read_text().split()]
        expected = [(int(r["frames"]), float(r[name])) for r in rows if r[name] != ""]
        assert len(expected) >= 2 and [(int(f), float(v)) for f, v in logged] == expected


BAD = [
    (["algo=nope"], "unknown algo"),
    (["k=0"], "k must be"),
    (["frames=0"], "frames must be > 0"),
    (["frames=-5"], "frames must be > 0"),
    (["num_envs=0"], "num_envs must be ≥ 1"),
    (["eta_reachability=-1"], "eta_reachability must be ≥ 0"),
    (["shaping=-0.5"], "shaping must be ≥ 0"),
    (["eta_adjacency=-2"], "eta_adjacency must be ≥ 0"),
    (["nosuchkey=1"], "unknown config key 'nosuchkey'"),
    (["seed=abc"], "'seed'"),
    (["logger=tensorboard"], "unknown logger"),
    (["device=tpu"], "unknown device"),
    (["demo=/no/such/demo.pt"], "not found"),
    (["algo=rbrs", "demo=null"], "uses the demonstration"),
    (["justaword"], "key=value"),
    (["off_policy_correction=true", "correction_refresh=0"], "correction_refresh must be ≥ 1"),
]


@pytest.mark.parametrize("args,message", BAD)
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, args, message):
    run_dir = tmp_path / "never"
    code = main(["train", "maze", "logger=none", "frames=100", f"run_dir={run_dir}", *args])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and err.startswith("hrlfd: error:") and message in err
    assert not run_dir.exists()


def test_bad_demo_files(tmp_path, capsys):
    import torch

    from hrlfd.data.demo import load_demo, save_demo

    good = load_demo("maze_q4")
    cases = {}
    bad = good.__class__(**{**good.__dict__, "states": good.states.clone()})
    bad.states[3] = torch.tensor([0.0, 0.0])  # a wall
    cases["wall"] = bad
    nan = good.__class__(**{**good.__dict__, "subgoals": good.subgoals.clone()})
    nan.subgoals[0, 0] = float("nan")
    cases["nan"] = nan
    for name, demo in cases.items():
        path = tmp_path / f"{name}.pt"
        torch.save(
            {
                "format": "hrlfd-demo",
                "version": 1,
                "env_id": demo.env_id,
                "subgoal_kind": demo.subgoal_kind,
                "states": demo.states,
                "subgoals": demo.subgoals,
                "actions": demo.actions,
                "metadata": demo.metadata,
            },
            path,
        )
        run_dir = tmp_path / f"run_{name}"
        assert main(["train", "maze", f"demo={path}", f"run_dir={run_dir}", "logger=none"]) == 2
        assert len(capsys.readouterr().err.strip().splitlines()) == 1
        assert not run_dir.exists()
    (tmp_path / "junk.pt").write_bytes(b"not a torch file")
    assert main(["train", "maze", f"demo={tmp_path / 'junk.pt'}", "logger=none"]) == 2
    save_demo(good, tmp_path / "ok.pt")
    assert main(["demo", "show", str(tmp_path / "ok.pt"), "--png", str(tmp_path / "ok.png")]) == 0
    assert (tmp_path / "ok.png").is_file()


def test_unknown_recipe_and_not_a_run_dir(tmp_path, capsys):
    assert main(["train", "nosuchtask"]) == 2
    assert "unknown recipe" in capsys.readouterr().err
    assert main(["eval", str(tmp_path)]) == 2
    assert main(["plot", str(tmp_path)]) == 2


def test_demo_make_and_import(tmp_path, capsys):
    import numpy as np

    out = tmp_path / "q5.pt"
    assert main(["demo", "make", "maze", "quality=5", f"out={out}"]) == 0
    assert "5.8" in capsys.readouterr().out
    assert main(["demo", "make", "maze", "quality=9"]) == 2
    from hrlfd.data.demo import load_demo

    demo = load_demo(out)
    np.save(tmp_path / "s.npy", demo.states.numpy().astype(np.int64))
    np.save(tmp_path / "a.npy", demo.actions.numpy().astype(np.int64))
    np.save(tmp_path / "g.npy", demo.subgoals.numpy().astype(np.float32)[:, None, :])
    args = [
        "demo",
        "import",
        "maze",
        "--states",
        str(tmp_path / "s.npy"),
        "--actions",
        str(tmp_path / "a.npy"),
        "--subgoals",
        str(tmp_path / "g.npy"),
        "--out",
        str(tmp_path / "imp.pt"),
    ]
    assert main(args) == 0
    assert load_demo(tmp_path / "imp.pt").states.shape == demo.states.shape
    np.save(tmp_path / "a.npy", np.zeros((3, 2), dtype=np.int64))
    assert main(args) == 2


def test_console_script_entry_point(tmp_path):
    """``python -m hrlfd.cli`` (the module's ``__main__`` guard) in a subprocess; the installed ``hrlfd`` script
    itself: test_cli_errors.test_installed_console_script."""
    res = subprocess.run(
        [sys.executable, "-m", "hrlfd.cli", "train", "maze", "k=0"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 2 and res.stderr.strip().splitlines() == ["hrlfd: error: k must be ≥ 1, got 0"]
