"""A² (Yang et al. 2022) on the continuous recipes: waypoints that follow the object and end at the env's goal,
the prefix relabelling against a per-row loop, the subtask attempts, and a drawer-open run that resumes exactly
and evaluates on the task's goal alone."""

import pytest
import torch
from conftest import TINY_ANT, TINY_METAWORLD, assert_one_line_error, run_cli, stopped_and_resumed
from tensordict import TensorDict
from torchrl.envs import TransformedEnv

import hrlfd.recipes.hrl_continuous as continuous
from hrlfd.agents.a2_continuous import (
    continuous_schedule,
    continuous_waypoints,
    relabelled_prefixes,
    subtask_attempts,
)
from hrlfd.cli import main
from hrlfd.data.buffers import LOW_LEVEL_KEYS
from hrlfd.data.demo import save_demo
from hrlfd.envs.maze import MazeEnv
from hrlfd.evaluate import load_run_agent
from hrlfd.registry import build_config
from hrlfd.transforms.waypoints import WaypointSchedule


# ---------------------------------------------------------------------------------------------- the schedule
def test_an_anchored_schedule_places_the_waypoints_at_each_episodes_anchor_and_keeps_it_through_partial_resets():
    torch.manual_seed(0)
    base = MazeEnv((3,), max_steps=3, random_start=True, seed=0)
    offsets = torch.tensor([[0.0, 1.0], [1.0, 0.0]])
    env = TransformedEnv(
        base,
        WaypointSchedule(offsets, radius=0.0, norm="inf", demo_fraction=1.0, relative=True, anchor=(0, 2)),
    )
    td = env.reset()
    start = td["observation"].clone()
    assert len({tuple(s) for s in start.tolist()}) > 1  # random starts: the anchors differ
    assert torch.equal(td["waypoint_anchor"], start)
    assert torch.equal(td["subgoal"], offsets[0].expand(3, 2))  # (w_0 + anchor) − φ(s) at the start
    base.random_action_prob = 0.0
    td["done"][1] = True  # a partial reset of env 1 only
    td["_reset"] = td["done"].clone()
    again = env.reset(td)
    assert torch.equal(again["waypoint_anchor"][[0, 2]], start[[0, 2]])
    assert torch.equal(again["waypoint_anchor"][1], again["observation"][1])
    out = env.step(again.exclude("_reset").set("action", torch.zeros(3, dtype=torch.int64)))
    assert torch.equal(out["next", "waypoint_anchor"], again["waypoint_anchor"])  # carried through steps


def test_the_env_goal_is_the_last_waypoint_and_the_goal_from_the_first_step_when_not_sequenced(drawer_demo):
    cfg = build_config("drawer_open", [*TINY_METAWORLD, "algo=a2", f"demo={drawer_demo}"])
    from hrlfd.data.demo import load_demo

    cfg.task.register_validators()
    demo = load_demo(drawer_demo, env_id=cfg.task.env_id)
    waypoints = continuous_waypoints(demo, cfg.task, cfg.k, cfg.waypoint_radius)
    assert torch.allclose(
        waypoints[0] + demo.states[0, 4:7], demo.absolute_subgoals()[0]
    )  # relative to the object
    gaps = (waypoints[1:] - waypoints[:-1]).norm(dim=-1)
    assert (gaps > cfg.waypoint_radius).all()  # consecutive waypoints closer than ρ merged

    def reset(fraction: float) -> TensorDict:
        cfg.a2_demo_fraction = fraction
        env = continuous.make_env(cfg, 2, 7, schedule=lambda: continuous_schedule(cfg, waypoints))
        return env.reset()

    seq = reset(1.0)
    hand, obj, goal = seq["observation"][:, :3], seq["observation"][:, 4:7], seq["observation"][:, 36:39]
    assert (seq["waypoint"] == 0).all()
    torch.testing.assert_close(seq["subgoal"], waypoints[0] + obj - hand)
    plain = reset(0.0)
    assert (plain["waypoint"] == len(waypoints)).all()  # the env's goal, index M
    torch.testing.assert_close(plain["subgoal"], goal - hand)
    evaluation = continuous.make_env(cfg, 2, 7, evaluate=True).reset()
    assert (evaluation["waypoint"] == 0).all() and not evaluation["sequenced"].any()
    torch.testing.assert_close(evaluation["subgoal"], evaluation["observation"][:, 36:39] - hand)


# ---------------------------------------------------------------------------------------------- relabelling
def _batch(n: int = 3, t: int = 12, seed: int = 0) -> TensorDict:
    """A random [n, t] batch with goal switches and episode ends, consistent with a relative schedule."""
    gen = torch.Generator().manual_seed(seed)
    obs = torch.randn(n, t + 1, 4, generator=gen)
    index = torch.zeros(n, t + 1, 1, dtype=torch.int64)
    done = torch.rand(n, t, 1, generator=gen) < 0.15
    for i in range(n):
        for j in range(t):
            switch = torch.rand(1, generator=gen).item() < 0.3
            index[i, j + 1] = 0 if done[i, j] else index[i, j] + int(switch)
    goals = torch.randn(8, 2, generator=gen)
    g_abs = goals[index.squeeze(-1)]
    return TensorDict(
        {
            "observation": obs[:, :-1],
            "subgoal": g_abs[:, :-1] - obs[:, :-1, :2],
            "waypoint": index[:, :-1],
            "action": torch.randn(n, t, 3, generator=gen),
            ("next", "observation"): obs[:, 1:],
            ("next", "subgoal"): g_abs[:, 1:] - obs[:, 1:, :2],
            ("next", "waypoint"): index[:, 1:],
            ("next", "intrinsic_reward"): torch.zeros(n, t, 1),
            ("next", "done"): done,
            ("next", "terminated"): torch.zeros(n, t, 1, dtype=torch.bool),
            ("next", "replan"): done | (index[:, 1:] != index[:, :-1]),
        },
        [n, t],
    )


def test_prefix_relabelling_matches_a_per_row_loop():
    batch, scale, radius = _batch(), 0.5, 0.3
    got = relabelled_prefixes(batch, scale, radius)
    want = []
    n, t = batch.shape
    for i in range(n):
        for j in range(t):
            for tau in range(j, t):  # the first switch at or after j, inside j's episode
                if batch["next", "waypoint"][i, tau] != batch["waypoint"][i, tau]:
                    w = batch["next", "observation"][i, tau, :2] + batch["next", "subgoal"][i, tau]
                    want.append((i, j, w))
                    break
                if batch["next", "done"][i, tau]:
                    break
    assert len(want) == got.numel() > 0
    assert set(got.keys(True, True)) == set(LOW_LEVEL_KEYS)
    for row, (i, j, w) in zip(got.unbind(0), want):
        s, s2 = batch["observation"][i, j, :2], batch["next", "observation"][i, j, :2]
        torch.testing.assert_close(row["subgoal"], w - s)
        torch.testing.assert_close(row["next", "subgoal"], w - s2)
        torch.testing.assert_close(row["next", "intrinsic_reward"], -scale * (w - s2).norm().reshape(1))
        assert row["next", "replan"].item() == (
            bool(batch["next", "done"][i, j]) or (w - s2).norm() <= radius
        )
        assert torch.equal(row["action"], batch["action"][i, j])


def test_subtask_attempts_read_the_distance_to_the_waypoint_where_a_subtask_ends():
    batch = _batch()
    index, miss = subtask_attempts(batch)
    end = batch["next", "replan"].squeeze(-1)
    assert torch.equal(index, batch["waypoint"][end].squeeze(-1))
    w = batch["observation"][..., :2] + batch["subgoal"]
    torch.testing.assert_close(miss, (w - batch["next", "observation"][..., :2])[end].norm(dim=-1))


# ---------------------------------------------------------------------------------------------- the recipe
@pytest.mark.parametrize("algo", ["a2", "uof"])
def test_a2_and_uof_are_refused_on_ant_gather_in_one_line(algo):
    code, err = run_cli(["train", "ant_gather", f"algo={algo}", "demo=x.pt"])
    assert_one_line_error(
        code, err, f"algo={algo}'s demo waypoints end at the task's goal; ant_gather has none"
    )


def test_a_drawer_open_a2_run_relabels_resumes_exactly_and_evaluates(
    tmp_path, drawer_demo, capsys, monkeypatch
):
    argv = ["train", "drawer_open", "algo=a2", f"demo={drawer_demo}", *TINY_METAWORLD, "waypoint_radius=0.05"]
    ref, resumed, run_dir = stopped_and_resumed(
        monkeypatch, continuous.HRLContinuousRecipe, argv, tmp_path, 100
    )
    assert resumed == ref
    assert float(ref[-1]["ll_buffer"]) > float(
        ref[-1]["frames"]
    )  # relabelled prefixes stored beside the steps
    assert float(ref[-1]["hl_buffer"]) == 0  # no manager
    _, agent = load_run_agent(continuous, run_dir)
    assert agent.eval_policy is agent.controller and len(agent.policy) == 2  # controller, then exploration
    capsys.readouterr()
    assert main(["eval", str(run_dir), "--episodes", "2"]) == 0
    assert "eval_success:" in capsys.readouterr().out


def test_ant_maze_a2_pursues_each_episodes_goal_in_training_and_g_at_evaluation(tmp_path):
    from hrlfd.data.ant_demos import demo_from_trajectory, register_ant_validators
    from hrlfd.envs.ant_maze import ANT_MAZE_ENV_ID, ANT_MAZE_EVAL_GOAL

    states = torch.stack([torch.cat([torch.tensor([0.4 * i, 0.0]), torch.zeros(28)]) for i in range(30)])
    demo = demo_from_trajectory(states, torch.zeros(29, 8), ANT_MAZE_ENV_ID, k=10)
    register_ant_validators()
    cfg = build_config("ant_maze", [*TINY_ANT, "algo=a2", f"demo={save_demo(demo, tmp_path / 'demo.pt')}"])
    waypoints = continuous_waypoints(demo, cfg.task, cfg.k, cfg.waypoint_radius)
    assert torch.allclose(waypoints[0], demo.absolute_subgoals()[0])  # absolute: the maze does not move
    cfg.a2_demo_fraction = 0.0
    td = continuous.make_env(cfg, 3, 0, schedule=lambda: continuous_schedule(cfg, waypoints)).reset()
    torch.testing.assert_close(td["subgoal"], td["desired_goal"][:, :2] - td["observation"][:, :2])
    assert len({tuple(g) for g in td["desired_goal"].tolist()}) > 1  # training draws a goal per episode
    assert (td["waypoint"] == len(waypoints)).all()
    ev = continuous.make_env(cfg, 2, 0, evaluate=True).reset()
    goal = torch.tensor(ANT_MAZE_EVAL_GOAL, dtype=torch.float32).expand(2, 2)
    torch.testing.assert_close(ev["subgoal"], goal - ev["observation"][:, :2])
