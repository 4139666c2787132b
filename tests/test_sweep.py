"""``hrlfd sweep``'s pure parts (no Ray): the grid, names, configuration sets, a trial's plan and command, the
rows it reports, and ``hrlfd report``'s numbers against hand computations on made-up runs."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import pytest
from conftest import assert_one_line_error, run_cli

from hrlfd.errors import HrlfdError
from hrlfd.sweep.driver import create_sweep, load_sweep, trial_status
from hrlfd.sweep.grid import Trial, expand_values, grid, load_config_set, make_trials
from hrlfd.sweep.report import config_label, group_trials, report
from hrlfd.sweep.trial import read_rows, run_state, trial_command


def test_values_expand_lists_and_inclusive_integer_ranges():
    assert expand_values("0-4") == ["0", "1", "2", "3", "4"]
    assert expand_values("0-2,7,1") == ["0", "1", "2", "7"]
    assert expand_values("hrac,rbrs") == ["hrac", "rbrs"]
    assert expand_values("maze_q3") == ["maze_q3"]
    assert expand_values("-1") == ["-1"]  # a negative number, not a range
    with pytest.raises(HrlfdError, match="empty value list"):
        expand_values(",")


def test_grid_is_the_product_with_the_seed_last_and_varying_keys_in_names():
    points = grid(["seed=0-1", "algo=hrac,rbrs", "m=3"])
    assert [label for label, _ in points] == ["algo=hrac-s0", "algo=hrac-s1", "algo=rbrs-s0", "algo=rbrs-s1"]
    assert points[1][1] == ("algo=hrac", "m=3", "seed=1")
    with pytest.raises(HrlfdError, match="given twice"):
        grid(["seed=0", "seed=1"])
    with pytest.raises(HrlfdError, match="set by the sweep"):
        grid(["run_dir=/tmp/x"])
    with pytest.raises(HrlfdError, match="not a key=value"):
        grid(["seed"])


def test_trials_from_a_configuration_set_times_the_grid(tmp_path):
    path = tmp_path / "set.yaml"
    path.write_text("hrac: [algo=hrac, demo=null]\nrbrs q4: [algo=rbrs, demo=maze_q4]\n")
    trials = make_trials("maze", ["seed=5,6", "frames=1000"], load_config_set(path))
    assert [t.name for t in trials] == ["hrac-s5", "hrac-s6", "rbrs_q4-s5", "rbrs_q4-s6"]
    assert trials[3].overrides == ("algo=rbrs", "demo=maze_q4", "frames=1000", "seed=6")
    assert trials[3].seed() == 6 and trials[3].group() == (
        "maze",
        ("algo=rbrs", "demo=maze_q4", "frames=1000"),
    )
    with pytest.raises(HrlfdError, match="both set seed"):
        make_trials("maze", ["seed=0"], {"a": ["seed=1"]})
    path.write_text("a: algo=hrac\n")
    with pytest.raises(HrlfdError, match="expected a list"):
        load_config_set(path)
    path.write_text("a: [algo=hrac, algo=rbrs]\n")
    with pytest.raises(HrlfdError, match="given twice"):
        load_config_set(path)


def test_two_trials_may_not_share_a_run_directory():
    with pytest.raises(HrlfdError, match="share the run directory"):
        make_trials("maze", ["seed=0"], {"a b": ["algo=hrac"], "a_b": ["algo=rbrs"]})


def test_sweep_spec_round_trips_and_a_non_empty_directory_is_refused(tmp_path):
    trials = make_trials("maze", ["seed=0-2", "algo=hrac"])
    d = create_sweep(tmp_path / "sw", trials, max_concurrent=2)
    spec = load_sweep(d)
    assert spec["trials"] == trials and spec["max_concurrent"] == 2 and spec["group"] == "sw"
    assert spec["runs_dir"] == d / "runs"
    shared = load_sweep(create_sweep(tmp_path / "sw2", trials, runs_dir=tmp_path / "shared"))["runs_dir"]
    assert shared == tmp_path / "shared"
    with pytest.raises(HrlfdError, match="not empty"):
        create_sweep(d, trials)
    with pytest.raises(HrlfdError, match="not a sweep directory"):
        load_sweep(tmp_path)
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "sweep.json").write_text("{")
    with pytest.raises(HrlfdError, match="not a readable sweep spec"):
        load_sweep(tmp_path / "bad")


def _write_run(run_dir: Path, rows: list[dict], frames: int | None = None, curve: bool = False) -> None:
    run_dir.mkdir(parents=True, exist_ok=True)
    keys = list(rows[0]) if rows else ["frames"]
    with (run_dir / "metrics.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, keys)
        w.writeheader()
        w.writerows(rows)
    if frames is not None:
        (run_dir / "config.yaml").write_text(f"recipe: maze\nframes: {frames}\n")
    if curve:
        (run_dir / "curve.png").write_bytes(b"")


def test_a_trial_is_done_only_with_its_curve_and_its_frames_reached(tmp_path):
    d = tmp_path / "r"
    assert run_state(d) == "fresh"
    d.mkdir()
    assert run_state(d) == "fresh"  # died before it saved its config
    _write_run(d, [{"frames": 800, "eval_reward": 1.0}], frames=1600)
    assert run_state(d) == "resume"
    (d / "curve.png").write_bytes(b"")
    assert run_state(d) == "resume"  # a curve but fewer frames than asked: extended by --resume
    _write_run(d, [{"frames": 800, "eval_reward": 1.0}, {"frames": 1600, "eval_reward": 2.0}], frames=1600)
    assert run_state(d) == "done"


def test_a_trial_that_tune_ended_without_an_error_is_terminated_only_if_its_run_finished(tmp_path):
    d = tmp_path / "r"
    _write_run(d, [{"frames": 800, "eval_reward": 1.0}], frames=1600)
    (d / "curve.png").write_bytes(b"")
    assert trial_status(None, d) == "UNFINISHED"  # Tune lost its node mid-run: no error, no finished run
    assert trial_status(RuntimeError("train failed"), d) == "ERROR"
    _write_run(d, [{"frames": 800, "eval_reward": 1.0}, {"frames": 1600, "eval_reward": 2.0}], frames=1600)
    assert trial_status(None, d) == "TERMINATED"
    assert trial_status(RuntimeError("after its last row"), d) == "ERROR"
    assert trial_status(None, tmp_path / "never_started") == "UNFINISHED"


def test_an_interrupted_fit_gives_every_trial_a_status_from_its_run(tmp_path):
    """Tune's ``fit()`` stopped by SIGINT returns results without a config for the trials it never started: each
    trial still gets a status, from its result where it has one, else from its run directory."""
    from types import SimpleNamespace

    from hrlfd.sweep.driver import grid_statuses

    trials = [Trial(n, "maze", ("seed=0",)) for n in ("done", "errored", "cut", "never")]
    finished = [{"frames": 800, "eval_reward": 1.0}, {"frames": 1600, "eval_reward": 2.0}]
    _write_run(tmp_path / "done", finished, frames=1600)
    (tmp_path / "done" / "curve.png").write_bytes(b"")
    _write_run(tmp_path / "errored", finished[:1], frames=1600)
    _write_run(tmp_path / "cut", finished[:1], frames=1600)
    grid = [
        SimpleNamespace(config={"trial": {"name": "errored"}}, error=RuntimeError("train failed")),
        SimpleNamespace(config=None, error=None),  # a trial Tune never started
        SimpleNamespace(config={}, error=None),
    ]
    statuses = grid_statuses(grid, trials, tmp_path)
    assert statuses == {"done": "TERMINATED", "errored": "ERROR", "cut": "UNFINISHED", "never": "UNFINISHED"}


def test_trial_commands_start_or_resume(tmp_path):
    t = Trial("a-s0", "maze", ("algo=hrac", "seed=0"))
    fresh = trial_command(t, tmp_path / "a-s0", "grp", "fresh")
    assert fresh[-6:] == [
        "maze",
        "algo=hrac",
        "seed=0",
        "progress=false",
        "wandb_group=grp",
        f"run_dir={tmp_path / 'a-s0'}",
    ]
    assert trial_command(t, tmp_path / "a-s0", "grp", "resume")[-2:] == ["--resume", str(tmp_path / "a-s0")]
    longer = Trial("a-s0", "maze", ("frames=900", "seed=0", "frames=1000"))
    assert trial_command(longer, tmp_path, "grp", "resume")[-3:] == ["--resume", str(tmp_path), "frames=1000"]


def test_rows_leave_out_a_half_written_line_and_read_empty_cells_as_nan(tmp_path):
    path = tmp_path / "metrics.csv"
    path.write_text("frames,eval_reward,loss\n800,1.5,\n1600,2.5,0.1\n2400,3")
    rows = read_rows(path)
    assert [r["frames"] for r in rows] == [800, 1600]
    assert math.isnan(rows[0]["loss"]) and rows[1]["eval_reward"] == 2.5
    assert read_rows(tmp_path / "missing.csv") == []


def test_report_pools_seeds_per_configuration_against_hand_numbers(tmp_path):
    trials = make_trials("maze", ["seed=0-4"], {"hrac": ["algo=hrac"], "rbrs": ["algo=rbrs"]})
    d = create_sweep(tmp_path / "sw", trials)
    rewards = {  # eval_reward at 800, 1600, 2400 frames
        "rbrs-s0": [1.0, 5.6, 5.7],  # first ≥ 5.5 at 1600
        "rbrs-s1": [1.0, 2.0, 5.5],  # at 2400
        "rbrs-s2": [1.0, 2.0, 4.2],  # never
        "rbrs-s3": [5.6, 5.0, 5.8],  # at 800
        "rbrs-s4": [1.0, 2.0, 5.9],  # at 2400
        "hrac-s0": [1.0, 2.0, 3.0],
        "hrac-s1": [1.0, 2.0, 3.5],
        "hrac-s2": [1.0, 2.0, 2.0],
        "hrac-s3": [1.0, 2.0, 4.0],  # hrac-s4 has no rows yet
    }
    for name, values in rewards.items():
        rows = [{"frames": f, "wall_s": f / 100, "eval_reward": r} for f, r in zip((800, 1600, 2400), values)]
        _write_run(d / "runs" / name, rows, frames=2400, curve=True)
    lives = {"rbrs-s0": [("a" * 40, False), ("b" * 40, True)], "rbrs-s1": [("a" * 40, False)]}
    for name, code in lives.items():  # the other runs have no provenance record
        record = [{"git_commit": c, "git_dirty": dirty} for c, dirty in code]
        (d / "runs" / name / "run.json").write_text(json.dumps({"wandb_id": "x", "lives": record}))
    table, out = report(d, reps=200)
    assert out["code"] == {
        "aaaaaaaaaa": ["rbrs-s0", "rbrs-s1"],
        "bbbbbbbbbb+changes": ["rbrs-s0"],
        "unrecorded": ["hrac-s0", "hrac-s1", "hrac-s2", "hrac-s3", "rbrs-s2", "rbrs-s3", "rbrs-s4"],
    }
    assert "3 versions, compare with care" in out["code_summary"]
    assert out["code_summary"] in (d / "report.md").read_text()
    assert list(group_trials(trials)) == ["hrac", "rbrs"] and config_label(trials[0]) == "hrac"
    r = out["configurations"]["rbrs"]
    hit = r["frames_to_target"]
    assert [hit[s] for s in (0, 1, 3, 4)] == [1600, 2400, 800, 2400] and math.isnan(hit[2])
    assert r["median_frames_to_target"] == 2400  # 800, 1600, 2400, 2400, ∞
    assert r["reached"] == 4
    assert r["median_final"] == 5.7
    assert r["iqm_final"][0] == pytest.approx((5.5 + 5.7 + 5.8) / 3)  # n = 5: one run trimmed at each end
    assert 4.2 <= r["iqm_final"][1] <= r["iqm_final"][0] <= r["iqm_final"][2] <= 5.9
    assert r["iqm_frames_to_target"][0] == pytest.approx((1600 + 2400 + 2400) / 3)  # unreached = 2400
    assert r["fps_median"] == pytest.approx(100)
    h = out["configurations"]["hrac"]
    assert h["seeds"] == [0, 1, 2, 3] and h["trials"] == 5 and h["reached"] == 0
    assert math.isinf(h["median_frames_to_target"]) and h["median_final"] == pytest.approx(3.25)
    assert "| hrac | 4 of 5 (0–3) | ∞ | 0/4 |" in table
    saved = json.loads((d / "report.json").read_text())
    assert saved["configurations"]["hrac"]["median_frames_to_target"] == "inf"
    assert (d / "report.md").read_text().count("\n| ") == 3 and (d / "curves_eval_reward.png").is_file()


def test_sweep_cli_refuses_bad_input_in_one_line_before_ray_starts(tmp_path):
    cases = [
        (["sweep", "nosuchrecipe", "seed=0"], "nosuchrecipe"),
        (["sweep", "maze", "seed=0", "nosuchkey=1"], "nosuchkey"),
        (["sweep", "maze", "seed=0", "k=0"], "k"),
        (["sweep", "maze", "seed=0", "max_concurrent=0"], "max_concurrent must be ≥ 1"),
        (["sweep", "maze", "seed=0", "run_dir=x"], "set by the sweep"),
        (["sweep", "--resume", str(tmp_path)], "not a sweep directory"),
        (["sweep", "--resume", str(tmp_path), "algo=hrac"], "takes no overrides"),
        (["report", str(tmp_path)], "not a sweep directory"),
    ]
    for argv, message in cases:
        fresh = argv[0] == "sweep" and "--resume" not in argv
        assert_one_line_error(*run_cli([*argv, "--dir", str(tmp_path / "new")] if fresh else argv), message)
    assert not (tmp_path / "new").exists()


def test_a_trials_wandb_run_joins_its_sweeps_group(tmp_path):
    from hrlfd.run.logging import RunLogger

    logger = RunLogger(tmp_path / "run", "wandb", exp_name="a-s0", group="sweep-1", wandb_mode="offline")
    try:
        assert logger.backend.experiment.group == "sweep-1"
        assert logger.backend.experiment.name == "a-s0"
    finally:
        logger.close()
