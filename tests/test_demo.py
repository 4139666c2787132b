"""Demonstrations: file format round trip, validation errors, the shipped Maze demos, the authors' importer."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import maze_corridor_demo
from hypothesis import given, settings
from hypothesis import strategies as st

from hrlfd.data.demo import (
    ENV_VALIDATORS,
    DemoError,
    Demonstration,
    demo_return,
    draw_maze_demo,
    import_authors_maze,
    load_demo,
    save_demo,
    shipped_demos,
    summarize_demo,
    validate_demo,
)
from hrlfd.data.maze_demos import RETURN_BAND, make_maze_demo, target_cell
from hrlfd.envs.maze import ACTION_MOVES, MAZE_ENV_ID, MAZE_GOAL, MAZE_START, bfs_distances, wall_grid

DIST = bfs_distances()
WALL_CELLS = wall_grid().nonzero().tolist()


def small_demo(**changes) -> Demonstration:
    """A valid 4-step Maze demo along the bottom corridor."""
    return maze_corridor_demo(**changes)


def raw_file(path: Path, **changes) -> Path:
    """Write a demo file dict directly (bypassing save_demo's validation) with some entries changed."""
    d = small_demo()
    payload = {
        "format": "hrlfd-demo",
        "version": 1,
        "env_id": d.env_id,
        "subgoal_kind": d.subgoal_kind,
        "states": d.states,
        "subgoals": d.subgoals,
        "actions": d.actions,
        "metadata": d.metadata,
    }
    payload.update(changes)
    torch.save(payload, path)
    return path


def assert_one_line(err: pytest.ExceptionInfo, *fragments: str) -> None:
    msg = str(err.value)
    assert "\n" not in msg and msg.strip() == msg and msg
    for f in fragments:
        assert f in msg, f"{f!r} not in {msg!r}"


# ------------------------------------------------------------------------------------------------ round trip
def test_save_load_round_trip(tmp_path: Path) -> None:
    demo = small_demo()
    path = save_demo(demo, tmp_path / "sub" / "d.pt")
    assert path == tmp_path / "sub" / "d.pt"
    assert [p.name for p in path.parent.iterdir()] == ["d.pt"]  # no temp file left behind
    raw = torch.load(path, weights_only=True)
    assert set(raw) == {
        "format",
        "version",
        "env_id",
        "subgoal_kind",
        "states",
        "subgoals",
        "actions",
        "metadata",
    }
    assert raw["format"] == "hrlfd-demo" and raw["version"] == 1
    back = load_demo(path, env_id=MAZE_ENV_ID)
    assert torch.equal(back.states, demo.states) and back.states.dtype == torch.float32
    assert torch.equal(back.subgoals, demo.subgoals)
    assert torch.equal(back.actions, demo.actions) and back.actions.dtype == torch.int64
    assert (back.env_id, back.subgoal_kind, back.metadata) == (demo.env_id, demo.subgoal_kind, demo.metadata)
    assert len(back) == 4


def test_state_only_demo_round_trip(tmp_path: Path) -> None:
    demo = small_demo(actions=None)
    back = load_demo(save_demo(demo, tmp_path / "d.pt"))
    assert back.actions is None
    td = back.to_tensordict()
    assert "action" not in td and td.batch_size == torch.Size([4])


def test_save_overwrites_atomically_and_rejects_invalid(tmp_path: Path) -> None:
    path = save_demo(small_demo(), tmp_path / "d.pt")
    with pytest.raises(DemoError) as err:
        save_demo(small_demo(actions=torch.tensor([0, 1, 2, 9])), path)
    assert_one_line(err, str(path), "action 9 at step 3")
    assert torch.equal(load_demo(path).actions, small_demo().actions)  # old file untouched
    save_demo(small_demo(metadata={"quality": 2}), path)
    assert load_demo(path).metadata == {"quality": 2}
    assert len(list(tmp_path.iterdir())) == 1


def test_to_tensordict() -> None:
    demo = small_demo()
    td = demo.to_tensordict()
    assert td.batch_size == torch.Size([4])
    assert set(td.keys()) == {"observation", "subgoal", "action"}
    assert torch.equal(td["observation"], demo.states) and torch.equal(td["action"], demo.actions)


def test_relative_subgoals_and_registry_extension(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """A new env registers its validator; relative subgoals are made absolute as φ(s) + g; float actions."""
    seen = []
    monkeypatch.setitem(ENV_VALIDATORS, "test/Point-v0", lambda d, src: seen.append(src))
    demo = Demonstration(
        states=torch.tensor([[1.0, 2.0, 0.5], [3.0, 4.0, 0.5]]),
        subgoals=torch.tensor([[0.5, -1.0], [2.0, 0.0]]),
        actions=torch.zeros(2, 8),
        env_id="test/Point-v0",
        subgoal_kind="relative",
    )
    assert torch.equal(demo.absolute_subgoals(), torch.tensor([[1.5, 1.0], [5.0, 4.0]]))
    back = load_demo(save_demo(demo, tmp_path / "p.pt"))
    assert torch.equal(back.actions, demo.actions)
    assert seen == [str(tmp_path / "p.pt")] * 2  # once at save, once at load
    assert demo_return(back) is None
    assert "continuous actions (dim 8)" in summarize_demo(back)


# ------------------------------------------------------------------------------------------------ errors
BAD_FILES = {
    "wrong shape": (dict(states=torch.zeros(4)), "shape"),
    "wrong dtype": (dict(states=torch.zeros(4, 2, dtype=torch.float64)), "float32"),
    "int states": (dict(states=torch.zeros(4, 2, dtype=torch.int64)), "float32"),
    "NaN": (dict(subgoals=torch.tensor([[1.0, 1.0], [1.0, float("nan")], [1.0, 1.0], [1.0, 1.0]])), "NaN"),
    "inf": (dict(states=torch.tensor([[11.0, 1.0]] * 3 + [[float("inf"), 1.0]])), "inf"),
    "wall": (
        dict(states=torch.tensor([[11.0, 1.0], [10.0, 1.0], [10.0, 2.0], [0.0, 0.0]])),
        "(0, 0) at step 3",
    ),
    "outside": (dict(states=torch.tensor([[11.0, 1.0], [13.0, 2.0], [10.0, 2.0], [10.0, 3.0]])), "outside"),
    "negative": (dict(states=torch.tensor([[11.0, 1.0], [-1.0, 2.0], [10.0, 2.0], [10.0, 3.0]])), "outside"),
    "fractional": (
        dict(states=torch.tensor([[11.0, 1.0], [10.5, 1.0], [10.0, 2.0], [10.0, 3.0]])),
        "integer",
    ),
    "action range": (dict(actions=torch.tensor([0, 1, 4, 3])), "action 4 at step 2 is out of range"),
    "negative action": (dict(actions=torch.tensor([0, -1, 2, 3])), "out of range"),
    "float action": (dict(actions=torch.zeros(4, 2)), "actions must be int64"),
    "action dtype": (dict(actions=torch.tensor([0, 1, 2, 3], dtype=torch.int32)), "actions must be int64"),
    "length mismatch": (dict(subgoals=torch.zeros(3, 2)), "length mismatch"),
    "action length": (dict(actions=torch.tensor([0, 1, 2])), "length mismatch"),
    "empty": (
        dict(states=torch.zeros(0, 2), subgoals=torch.zeros(0, 2), actions=torch.zeros(0).long()),
        "empty",
    ),
    "subgoal dim": (dict(subgoals=torch.zeros(4, 3)), "subgoals must have 2 dims"),
    "state dim": (dict(states=torch.tensor([[11.0, 1.0, 0.0]] * 4)), "states must have 2 dims"),
    "unknown env": (dict(env_id="hrlfd/Nope-v0"), "unknown env_id 'hrlfd/Nope-v0' (known: "),
    "subgoal kind": (dict(subgoal_kind="egocentric"), "subgoal_kind"),
    "metadata": (dict(metadata={"quality": 1, 2: "x"}), "metadata key 2"),
    "rewards shape": (dict(rewards=torch.zeros(4, 1)), "rewards must be float32 of shape (T,)"),
    "rewards length": (
        dict(rewards=torch.zeros(3)),
        "length mismatch between states, subgoals, actions and rewards",
    ),
    "rewards int": (dict(rewards=torch.zeros(4, dtype=torch.int64)), "rewards must be float32 of shape (T,)"),
    "rewards NaN": (
        dict(rewards=torch.tensor([0.1, 0.0, float("nan"), 0.1])),
        "rewards contain NaN (first at step 2)",
    ),
    "rewards inf": (
        dict(rewards=torch.tensor([0.1, float("-inf"), 0.0, 0.1])),
        "rewards contain inf (first at step 1)",
    ),
    "rewards list": (dict(rewards=[0.1] * 4), "rewards must be a torch.Tensor or None, got list"),
    "not a demo": (dict(format="something-else"), "not an hrlfd demo"),
    "version": (dict(version=7), "version 7"),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_bad_file_raises_one_line(tmp_path: Path, case: str) -> None:
    changes, fragment = BAD_FILES[case]
    path = raw_file(tmp_path / "x.pt", **changes)
    with pytest.raises(DemoError) as err:
        load_demo(path)
    assert_one_line(err, f"demo '{path}'", fragment)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(DemoError) as err:
        load_demo(tmp_path / "nope.pt")
    assert_one_line(err, f"demo file '{tmp_path / 'nope.pt'}' not found", "maze_q4")
    with pytest.raises(DemoError) as err:
        load_demo("maze_q9")
    assert_one_line(err, "'maze_q9' not found")


@pytest.mark.parametrize("content", [b"hello, not a torch file\nsecond line\n", b""])
def test_not_a_torch_file(tmp_path: Path, content: bytes) -> None:
    path = tmp_path / "x.pt"
    path.write_bytes(content)
    with pytest.raises(DemoError) as err:
        load_demo(path)
    assert_one_line(err, f"demo '{path}'", "cannot be read")


def test_not_a_dict_and_missing_entries(tmp_path: Path) -> None:
    torch.save([1, 2, 3], tmp_path / "a.pt")
    with pytest.raises(DemoError) as err:
        load_demo(tmp_path / "a.pt")
    assert_one_line(err, "not an hrlfd demo")
    torch.save({"format": "hrlfd-demo", "version": 1, "states": torch.zeros(1, 2)}, tmp_path / "b.pt")
    with pytest.raises(DemoError) as err:
        load_demo(tmp_path / "b.pt")
    assert_one_line(err, "missing", "'subgoals'")


def test_pickled_code_is_refused(tmp_path: Path) -> None:
    """weights_only loading: an arbitrary pickled object is an unreadable demo, not executed code."""
    torch.save({"format": "hrlfd-demo", "obj": Path("x")}, tmp_path / "x.pt")
    with pytest.raises(DemoError) as err:
        load_demo(tmp_path / "x.pt")
    assert_one_line(err, "cannot be read")


def test_wrong_env_id(tmp_path: Path) -> None:
    path = raw_file(tmp_path / "x.pt")
    with pytest.raises(DemoError) as err:
        load_demo(path, env_id="hrlfd/AntMaze-v0")
    assert_one_line(err, f"demo '{path}' is for env 'hrlfd/Maze-v0', expected 'hrlfd/AntMaze-v0'")


def test_validate_demo_types() -> None:
    with pytest.raises(DemoError) as err:
        validate_demo(small_demo(states=np.zeros((4, 2), np.float32)), "mine")
    assert_one_line(err, "demo 'mine'", "torch.Tensor")
    with pytest.raises(DemoError) as err:
        validate_demo(small_demo(metadata={"x": np.float64(1.0)}))
    assert_one_line(err, "plain Python")
    validate_demo(small_demo())  # the valid demo passes


@settings(max_examples=40, deadline=None)
@given(step=st.integers(0, 3), wall=st.sampled_from(WALL_CELLS))
def test_any_wall_cell_at_any_step_is_caught(step: int, wall: list[int]) -> None:
    states = small_demo().states.clone()
    states[step] = torch.tensor(wall, dtype=torch.float32)
    with pytest.raises(DemoError, match=re.escape(f"state {tuple(wall)} at step {step} is inside a wall")):
        validate_demo(small_demo(states=states))


# ------------------------------------------------------------------------------------------------ shipped demos
SHIPPED = {"maze_q3": (3, False), "maze_q4": (4, False), "maze_q5": (5, True)}


def test_shipped_names() -> None:
    assert set(SHIPPED) <= set(shipped_demos())


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_shipped_demo_quality(name: str) -> None:
    quality, reaches = SHIPPED[name]
    demo = load_demo(name, env_id=MAZE_ENV_ID)
    lo, hi = RETURN_BAND[quality]
    ret = demo.metadata["return"]
    assert lo - 1e-6 <= ret <= hi + 1e-6
    assert demo.metadata["reached_goal"] is reaches and demo.metadata["quality"] == quality
    assert demo.metadata["steps"] == len(demo)
    # The return recomputed from the states agrees to one step (the state after the last action is not stored).
    assert abs(demo_return(demo) - ret) <= 0.1 + 1e-6
    assert tuple(demo.states[0].long().tolist()) == MAZE_START
    last = demo.states[-1].long()
    if reaches:
        assert ret == pytest.approx(5.8) and len(demo) < 200 and int(DIST[last[0], last[1]]) == 1
    else:
        assert len(demo) == 200 and ret < 5.0
    # Subgoals are re-chosen only every k = 10 steps and are free cells.
    changes = ((demo.subgoals[1:] != demo.subgoals[:-1]).any(-1).nonzero().squeeze(-1) + 1).tolist()
    assert changes and all(t % 10 == 0 for t in changes)
    g = demo.subgoals.long()
    assert not wall_grid()[g[:, 0], g[:, 1]].any()
    # Recorded actions are the planner's, before the env's 25 % replacement: most, not all, realise the move.
    moved = demo.states[:-1] + torch.tensor(ACTION_MOVES, dtype=torch.float32)[demo.actions[:-1]]
    blocked = wall_grid()[moved[:, 0].long(), moved[:, 1].long()]
    moved[blocked] = demo.states[:-1][blocked]
    agree = (moved == demo.states[1:]).all(-1).float().mean().item()
    assert 0.65 < agree < 0.97


def test_shipped_demos_are_what_the_generator_makes() -> None:
    for name, (quality, _) in SHIPPED.items():
        shipped, made = load_demo(name), make_maze_demo(quality)
        assert torch.equal(shipped.states, made.states), name
        assert torch.equal(shipped.subgoals, made.subgoals) and torch.equal(shipped.actions, made.actions)
        assert shipped.metadata == made.metadata


def test_make_maze_demo_deterministic_and_seeded() -> None:
    a, b = make_maze_demo(4, seed=3), make_maze_demo(4, seed=3)
    assert torch.equal(a.states, b.states) and a.metadata == b.metadata
    assert a.metadata["seed"] >= 3 and a.metadata["source"] == "planner"
    c = make_maze_demo(4, seed=a.metadata["seed"] + 1)
    assert not torch.equal(a.states, c.states)
    # At the target the planner stays by bumping into the wall next to it.
    assert target_cell(12) == (7, 9) and int(DIST[7, 9]) == 12
    assert target_cell(28) == (2, 6) and int(DIST[2, 6]) == 28
    assert target_cell(0) == MAZE_GOAL


def test_make_maze_demo_subgoal_interval() -> None:
    demo = make_maze_demo(5, k=5)
    assert demo.metadata["k"] == 5 and demo.metadata["reached_goal"]
    changes = ((demo.subgoals[1:] != demo.subgoals[:-1]).any(-1).nonzero().squeeze(-1) + 1).tolist()
    assert all(t % 5 == 0 for t in changes) and len(changes) > len(demo) // 10
    # The subgoal chosen at step 0 lies k = 5 planner steps ahead of the start.
    g0 = demo.subgoals[0].long()
    assert int(DIST[g0[0], g0[1]]) == 58 - 5


@pytest.mark.parametrize("quality", [0, 2, 6, "4"])
def test_make_maze_demo_bad_quality(quality) -> None:
    with pytest.raises(ValueError) as err:
        make_maze_demo(quality)
    assert_one_line(err, "quality must be one of [3, 4, 5]")


# ------------------------------------------------------------------------------------------------ authors' importer
def write_authors(tmp_path: Path, demo: Demonstration, **overrides: np.ndarray) -> tuple[Path, Path, Path]:
    arrays = {
        "state": demo.states.numpy().astype(np.int64),
        "action": demo.actions.numpy().astype(np.int64),
        "subgoal": demo.subgoals.numpy().astype(np.float32)[:, None, :],
    }
    arrays.update(overrides)
    paths = []
    for kind in ("state", "action", "subgoal"):
        p = tmp_path / f"Maze_{kind}_demo_x.npy"
        np.save(p, arrays[kind])
        paths.append(p)
    return tuple(paths)


@pytest.mark.parametrize("name", ["maze_q4", "maze_q5"])
def test_import_authors_maze(tmp_path: Path, name: str) -> None:
    ref = load_demo(name)
    demo = import_authors_maze(*write_authors(tmp_path, ref))
    assert torch.equal(demo.states, ref.states) and demo.states.dtype == torch.float32
    assert torch.equal(demo.actions, ref.actions) and torch.equal(demo.subgoals, ref.subgoals)
    assert demo.subgoal_kind == "absolute" and demo.env_id == MAZE_ENV_ID
    assert demo.metadata["source"] == "authors" and demo.metadata["steps"] == len(ref)
    assert demo.metadata["reached_goal"] is ref.metadata["reached_goal"]
    last = ref.states[-1].long()
    expected = 5.8 if ref.metadata["reached_goal"] else 0.1 * (58 - int(DIST[last[0], last[1]]))
    assert demo.metadata["return"] == pytest.approx(expected)
    back = load_demo(save_demo(demo, tmp_path / "imported.pt"))
    assert back.metadata == demo.metadata


def test_import_authors_truncated_episode_does_not_reach_goal(tmp_path: Path) -> None:
    """A short episode whose last state is not next to G did not terminate by reaching it."""
    demo = import_authors_maze(*write_authors(tmp_path, small_demo()))
    assert demo.metadata["reached_goal"] is False
    assert demo.metadata["return"] == pytest.approx(0.1 * (58 - int(DIST[10, 3])))


AUTHORS_BAD = {
    "state dtype": (dict(state=np.zeros((4, 2), np.float64)), "states file", "int"),
    "state shape": (dict(state=np.zeros((4, 3), np.int64)), "states file", "(T, 2)"),
    "action shape": (dict(action=np.zeros((4, 1), np.int64)), "actions file", "(T,)"),
    "action dtype": (dict(action=np.zeros(4, np.float32)), "actions file", "int"),
    "subgoal shape": (dict(subgoal=np.zeros((4, 2, 2), np.float32)), "subgoals file", "(T, 1, 2)"),
    "subgoal dtype": (dict(subgoal=np.zeros((4, 1, 2), np.int64)), "subgoals file", "float"),
    "length": (dict(action=np.zeros(3, np.int64)), "length mismatch", ""),
    "action range": (dict(action=np.array([0, 1, 5, 3])), "action 5 at step 2", ""),
    "wall": (
        dict(state=np.array([[11, 1], [10, 1], [9, 1], [10, 3]])),
        "(9, 1) at step 2 is inside a wall",
        "",
    ),
}


@pytest.mark.parametrize("case", sorted(AUTHORS_BAD))
def test_import_authors_bad(tmp_path: Path, case: str) -> None:
    overrides, *fragments = AUTHORS_BAD[case]
    with pytest.raises(DemoError) as err:
        import_authors_maze(*write_authors(tmp_path, small_demo(), **overrides))
    assert_one_line(err, *fragments)


def test_import_authors_missing_and_unreadable(tmp_path: Path) -> None:
    s, a, g = write_authors(tmp_path, small_demo())
    with pytest.raises(DemoError) as err:
        import_authors_maze(s, tmp_path / "none.npy", g)
    assert_one_line(err, "actions file", "not found")
    g.write_bytes(b"not numpy")
    with pytest.raises(DemoError) as err:
        import_authors_maze(s, a, g)
    assert_one_line(err, "subgoals file", "not a readable .npy")


# ------------------------------------------------------------------------------------------------ viewers
def test_summarize_mentions_return_and_goal() -> None:
    q3, q5 = summarize_demo(load_demo("maze_q3")), summarize_demo(load_demo("maze_q5"))
    assert f"return: {demo_return(load_demo('maze_q3')):.2f}" in q3 and "reaches goal: no" in q3
    assert "return: 5.80" in q5 and "reaches goal: yes" in q5
    assert "hrlfd/Maze-v0" in q3 and "200 steps" in q3 and "discrete actions" in q3
    assert "no actions" in summarize_demo(small_demo(actions=None))
    assert demo_return(small_demo()) == pytest.approx(0.1 * (58 - int(DIST[10, 3])))


def test_draw_maze_demo_writes_png(tmp_path: Path) -> None:
    path = draw_maze_demo(load_demo("maze_q4"), tmp_path / "pics" / "q4.png")
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5_000
    with pytest.raises(DemoError, match="draw_maze_demo needs"):
        draw_maze_demo(
            Demonstration(torch.zeros(1, 2), torch.zeros(1, 2), None, "test/Point-v0"), tmp_path / "x.png"
        )
