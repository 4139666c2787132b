"""The Ant Maze planner demos: a BFS route through the U-maze, detours for lower quality, a valid demo file."""

import numpy as np
import pytest
import torch

from hrlfd.cli import main
from hrlfd.data.ant_demos import register_ant_validators
from hrlfd.data.ant_maze_planner import WALL_MARGIN, cell_route, make_ant_maze_demo
from hrlfd.data.demo import DemoError, load_demo
from hrlfd.envs.ant_maze import ANT_MAZE_ENV_ID, ANT_MAZE_EVAL_GOAL, AntMazeEnv
from hrlfd.envs.ant_model import maze_walls
from hrlfd.modules.similarity import SimilarityPotential


@pytest.fixture(scope="module")
def demos():
    return {q: make_ant_maze_demo(q, seed=0) for q in (3, 4, 5)}


def test_route_is_the_u_through_the_free_cells():
    assert cell_route().tolist() == [[0, 0], [8, 0], [16, 0], [16, 8], [16, 16], [8, 16], [0, 16]]


def test_quality_orders_speed_and_success(demos):
    q3, q4, q5 = demos[3], demos[4], demos[5]
    assert q5.metadata["reached_goal"] and q4.metadata["reached_goal"] and not q3.metadata["reached_goal"]
    assert q5.metadata["first_success_step"] < q4.metadata["first_success_step"]
    assert len(q5) < len(q4) < len(q3) == 500  # q3 back-tracks and times out
    assert q5.metadata["return"] > q4.metadata["return"] > q3.metadata["return"]
    g = torch.tensor(ANT_MAZE_EVAL_GOAL)
    assert torch.linalg.norm(q5.states[-1, :2] - g) < 0.5  # the clean route ends at G


def test_states_stay_in_free_space_and_subgoals_are_what_segments_reached(demos):
    walls = maze_walls()
    for q, demo in demos.items():
        xy = demo.states[:, :2].numpy()
        assert np.allclose(xy[0], 0.0), q  # the ant's start
        assert not any(w.contains_xy(p, WALL_MARGIN) for w in walls for p in xy), q
        # hindsight subgoals: within a segment φ(s_t) + g_t is the same point, the segment's end
        target = demo.states[:, :2] + demo.subgoals
        seg = torch.arange(len(demo)) // 10
        for j in seg.unique()[:-1]:
            rows = target[seg == j]
            torch.testing.assert_close(rows, rows[:1].expand_as(rows))
            torch.testing.assert_close(rows[0], demo.states[(j + 1) * 10, :2])
    env = AntMazeEnv()
    pose = torch.from_numpy(env.init_qpos[7:15]).float()
    env.close()
    assert torch.equal(demos[5].states[3, 7:15], pose)  # joints in the standing pose
    assert torch.allclose(demos[5].states[1:, 29] - demos[5].states[:-1, 29], torch.tensor(0.001))


def test_potential_on_a_demo_without_actions(demos):
    demo = demos[4]
    assert demo.actions is None
    phi = SimilarityPotential(demo.states, demo.subgoals, None, sigma_s=1.0, sigma_g=2.0)
    own = phi(demo.states, demo.subgoals, torch.zeros(len(demo), 8))
    torch.testing.assert_close(own, torch.ones(len(demo)), atol=1e-4, rtol=0)  # cdist rounding
    far = demo.states.clone()
    far[:, :2] += 30.0
    assert phi(far, demo.subgoals, torch.zeros(len(demo), 8)).max() < 1e-6


def test_kinematic_demos_hold_no_rewards(demos):
    """The planner demos are not simulated: no env rewards, and a method that needs them refuses in one line."""
    demo = demos[5]
    assert demo.rewards is None
    with pytest.raises(DemoError) as err:
        demo.env_rewards("ForgER")
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith(
        f"demo '{ANT_MAZE_ENV_ID} (planner)': ForgER needs the per-step"
    )


def test_cli_makes_and_rejects(tmp_path, capsys):
    out = tmp_path / "ant_q4.pt"
    assert main(["demo", "make", "ant_maze", "quality=4", "seed=1", f"out={out}"]) == 0
    assert capsys.readouterr().out.strip().splitlines()[-1] == f"demo: {out}"
    register_ant_validators()
    demo = load_demo(out, env_id=ANT_MAZE_ENV_ID)
    assert demo.metadata["source"] == "planner" and demo.metadata["quality"] == 4
    assert main(["demo", "make", "ant_maze", "quality=7"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "quality must be one of [3, 4, 5]" in err[0]


# ---------------------------------------------------------------------------------------------- Ant Gather
def test_gather_tour_collects_its_apples_and_no_bomb():
    from hrlfd.data.ant_gather_planner import BOMB_CLEARANCE, QUALITY_APPLES, make_ant_gather_demo
    from hrlfd.envs.ant_gather import AntGatherEnv

    env = AntGatherEnv()
    env.reset(seed=0)
    apples_xy = env.objects_xy[env.objects_is_apple]
    bombs_xy = env.objects_xy[~env.objects_is_apple]
    lengths = []
    for q, n in QUALITY_APPLES.items():
        demo = make_ant_gather_demo(q, seed=0)
        m = demo.metadata
        assert (m["apples"], m["bombs"], m["return"]) == (n, 0, float(n))
        xy = demo.states[:, :2].numpy()
        assert np.allclose(xy[0], 0.0) and np.abs(xy).max() <= 10.5
        near_bomb = np.linalg.norm(xy[:, None] - bombs_xy[None], axis=-1).min()
        assert near_bomb > 1.0, near_bomb  # never inside a bomb's catch radius
        assert BOMB_CLEARANCE > 1.0
        visited = (np.linalg.norm(xy[:, None] - apples_xy[None], axis=-1) < 1.0).any(0).sum()
        assert visited >= n - 1  # the last catch happens on the step after the last recorded state
        lengths.append(len(demo))
    assert lengths == sorted(lengths)  # more apples, longer tour
    env.close()


def test_gather_demo_sensors_are_the_envs():
    """At demo states, the env's own sensors (ant placed there, caught objects removed) read what the demo holds."""
    from hrlfd.data.ant_gather_planner import make_ant_gather_demo
    from hrlfd.envs.ant_gather import AntGatherEnv

    demo = make_ant_gather_demo(4, seed=2)
    env = AntGatherEnv()
    env.reset(seed=2)
    xy_obj = env.objects_xy.copy()
    alive = np.ones(len(xy_obj), dtype=bool)
    s = demo.states.double().numpy()
    for t in range(len(demo)):
        if t > 0:
            alive &= np.sum((xy_obj - s[t, :2]) ** 2, axis=1) >= 1.0
        if t % 7:
            continue
        env.objects_alive = alive.copy()
        env.set_state(s[t, :15], s[t, 15:29])
        apples, bombs = env.sensor_readings()
        # float32 states move a heading that is exactly axis-aligned across a bin edge: compare the readings of
        # each kind as multisets (the intensities carry the distances and which objects are alive)
        for got, want in ((apples, s[t, 29:39]), (bombs, s[t, 39:49])):
            np.testing.assert_allclose(np.sort(got), np.sort(want), atol=1e-5)
    assert (s[:, 29:49] > 0).any()  # the check sees objects
    env.close()
    register_ant_validators()
    assert main(["demo", "make", "ant_gather", "quality=9"]) == 2
