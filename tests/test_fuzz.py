"""Property-based bad input: generated malformed demo files, authors' arrays and configs.

Every case must end in one line ``hrlfd: error: …`` and exit code 2 — never a traceback — and create no run
directory. Each generator builds inputs that are invalid by construction (one mutation of a valid input), so
every example is a real bad input; together they run well over 1,000 cases.
"""

import dataclasses
import tempfile
from pathlib import Path

import numpy as np
import torch
import yaml
from conftest import assert_one_line_error, run_cli
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import hrlfd.run.directory
from hrlfd.data.demo import _FILE_KEYS, load_demo
from hrlfd.envs.maze import MAZE_ENV_ID, MAZE_SHAPE, wall_grid
from hrlfd.recipes.hrl_discrete import Config

SETTINGS = dict(deadline=None, derandomize=True, database=None, suppress_health_check=[HealthCheck.too_slow])
GOOD = load_demo("maze_q4")
WALLS = wall_grid().nonzero().float()
T = len(GOOD)


def _payload() -> dict:
    return {
        "format": "hrlfd-demo",
        "version": 1,
        "env_id": GOOD.env_id,
        "subgoal_kind": GOOD.subgoal_kind,
        "states": GOOD.states.clone(),
        "subgoals": GOOD.subgoals.clone(),
        "actions": GOOD.actions.clone(),
        "metadata": dict(GOOD.metadata),
    }


bad_text = st.text(min_size=0, max_size=12)
step = st.integers(0, T - 1)


@st.composite
def bad_demo_payload(draw) -> object:
    """A torch-saved object that is not a valid Maze demo: exactly one thing is wrong."""
    kind = draw(
        st.sampled_from(
            [
                "not_a_dict",
                "missing_key",
                "format",
                "version",
                "env_id",
                "subgoal_kind",
                "dtype",
                "ndim",
                "width",
                "non_finite",
                "wall",
                "outside",
                "fractional",
                "action_range",
                "action_dtype",
                "length",
                "empty",
                "metadata",
                "rewards",
            ]
        )
    )
    p = _payload()
    field = draw(st.sampled_from(["states", "subgoals"]))
    if kind == "not_a_dict":
        return draw(st.one_of(st.integers(), st.text(), st.lists(st.integers(), max_size=4), st.none()))
    if kind == "missing_key":
        del p[draw(st.sampled_from(_FILE_KEYS))]
    elif kind == "format":
        p["format"] = draw(bad_text.filter(lambda s: s != "hrlfd-demo"))
    elif kind == "version":
        p["version"] = draw(st.integers().filter(lambda v: v != 1))
    elif kind == "env_id":
        p["env_id"] = draw(st.one_of(bad_text.filter(lambda s: s != MAZE_ENV_ID), st.integers()))
    elif kind == "subgoal_kind":
        p["subgoal_kind"] = draw(bad_text.filter(lambda s: s not in ("absolute", "relative")))
    elif kind == "dtype":
        p[field] = p[field].to(
            draw(st.sampled_from([torch.float64, torch.float16, torch.int64, torch.int32]))
        )
    elif kind == "ndim":
        p[field] = p[field].reshape(-1) if draw(st.booleans()) else p[field][:, :, None]
    elif kind == "width":
        w = draw(st.sampled_from([1, 3, 4]))
        p[field] = torch.zeros(T, w)
    elif kind == "non_finite":
        p[field][draw(step), draw(st.integers(0, 1))] = draw(st.sampled_from([np.nan, np.inf, -np.inf]))
    elif kind == "wall":
        p["states"][draw(step)] = WALLS[draw(st.integers(0, len(WALLS) - 1))]
    elif kind == "outside":
        r = draw(st.one_of(st.integers(-50, -1), st.integers(MAZE_SHAPE[0], 60)))
        p["states"][draw(step)] = torch.tensor([float(r), 1.0])
    elif kind == "fractional":
        p["states"][draw(step), draw(st.integers(0, 1))] += draw(st.floats(0.01, 0.99))
    elif kind == "action_range":
        p["actions"][draw(step)] = draw(st.one_of(st.integers(-100, -1), st.integers(4, 100)))
    elif kind == "action_dtype":
        p["actions"] = p["actions"].to(draw(st.sampled_from([torch.float32, torch.int32, torch.uint8])))
    elif kind == "length":
        key = draw(st.sampled_from(["states", "subgoals", "actions"]))
        p[key] = p[key][: draw(st.integers(0, T - 1))]
    elif kind == "empty":
        p.update(states=p["states"][:0], subgoals=p["subgoals"][:0], actions=p["actions"][:0])
    elif kind == "metadata":
        p["metadata"] = draw(st.one_of(st.lists(st.integers(), max_size=3), st.integers(), st.text()))
    elif kind == "rewards":
        p["rewards"] = draw(bad_rewards())
    return p


@st.composite
def bad_rewards(draw) -> object:
    """A ``rewards`` entry that is not (T,) float32 finite: wrong shape or length, dtype, a non-finite value, or
    not a tensor."""
    kind = draw(st.sampled_from(["shape", "length", "dtype", "non_finite", "not_a_tensor"]))
    if kind == "shape":
        return torch.zeros(draw(st.sampled_from([(), (T, 1), (1, T), (T, 2)])))
    if kind == "length":
        return torch.zeros(draw(st.integers(0, 2 * T).filter(lambda n: n != T)))
    if kind == "dtype":
        dtype = draw(st.sampled_from([torch.float64, torch.float16, torch.int64, torch.int32, torch.bool]))
        return torch.zeros(T, dtype=dtype)
    if kind == "non_finite":
        r = torch.zeros(T)
        r[draw(step)] = draw(st.sampled_from([np.nan, np.inf, -np.inf]))
        return r
    return draw(st.one_of(st.just([0.0] * T), st.text(max_size=4), st.integers(), st.floats()))


def test_fuzz_malformed_demo_files(monkeypatch):
    def no_training(*_a, **_k):
        raise AssertionError("a generated demo was accepted and reached training")

    monkeypatch.setattr(hrlfd.run.directory, "create_run_dir", no_training)  # the first step of a fresh run
    seen = {"n": 0, "rewards": 0}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)

        @settings(max_examples=450, **SETTINGS)
        @given(payload=bad_demo_payload(), garbage=st.binary(max_size=64), raw=st.booleans())
        def case(payload, garbage, raw):
            seen["n"] += 1
            seen["rewards"] += isinstance(payload, dict) and "rewards" in payload
            path = tmp / f"demo{seen['n']}.pt"
            if raw and seen["n"] % 5 == 0:
                path.write_bytes(garbage)
            else:
                torch.save(payload, path)
            run_dir = tmp / f"run{seen['n']}"
            argv = ["train", "maze", f"demo={path}", f"run_dir={run_dir}", "logger=none"]
            if seen["n"] % 3 == 0:
                argv = ["demo", "show", str(path)]
            assert_one_line_error(*run_cli(argv))
            assert not run_dir.exists()

        case()
    assert seen["n"] >= 450 and seen["rewards"] >= 10  # malformed rewards entries among them


@st.composite
def bad_authors_arrays(draw) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    s = GOOD.states.numpy().astype(np.int64)
    a = GOOD.actions.numpy().astype(np.int64)
    g = GOOD.subgoals.numpy().astype(np.float32)[:, None, :]
    kind = draw(st.sampled_from(["s_shape", "a_shape", "g_shape", "s_dtype", "a_range", "length", "g_nan"]))
    if kind == "s_shape":
        s = np.zeros((T, draw(st.sampled_from([1, 3]))), np.int64)
    elif kind == "a_shape":
        a = np.zeros((T, draw(st.integers(1, 3))), np.int64)
    elif kind == "g_shape":
        g = np.zeros((T, draw(st.sampled_from([1, 3]))), np.float32)
    elif kind == "s_dtype":
        s = s.astype(draw(st.sampled_from([np.float32, np.float64]))) + 0.5
    elif kind == "a_range":
        a = a.copy()
        a[draw(st.integers(0, T - 1))] = draw(st.one_of(st.integers(-9, -1), st.integers(4, 99)))
    elif kind == "length":
        a = a[: draw(st.integers(0, T - 1))]
    elif kind == "g_nan":
        g = g.copy()
        g[draw(st.integers(0, T - 1)), 0, draw(st.integers(0, 1))] = np.nan
    return s, a, g


def test_fuzz_malformed_authors_arrays():
    seen = {"n": 0}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)

        @settings(max_examples=150, **SETTINGS)
        @given(arrays=bad_authors_arrays())
        def case(arrays):
            seen["n"] += 1
            names = []
            for name, arr in zip("sag", arrays):
                np.save(tmp / f"{name}.npy", arr)
                names.append(str(tmp / f"{name}.npy"))
            argv = ["demo", "import", "maze", "--states", names[0], "--actions", names[1]]
            argv += ["--subgoals", names[2], "--out", str(tmp / "out.pt")]
            assert_one_line_error(*run_cli(argv))
            assert not (tmp / "out.pt").exists()

        case()
    assert seen["n"] >= 150


FIELDS = {f.name: f for f in dataclasses.fields(Config)}
INT_FIELDS = sorted(n for n, f in FIELDS.items() if f.type in (int, "int"))
YAML_WORDS = {"true", "false", "yes", "no", "on", "off", "null", "none", "nan", "inf", "y", "n", "~"}
word = st.from_regex(r"\A[a-zA-Z]{1,10}\Z").filter(lambda s: s.lower() not in YAML_WORDS)
SHIPPED = ("maze_q3", "maze_q4", "maze_q5")


def _not_a_shipped_name(text: str) -> bool:
    """What YAML makes of ``text`` is not a shipped demo name (``'maze_q4'``, ``maze_q4 `` would be valid)."""
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError:
        return True
    return not (isinstance(value, str) and value.strip() in SHIPPED)


bad_device = st.one_of(
    word.filter(lambda s: s not in ("auto", "cpu", "cuda")), st.from_regex(r"\Acuda:[a-z]{1,4}\Z")
)
negative = st.floats(max_value=-1e-3, allow_nan=False, allow_infinity=False)


@st.composite
def bad_overrides(draw) -> list[str]:
    """``key=value`` lists with exactly one impossible entry (the rest valid)."""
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
                "enum",
                "count",
                "device",
                "demo",
                "warmup",
                "margins",
                "checkpoint",
            ]
        )
    )
    if kind == "unknown_key":
        key = draw(
            st.from_regex(r"\A[a-z][a-z_]{0,15}\Z").filter(lambda s: s not in FIELDS and s != "resume")
        )
        bad = f"{key}={draw(st.integers())}"
    elif kind == "not_kv":
        bad = draw(st.from_regex(r"\A[a-z0-9_.\-]{1,12}\Z").filter(lambda t: t != "--"))  # "--" ends options
    elif kind == "int_word":
        bad = f"{draw(st.sampled_from(INT_FIELDS))}={draw(word)}"
    elif kind == "frames":
        bad = f"frames={draw(st.integers(max_value=0))}"
    elif kind == "k":
        bad = f"k={draw(st.integers(max_value=0))}"
    elif kind == "coef":
        name = draw(st.sampled_from(["eta_adjacency", "eta_reachability", "shaping", "m", "man_noise"]))
        bad = f"{name}={draw(negative)}"
    elif kind == "positive":
        name = draw(
            st.sampled_from(["epsilon", "sim_sigma_s", "sim_sigma_g", "man_lr_actor", "ctrl_lr", "adj_lr"])
        )
        bad = f"{name}={draw(st.one_of(negative, st.just(0.0)))}"
    elif kind == "at_least_one":
        name = draw(st.sampled_from(["num_envs", "rollout_len", "man_batch", "eval_every", "eval_episodes"]))
        bad = f"{name}={draw(st.integers(max_value=0))}"
    elif kind == "unit":
        name = draw(st.sampled_from(["man_gamma", "ctrl_gamma", "man_tau", "ctrl_gae_lambda"]))
        bad = f"{name}={draw(st.one_of(negative, st.floats(1.0001, 1e6)))}"
    elif kind == "enum":
        name = draw(st.sampled_from(["algo", "logger", *maze_choices()]))
        allowed = {"hrl0", "hrac", "rbrs", "wandb", "csv", "none"}.union(*maze_choices().values())
        bad = f"{name}={draw(word.filter(lambda s: s not in allowed))}"
    elif kind == "count":
        name = draw(st.sampled_from(["reach_window", "ctrl_nstep", "eval_every_episodes"]))
        bad = f"{name}={draw(st.integers(max_value=-1))}"
    elif kind == "device":
        bad = f"device={draw(bad_device)}"
    elif kind == "demo":
        bad = f"demo={draw(st.text(max_size=20).filter(_not_a_shipped_name))} algo=rbrs"
    elif kind == "warmup":
        buf = draw(st.integers(1, 1000))
        bad = f"man_buffer={buf} warmup_transitions={draw(st.integers(buf + 1, 10**6))}"
    elif kind == "margins":
        pos = draw(st.floats(0.1, 10))
        bad = f"adj_margin_pos={pos} adj_margin_neg={draw(st.floats(0, pos * 0.99))}"
    else:
        bad = f"checkpoint_every={draw(st.integers(max_value=-1))}"
    return bad.split(" ")


def maze_choices() -> dict[str, tuple[str, ...]]:
    """The Maze recipe's string-valued switches and their allowed values (the ``choices`` of its knobs)."""
    fields = dataclasses.fields(Config)
    return {f.name: f.metadata["choices"] for f in fields if f.metadata.get("choices") and f.name != "algo"}


def test_fuzz_impossible_configs(monkeypatch):
    import hrlfd.recipes.hrl_discrete as maze

    def no_training(*_a, **_k):
        raise AssertionError("a generated config was valid and reached training")

    monkeypatch.setattr(maze.HRLDiscreteRecipe, "__init__", no_training)
    seen = {"n": 0}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)

        @settings(max_examples=500, **SETTINGS)
        @given(bad=bad_overrides(), algo=st.sampled_from(["hrl0", "hrac", "rbrs", "hrl_rs"]))
        def case(bad, algo):
            seen["n"] += 1
            run_dir = tmp / f"run{seen['n']}"
            argv = ["train", "maze", f"algo={algo}", "logger=none", f"run_dir={run_dir}", *bad]
            assert_one_line_error(*run_cli(argv))
            assert not run_dir.exists()

        case()
    assert seen["n"] >= 500
