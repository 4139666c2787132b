"""The pure statistics and config-set handling of ``benchmarks/maze_compare.py`` (no training run)."""

from __future__ import annotations

import importlib.util
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest
import rliable.library  # noqa: F401  (the benchmark's intervals; in the `test` extra)
from scipy.stats import trim_mean

ROOT = Path(__file__).resolve().parents[1]


def _load():
    spec = importlib.util.spec_from_file_location("maze_compare", ROOT / "benchmarks" / "maze_compare.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


mc = _load()
stats = importlib.import_module("hrlfd.sweep.stats")


def rows(*pairs: tuple[float, float]) -> list[dict[str, float]]:
    """Rows of (frames, eval_reward)."""
    return [{"frames": f, "eval_reward": r} for f, r in pairs]


# ------------------------------------------------------------------------------------------------- statistics
def test_median_inf_counts_unreached_as_infinite():
    assert stats.median_inf([100, 200, math.nan, math.nan, math.nan]) == math.inf
    assert stats.median_inf([100, 200, 300, math.nan]) == 250  # (200 + 300) / 2, the NaN above both
    assert stats.median_inf([300, 100, 200]) == 200
    assert stats.median_inf([100, math.nan]) == math.inf  # (100 + ∞) / 2
    assert math.isnan(stats.median_inf([]))


def test_frames_to_threshold_first_evaluation_at_or_above():
    r = rows((1000, 1.0), (2000, 5.49), (3000, 5.5), (4000, 2.0), (5000, 5.8))
    assert mc.frames_to_threshold(r) == 3000  # ≥ 5.5 counts; the later dip does not undo it
    assert mc.frames_to_threshold(r, threshold=5.6) == 5000
    assert math.isnan(mc.frames_to_threshold(rows((1000, 5.0), (2000, 5.49))))
    # strings (as csv.DictReader gives them) and empty cells
    assert (
        mc.frames_to_threshold([{"frames": "10", "eval_reward": ""}, {"frames": "20", "eval_reward": "5.7"}])
        == 20
    )


def test_stability_share_of_later_evaluations():
    r = rows((100, 0.0), (200, 5.6), (300, 5.2), (400, 4.9), (500, 5.0), (600, 3.0), (700, 5.5))
    # after the hit at 200: 5.2, 4.9, 5.0, 3.0, 5.5 → 3 of 5 are ≥ 5.0
    assert mc.stability(r, until=10_000) == pytest.approx(3 / 5)
    # up to 500 frames: 5.2, 4.9, 5.0 → 2 of 3
    assert mc.stability(r, until=500) == pytest.approx(2 / 3)
    assert math.isnan(mc.stability(rows((100, 1.0), (200, 5.4))))  # never reached
    assert math.isnan(mc.stability(rows((100, 1.0), (200, 5.9))))  # reached at the last evaluation
    assert math.isnan(mc.stability(r, until=200))  # nothing after the hit within `until`


def test_iqm_interval_is_rliable_trimmed_mean_with_interval_inside_the_data():
    x = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 100.0, 3.5, 2.5])
    iqm, lo, hi = stats.iqm_interval(x, reps=500, seed=0)
    assert iqm == pytest.approx(trim_mean(x, 0.25))
    assert iqm != pytest.approx(x.mean())  # the outlier is trimmed away
    assert lo <= iqm <= hi
    assert lo < hi
    assert x.min() <= lo and hi <= x.max()
    np.random.seed(
        123
    )  # the global generator (which rliable draws from) is seeded for the call, then restored
    state = np.random.get_state()[1].copy()
    assert stats.iqm_interval(x, reps=500, seed=0) == (iqm, lo, hi)  # fixed seed: reproducible
    assert np.array_equal(np.random.get_state()[1], state)
    assert stats.iqm_interval(x, reps=500, seed=1)[1:] != (lo, hi)  # the seed matters
    assert all(math.isnan(v) for v in stats.iqm_interval([math.nan], reps=10))


def test_summarize_config_caps_unreached_at_budget():
    runs = {
        0: rows((1000, 1.0), (2000, 5.6), (3000, 5.7)),
        1: rows((1000, 1.0), (2000, 2.0), (3000, 6.0)),
        2: rows((1000, 1.0), (2000, 2.0), (4000, 3.0)),  # never reached: counts as 4000 in the IQM
    }
    for seed, r in runs.items():
        for i, row in enumerate(r):
            row["wall_s"] = 10.0 * (i + 1)
            row["eval_success_steps"] = 40.0 + seed if i == len(r) - 1 else math.nan
    s = mc.summarize_config(runs, reps=200, seed=0, stable_until=10_000)
    assert s["reached"] == 2
    assert s["median_frames_to_threshold"] == 3000
    assert s["iqm_frames_to_threshold"][0] == pytest.approx(trim_mean([2000, 3000, 4000], 0.25))
    assert s["iqm_final_reward"][0] == pytest.approx(trim_mean([5.7, 6.0, 3.0], 0.25))
    assert s["stability_worst"] == 1.0 and s["stability_seeds"] == 1  # seed 1 has nothing after its hit
    assert s["final_success_steps_mean"] == pytest.approx(41.0)
    assert s["fps_median"] == pytest.approx(100.0)  # 3000 / 30, 3000 / 30, 4000 / 30 → median 100
    assert json.loads(json.dumps(mc._json_num({"x": math.inf, "y": math.nan}))) == {"x": "inf", "y": None}


def test_seed_helpers():
    assert mc.seeds_label([4, 0, 1, 2, 3]) == "0–4"
    assert mc.seeds_label([0, 2, 3, 4, 7]) == "0, 2–4, 7"
    assert mc.parse_seeds(["5-14"]) == list(range(5, 15))
    assert mc.parse_seeds(["0", "1", "1", "3"]) == [0, 1, 3]


# ------------------------------------------------------------------------------------------ configuration sets
def test_load_config_set(tmp_path):
    path = tmp_path / "set.yaml"
    path.write_text("hrac: [algo=hrac, demo=null]\nrbrs today: [algo=rbrs, demo=maze_q4, m=5]\n")
    configs = mc.load_config_set(path)
    assert configs == {"hrac": ["algo=hrac", "demo=null"], "rbrs today": ["algo=rbrs", "demo=maze_q4", "m=5"]}
    assert list(configs) == ["hrac", "rbrs today"]  # the file's order
    assert mc.demo_quality(configs["rbrs today"]) == 4
    assert mc.demo_quality(configs["hrac"]) is None
    assert mc.run_dir_for(tmp_path, "rbrs today", 3) == tmp_path / "runs" / "rbrs_today-s3"
    assert mc.select_configs(configs, ["rbrs today"]) == {"rbrs today": configs["rbrs today"]}
    with pytest.raises(ValueError, match="unknown configuration"):
        mc.select_configs(configs, ["nope"])


def test_shipped_readings_set_loads():
    configs = mc.load_config_set(ROOT / "benchmarks" / "configs" / "maze_readings.yaml")
    today = configs["rbrs_today"]
    assert len(configs) == 13
    for name, overrides in configs.items():
        if name.startswith(("reach_", "goal_", "sim_", "gae_", "nstep_", "m_")):
            changed = set(overrides) - set(today)
            assert 1 <= len(changed) <= 2, (
                name,
                changed,
            )  # rbrs_today with one key (two for reach_bfs) changed


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("hrac: algo=hrac\n", "'hrac' must be a list of key=value strings"),
        ("hrac: {algo: hrac}\n", "'hrac' must be a list"),
        ("hrac: [algo]\n", "'algo' is not a key=value string"),
        ("hrac: [seed=3]\n", "'seed' is set by the script"),
        ("hrac: [m=1, m=2]\n", "'m' is given twice"),
        ("- algo=hrac\n", "expected a non-empty mapping"),
        ("", "expected a non-empty mapping"),
        ("a b: [m=1]\na_b: [m=2]\n", "share the run directory name"),
    ],
)
def test_load_config_set_rejects_bad_files(tmp_path, text, match):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ValueError, match=match):
        mc.load_config_set(path)


def test_extra_overrides_are_checked():
    assert mc.check_overrides(None, ["hidden=32", " eval_every=800"]) == ["hidden=32", "eval_every=800"]
    with pytest.raises(ValueError, match="extra overrides: 'seed' is set by the script"):
        mc.check_overrides(None, ["hidden=32", "seed=1"])


def test_generated_config_set_matches_the_old_mode():
    configs = mc.generated_config_set(["hrac", "rbrs"], [3, 4])
    assert configs == {
        "hrac": ["algo=hrac", "demo=null"],
        "rbrs q3": ["algo=rbrs", "demo=maze_q3"],
        "rbrs q4": ["algo=rbrs", "demo=maze_q4"],
    }


def test_summary_only_tables_finished_runs_and_names_their_code(tmp_path, capsys):
    configs = tmp_path / "set.yaml"
    configs.write_text("a: [algo=hrac]\n")
    out = tmp_path / "out"
    for seed, (commit, values) in enumerate([("c" * 40, (1.0, 5.6)), ("d" * 40, (1.0, 2.0))]):
        d = mc.run_dir_for(out, "a", seed)
        d.mkdir(parents=True)
        lines = ["frames,wall_s,eval_reward", *(f"{f},{f / 100},{r}" for f, r in zip((800, 1600), values))]
        (d / "metrics.csv").write_text("\n".join(lines) + "\n")
        (d / "curve.png").write_bytes(b"")
        (d / "run.json").write_text(json.dumps({"lives": [{"git_commit": commit, "git_dirty": False}]}))
    mc.main(
        ["--configs", str(configs), "--seeds", "0-1", "--summary-only", "--frames", "1600", "--out", str(out)]
    )
    table = (out / "table.md").read_text()
    assert "the runs are on 2 versions, compare with care: cccccccccc (1 run), dddddddddd (1 run)" in table
    summary = json.loads((out / "summary.json").read_text())
    assert summary["code"] == {"cccccccccc": ["a-s0"], "dddddddddd": ["a-s1"]}
    assert summary["configs"]["a"]["reached"] == 1


def test_a_trial_that_did_not_finish_fails_the_command_after_the_table_is_written(tmp_path, monkeypatch):
    configs = tmp_path / "set.yaml"
    configs.write_text("a: [algo=hrac]\n")
    out = tmp_path / "out"
    d = mc.run_dir_for(out, "a", 0)
    d.mkdir(parents=True)
    (d / "metrics.csv").write_text("frames,wall_s,eval_reward\n800,8.0,1.0\n")
    asked = []
    monkeypatch.setattr(mc, "run_configs", lambda out, configs, seeds, *rest: asked.append(seeds) or ["a-s0"])
    with pytest.raises(SystemExit, match=r"1 trial\(s\) errored or did not finish: a-s0$"):
        mc.main(["--configs", str(configs), "--seeds", "0", "--frames", "1600", "--out", str(out)])
    assert asked == [[0]]
    assert "Unfinished (no curve.png): a-s0." in (out / "table.md").read_text()


def test_a_sweep_directory_in_use_is_one_line_before_ray_starts(tmp_path, monkeypatch):
    """Two maze_compare commands on one --out started in the same second would share a sweep directory."""
    configs = tmp_path / "set.yaml"
    configs.write_text("a: [algo=hrac]\n")
    out = tmp_path / "out"
    busy = out / "sweeps" / "20261225-095813"
    busy.mkdir(parents=True)
    (busy / "sweep.json").write_text("{}")
    monkeypatch.setattr(mc.time, "strftime", lambda fmt: "20261225-095813")
    with pytest.raises(SystemExit, match=r"^maze_compare: sweep directory '.*20261225-095813' is not empty"):
        mc.main(["--configs", str(configs), "--seeds", "0", "--frames", "1600", "--out", str(out)])


def test_the_table_from_csv_files_reads_seeds_from_the_names_and_refuses_an_empty_glob(tmp_path, capsys):
    spec = importlib.util.spec_from_file_location(
        "maze_table_from_csv", ROOT / "benchmarks" / "maze_table_from_csv.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    for seed, values in ((3, (1.0, 5.6, 5.7)), (7, (1.0, 2.0, 3.0))):
        lines = [
            "frames,wall_s,eval_reward",
            *(f"{f},{f / 100},{r}" for f, r in zip((800, 1600, 2400), values)),
        ]
        (tmp_path / f"a-s{seed}.csv").write_text("\n".join(lines) + "\n")
    table = module.main(["--group", f"a={tmp_path}/a-s*.csv", "--reps", "100"])
    assert "Seeds used: 3, 7;" in table
    assert "| a | 2 (3, 7) | ∞ (not reached) | 1/2 |" in table  # 1600 and never: the median is ∞
    (tmp_path / "b-s3.csv").write_text((tmp_path / "a-s3.csv").read_text())
    paired = module.main(
        ["--group", f"a={tmp_path}/a-s*.csv", "--group", f"b={tmp_path}/b-s*.csv", "--common-seeds"]
    )
    assert "| a | 1 (3) | 1.6k | 1/1 |" in paired and "| b | 1 (3) | 1.6k | 1/1 |" in paired
    with pytest.raises(SystemExit, match="no file matches"):
        module.main(["--group", f"b={tmp_path}/none-*.csv"])
