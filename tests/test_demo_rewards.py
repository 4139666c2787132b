"""Per-step env rewards r_t in demos: the file entry, its validation, the Maze's recomputation from the states, the
refusal where they cannot be recomputed, and the Maze makers recording them (extracted and Meta-World demos: in
test_extract.py and test_metaworld_agent.py)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
import torch
from conftest import assert_one_line_error, maze_corridor_demo, run_cli

from hrlfd.cli import main
from hrlfd.data.demo import (
    ENV_VALIDATORS,
    SHIPPED_DEMO_DIR,
    DemoError,
    Demonstration,
    demo_return,
    load_demo,
    maze_step_rewards,
    save_demo,
    summarize_demo,
    validate_demo,
)
from hrlfd.data.maze_demos import make_maze_demo
from hrlfd.envs.maze import MAZE_ENV_ID, MazeEnv

SHIPPED = {3: "maze_q3", 4: "maze_q4", 5: "maze_q5"}
REWARDS = torch.tensor([0.1, 0.1, 0.1, 0.1])
FILE_KEYS = {"format", "version", "env_id", "subgoal_kind", "states", "subgoals", "actions", "metadata"}


def small_demo(**changes) -> Demonstration:
    """A valid 4-step Maze demo along the bottom corridor (each step one cell nearer G), with its rewards."""
    return maze_corridor_demo(**{"rewards": REWARDS.clone(), **changes})


def one_line(err: pytest.ExceptionInfo, *fragments: str) -> str:
    msg = str(err.value)
    assert msg and "\n" not in msg
    for f in fragments:
        assert f in msg, f"{f!r} not in {msg!r}"
    return msg


@pytest.fixture(scope="module")
def made() -> dict[int, Demonstration]:
    return {q: make_maze_demo(q) for q in SHIPPED}


# ------------------------------------------------------------------------------------------------ file format
def test_round_trip_with_rewards(tmp_path: Path) -> None:
    demo = small_demo()
    path = save_demo(demo, tmp_path / "d.pt")
    raw = torch.load(path, weights_only=True)
    assert set(raw) == FILE_KEYS | {"rewards"} and raw["rewards"].dtype == torch.float32
    back = load_demo(path)
    assert torch.equal(back.rewards, REWARDS) and back.rewards.dtype == torch.float32
    assert back.env_rewards("ForgER") is back.rewards  # recorded rewards are returned as they are
    td = back.to_tensordict()
    assert torch.equal(td["next", "reward"], REWARDS[:, None])
    assert "rewards: recorded per step (sum 0.4000)" in summarize_demo(back)


def test_round_trip_without_rewards_is_todays_file(tmp_path: Path) -> None:
    path = save_demo(small_demo(rewards=None), tmp_path / "d.pt")
    assert set(torch.load(path, weights_only=True)) == FILE_KEYS
    back = load_demo(path)
    assert back.rewards is None and "next" not in back.to_tensordict().keys()


@pytest.mark.parametrize("name", sorted(SHIPPED.values()))
def test_shipped_demos_hold_no_rewards_and_load_unchanged(name: str) -> None:
    raw = torch.load(SHIPPED_DEMO_DIR / f"{name}.pt", weights_only=True)
    assert set(raw) == FILE_KEYS
    assert load_demo(name).rewards is None


# ------------------------------------------------------------------------------------------------ validation
BAD_REWARDS = {
    "2-d": (torch.zeros(4, 1), "rewards must be float32 of shape (T,), got torch.float32 of shape (4, 1)"),
    "0-d": (torch.tensor(0.4), "rewards must be float32 of shape (T,), got torch.float32 of shape ()"),
    "short": (torch.zeros(3), "length mismatch between states, subgoals, actions and rewards (states 4, "),
    "long": (torch.zeros(5), "rewards 5 steps"),
    "int": (torch.zeros(4, dtype=torch.int64), "rewards must be float32 of shape (T,), got torch.int64"),
    "bool": (torch.zeros(4, dtype=torch.bool), "got torch.bool"),
    "float64": (torch.zeros(4, dtype=torch.float64), "got torch.float64"),
    "NaN": (torch.tensor([0.1, 0.1, 0.1, float("nan")]), "rewards contain NaN (first at step 3)"),
    "inf": (torch.tensor([0.1, float("inf"), 0.1, 0.1]), "rewards contain inf (first at step 1)"),
    "-inf": (torch.tensor([float("-inf"), 0.1, 0.1, 0.1]), "rewards contain inf (first at step 0)"),
    "list": ([0.1, 0.1, 0.1, 0.1], "rewards must be a torch.Tensor or None, got list"),
}


@pytest.mark.parametrize("case", sorted(BAD_REWARDS))
def test_bad_rewards_are_one_line_errors(tmp_path: Path, case: str) -> None:
    rewards, fragment = BAD_REWARDS[case]
    with pytest.raises(DemoError) as err:
        validate_demo(small_demo(rewards=rewards), "mine")
    one_line(err, "demo 'mine': ", fragment)
    path = tmp_path / "bad.pt"
    with pytest.raises(DemoError) as err:
        save_demo(small_demo(rewards=rewards), path)
    one_line(err, f"demo '{path}': ", fragment)
    assert not path.exists()
    # the same entry in a file (written around save_demo's check): load_demo and the CLI refuse it in one line
    demo = small_demo(rewards=None)
    payload = {"format": "hrlfd-demo", "version": 1, "env_id": demo.env_id, "subgoal_kind": demo.subgoal_kind}
    payload.update(
        states=demo.states, subgoals=demo.subgoals, actions=demo.actions, metadata={}, rewards=rewards
    )
    torch.save(payload, path)
    with pytest.raises(DemoError) as err:
        load_demo(path)
    one_line(err, f"demo '{path}': ", fragment)
    assert_one_line_error(*run_cli(["demo", "show", str(path)]), fragment)
    run_dir = tmp_path / "run"
    argv = ["train", "maze", "algo=rbrs", f"demo={path}", f"run_dir={run_dir}", "logger=none"]
    assert_one_line_error(*run_cli(argv), fragment)
    assert not run_dir.exists()


# ------------------------------------------------------------------------------------------------ the Maze's rewards
def test_maze_step_rewards_are_the_envs() -> None:
    """On a real rollout (8 grids from random cells, random actions, resets included) the rewards computed from
    (s_t, s_{t+1}) are exactly the ones the env returned."""
    env = MazeEnv(8, random_start=True, seed=1)
    torch.manual_seed(0)
    td = env.rollout(300, break_when_any_done=False)
    got = maze_step_rewards(td["observation"], td["next", "observation"])
    assert got.shape == (8, 300) and got.dtype == torch.float32
    assert torch.equal(got, td["next", "reward"].squeeze(-1))
    torch.testing.assert_close(got.unique(), torch.tensor([-0.1, 0.0, 0.1]))  # farther, bump, closer
    assert td["next", "terminated"].any()  # entering G is among them
    assert not torch.equal(got, maze_step_rewards(td["next", "observation"], td["observation"]))


@pytest.mark.parametrize("quality", sorted(SHIPPED))
def test_made_maze_demos_record_the_envs_rewards(made: dict[int, Demonstration], quality: int) -> None:
    demo = made[quality]
    assert demo.rewards is not None and demo.rewards.shape == (len(demo),)
    assert float(demo.rewards.double().sum()) == pytest.approx(demo.metadata["return"], abs=1e-5)
    # recomputed from the states: exact except the last step of a time-out, whose next state is not stored
    recomputed = dataclasses.replace(demo, rewards=None).env_rewards("ForgER")
    if demo.metadata["reached_goal"]:
        assert torch.equal(recomputed, demo.rewards)
    else:
        assert torch.equal(recomputed[:-1], demo.rewards[:-1])
        assert abs(float(recomputed[-1] - demo.rewards[-1])) <= 0.1 + 1e-6


@pytest.mark.parametrize("quality", sorted(SHIPPED))
def test_shipped_demos_recompute_their_rewards(made: dict[int, Demonstration], quality: int) -> None:
    shipped = load_demo(SHIPPED[quality])
    rewards = shipped.env_rewards("ForgER")
    assert rewards.shape == (len(shipped),) and rewards.dtype == torch.float32
    assert float(rewards.double().sum()) == pytest.approx(demo_return(shipped), abs=1e-5)
    assert torch.equal(rewards[:-1], made[quality].rewards[:-1])  # the same episode as the maker's
    assert "rewards: not recorded; recomputed from the states (sum " in summarize_demo(shipped)


def test_cli_made_maze_demo_holds_its_rewards(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "q5.pt"
    assert main(["demo", "make", "maze", "quality=5", f"out={out}"]) == 0
    assert "rewards: recorded per step (sum 5.8000)" in capsys.readouterr().out
    demo = load_demo(out, env_id=MAZE_ENV_ID)
    assert float(demo.rewards.double().sum()) == pytest.approx(demo.metadata["return"], abs=1e-5)


# ------------------------------------------------------------------------------------------------ the refusal
def test_env_rewards_refuses_a_demo_without_them_where_the_env_does_not_allow(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setitem(ENV_VALIDATORS, "test/Point-v0", lambda d, src: None)
    demo = Demonstration(
        torch.zeros(3, 2),
        torch.zeros(3, 2),
        torch.zeros(3, 8),
        "test/Point-v0",
        "relative",
        {"source": "planner"},
    )
    validate_demo(demo)
    with pytest.raises(DemoError) as err:
        demo.env_rewards("ForgER")
    msg = one_line(
        err, "demo 'test/Point-v0 (planner)': ForgER needs the per-step env rewards", "hrlfd demo make"
    )
    assert msg.endswith("re-make it with hrlfd demo make / hrlfd demo extract")
    with pytest.raises(DemoError) as err:
        demo.env_rewards("ForgER", source="runs/x/demo.pt")
    one_line(err, "demo 'runs/x/demo.pt': ForgER needs")
    assert "rewards: not recorded (methods that need them" in summarize_demo(demo)
    with_rewards = dataclasses.replace(demo, rewards=torch.ones(3))
    validate_demo(with_rewards)
    assert torch.equal(with_rewards.env_rewards("ForgER"), torch.ones(3))
