"""Property-based bad input beyond the Maze config: the continuous recipes' configs (Ant Maze, Ant Gather,
door-open, drawer-open) and broken run directories given to ``train --resume``, ``eval``, ``plot`` and
``demo extract``.

Every case must end in one line ``hrlfd: error: …`` and exit code 2, never a traceback. A generated input that
is accepted must fail the test at once: creating a run directory (the first step of training) raises here.
"""

import dataclasses
import tempfile
from pathlib import Path

import pytest
import yaml
from conftest import assert_one_line_error, run_cli
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import hrlfd.recipes.hrl_continuous
import hrlfd.run.directory
from hrlfd.cli import RECIPES, recipe_module

SETTINGS = dict(deadline=None, derandomize=True, database=None, suppress_health_check=[HealthCheck.too_slow])
CONTINUOUS = ("ant_maze", "ant_gather", "door_open", "drawer_open")
YAML_WORDS = {"true", "false", "yes", "no", "on", "off", "null", "none", "nan", "inf", "y", "n", "~"}
word = st.from_regex(r"\A[a-zA-Z]{1,10}\Z").filter(lambda s: s.lower() not in YAML_WORDS)
negative = st.floats(max_value=-1e-3, allow_nan=False, allow_infinity=False)


@pytest.fixture
def no_training(monkeypatch):
    def refuse(*_a, **_k):
        raise AssertionError("a generated input was accepted and reached training")

    monkeypatch.setattr(hrlfd.run.directory, "create_run_dir", refuse)
    monkeypatch.setattr(hrlfd.recipes.hrl_continuous.HRLContinuousRecipe, "train", refuse)


def _fields(recipe: str) -> dict[str, dataclasses.Field]:
    return {f.name: f for f in dataclasses.fields(recipe_module(recipe).Config)}


def _int_fields(recipe: str) -> list[str]:
    return sorted(n for n, f in _fields(recipe).items() if f.type in (int, "int", "int | None"))


@st.composite
def bad_continuous_overrides(draw) -> tuple[str, list[str]]:
    """A continuous recipe and ``key=value`` overrides with exactly one impossible entry."""
    recipe = draw(st.sampled_from(CONTINUOUS))
    fields = _fields(recipe)
    kind = draw(
        st.sampled_from(
            [
                "unknown_key",
                "not_kv",
                "int_word",
                "frames",
                "k",
                "coef",
                "positive",
                "at_least_one",
                "unit",
                "precision",
                "device",
                "logger",
                "algo",
                "demo_missing",
                "margins",
                "max_pairs",
            ]
        )
    )
    if kind == "unknown_key":
        key = draw(
            st.from_regex(r"\A[a-z][a-z_]{0,15}\Z").filter(lambda s: s not in fields and s != "resume")
        )
        bad = [f"{key}={draw(st.integers())}"]
    elif kind == "not_kv":
        bad = [draw(st.from_regex(r"\A[a-z0-9_.\-]{1,12}\Z").filter(lambda t: t != "--"))]
    elif kind == "int_word":
        bad = [f"{draw(st.sampled_from(_int_fields(recipe)))}={draw(word)}"]
    elif kind == "frames":
        bad = [f"frames={draw(st.integers(max_value=0))}"]
    elif kind == "k":
        bad = [f"k={draw(st.integers(max_value=0))}"]
    elif kind == "coef":
        name = draw(
            st.sampled_from(
                [
                    "eta_adjacency",
                    "eta_reachability",
                    "shaping",
                    "m",
                    "man_noise",
                    "ctrl_noise",
                    "man_rew_scale",
                ]
            )
        )
        bad = [f"{name}={draw(negative)}"]
    elif kind == "positive":
        name = draw(
            st.sampled_from(
                ["epsilon", "subgoal_scale", "sim_sigma_s", "sim_sigma_a", "ctrl_lr_actor", "adj_lr"]
            )
        )
        bad = [f"{name}={draw(st.one_of(negative, st.just(0.0)))}"]
    elif kind == "at_least_one":
        name = draw(st.sampled_from(["num_envs", "rollout_len", "man_batch", "ctrl_buffer", "eval_episodes"]))
        bad = [f"{name}={draw(st.integers(max_value=0))}"]
    elif kind == "unit":
        name = draw(st.sampled_from(["man_gamma", "ctrl_gamma", "man_tau", "ctrl_tau"]))
        bad = [f"{name}={draw(st.one_of(negative, st.floats(1.0001, 1e6)))}"]
    elif kind == "precision":
        bad = [f"correction_precision={draw(word.filter(lambda s: s not in ('float32', 'bfloat16')))}"]
    elif kind == "device":
        bad = [f"device={draw(word.filter(lambda s: s not in ('auto', 'cpu', 'cuda')))}"]
    elif kind == "logger":
        bad = [f"logger={draw(word.filter(lambda s: s not in ('wandb', 'csv', 'none')))}"]
    elif kind == "algo":
        bad = [f"algo={draw(word.filter(lambda s: s not in ('hrl0', 'hrac', 'hrl_rs', 'rbrs')))}"]
    elif kind == "demo_missing":
        bad = [f"algo={draw(st.sampled_from(['rbrs', 'hrl_rs']))}", "demo=null"]
    elif kind == "margins":
        pos = draw(st.floats(0.1, 10))
        bad = [f"adj_margin_pos={pos}", f"adj_margin_neg={draw(st.floats(0, pos * 0.99))}"]
    else:
        bad = [f"adj_max_pairs={draw(st.integers(max_value=0))}"]
    return recipe, bad


def test_fuzz_impossible_continuous_configs(no_training):
    seen = {"n": 0}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)

        @settings(max_examples=300, **SETTINGS)
        @given(case=bad_continuous_overrides(), algo=st.sampled_from(["hrl0", "hrac"]))
        def case(case, algo):
            recipe, bad = case
            seen["n"] += 1
            run_dir = tmp / f"run{seen['n']}"
            argv = ["train", recipe, f"algo={algo}", "logger=none", f"run_dir={run_dir}", *bad]
            assert_one_line_error(*run_cli(argv))
            assert not run_dir.exists()

        case()
    assert seen["n"] >= 300


# ---------------------------------------------------------------------------------------------- run directories
GOOD_CONFIG = {"recipe": "maze", "algo": "hrac", "seed": 0, "frames": 1000, "demo": None}


@st.composite
def broken_run_dir(draw) -> tuple[str, object]:
    """What a path given as a run directory holds, exactly one thing wrong with it."""
    kind = draw(
        st.sampled_from(
            [
                "missing",
                "a_file",
                "empty",
                "config_bytes",
                "config_not_a_mapping",
                "config_unknown_recipe",
                "config_bad_value",
                "config_unknown_key",
                "no_checkpoint",
                "state_garbage",
            ]
        )
    )
    if kind == "config_bytes":
        return kind, draw(st.binary(min_size=1, max_size=64))
    if kind == "config_not_a_mapping":
        return kind, draw(st.one_of(st.lists(st.integers(), max_size=3), st.integers(), word))
    if kind == "config_unknown_recipe":
        return kind, {**GOOD_CONFIG, "recipe": draw(word.filter(lambda s: s not in RECIPES))}
    if kind == "config_bad_value":
        key, value = draw(
            st.sampled_from(
                [("frames", "many"), ("k", 0), ("algo", "nope"), ("device", "tpu"), ("man_gamma", 2.0)]
            )
        )
        return kind, {**GOOD_CONFIG, key: value}
    if kind == "config_unknown_key":
        return kind, {**GOOD_CONFIG, draw(st.from_regex(r"\Azz[a-z]{1,8}\Z")): 1}
    if kind == "state_garbage":
        return kind, draw(st.binary(min_size=0, max_size=64))
    return kind, None


def _write(root: Path, kind: str, payload: object) -> Path:
    run_dir = root / "run"
    if kind == "missing":
        return run_dir
    if kind == "a_file":
        run_dir.write_text("not a directory")
        return run_dir
    run_dir.mkdir()
    if kind == "empty":
        return run_dir
    config = run_dir / "config.yaml"
    if kind == "config_bytes":
        config.write_bytes(payload)
    elif kind.startswith("config_"):
        config.write_text(yaml.safe_dump(payload))
    else:
        config.write_text(yaml.safe_dump(GOOD_CONFIG))
        (run_dir / "metrics.csv").write_text("frames,eval_reward\n")
        if kind == "state_garbage":
            (run_dir / "checkpoint").mkdir()
            (run_dir / "checkpoint" / "state.pt").write_bytes(payload)
    return run_dir


COMMANDS = {
    "resume": lambda d: ["train", "--resume", str(d)],
    "eval": lambda d: ["eval", str(d), "--episodes", "2"],
    "extract": lambda d: ["demo", "extract", str(d), "episodes=2", f"out={d.parent / 'x.pt'}"],
}


def test_fuzz_broken_run_dirs(no_training):
    seen = {"n": 0}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)

        @settings(max_examples=200, **SETTINGS)
        @given(case=broken_run_dir(), command=st.sampled_from(sorted(COMMANDS)))
        def case(case, command):
            kind, payload = case
            if kind == "no_checkpoint" and command == "resume":
                kind = "state_garbage"  # a run killed before its first checkpoint restarts: valid input
                payload = b""
            seen["n"] += 1
            root = tmp / str(seen["n"])
            root.mkdir()
            run_dir = _write(root, kind, payload)
            assert_one_line_error(*run_cli(COMMANDS[command](run_dir)))
            assert not (root / "x.pt").exists()

        case()
    assert seen["n"] >= 200


@st.composite
def broken_metrics(draw) -> tuple[str, object]:
    kind = draw(st.sampled_from(["missing", "a_file", "no_metrics", "bytes", "no_frames", "empty"]))
    if kind == "bytes":
        return kind, draw(st.binary(min_size=1, max_size=64))
    if kind == "no_frames":
        return kind, "eval_reward\n1.0\n"
    return kind, None


def test_fuzz_broken_plot_inputs():
    seen = {"n": 0}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)

        @settings(max_examples=80, **SETTINGS)
        @given(case=broken_metrics())
        def case(case):
            kind, payload = case
            seen["n"] += 1
            root = tmp / str(seen["n"])
            root.mkdir()
            run_dir = root / "run"
            if kind == "a_file":
                run_dir.write_text("x")
            elif kind != "missing":
                run_dir.mkdir()
                (run_dir / "config.yaml").write_text(yaml.safe_dump(GOOD_CONFIG))
                metrics = run_dir / "metrics.csv"
                if kind == "bytes":
                    metrics.write_bytes(payload)
                elif kind == "no_frames":
                    metrics.write_text(payload)
                elif kind == "empty":
                    metrics.write_text("")
            assert_one_line_error(*run_cli(["plot", str(run_dir), "--out", str(root / "plots")]))

        case()
    assert seen["n"] >= 80
