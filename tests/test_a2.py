"""A² (Yang et al. 2022) on the Maze: the demo's waypoints, the schedule that sequences the goal and cuts the
controller's segments where a subtask ends, the success-driven exploration rule, and runs that learn and resume."""

import csv

import pytest
import torch
from conftest import maze_corridor_demo, stop_run_at
from tensordict import TensorDict

import hrlfd.recipes.hrl_discrete as maze
from hrlfd.agents.a2 import maze_schedule, maze_waypoints, subtask_attempts
from hrlfd.cli import main
from hrlfd.data.demo import load_demo
from hrlfd.data.waypoints import demo_waypoints
from hrlfd.envs.maze import MAZE_GOAL
from hrlfd.evaluate import first_episode_mask, load_run_agent, rollout_episodes
from hrlfd.modules.exploration import AdaptiveExploration
from hrlfd.registry import build_config


def test_waypoints_take_every_kth_subgoal_drop_repeats_and_end_at_the_goal():
    g = torch.tensor([[1.0, 1.0], [9.0, 9.0], [1.0, 1.0], [1.0, 1.0], [2.0, 1.0], [5.0, 5.0], [4.0, 4.0]])
    got = demo_waypoints(g, 2, final_goal=torch.tensor([4.0, 4.0]))  # rows 0, 2, 4, 6 = 1,1 1,1 2,1 4,4
    assert got.tolist() == [[1.0, 1.0], [2.0, 1.0], [4.0, 4.0]]
    assert demo_waypoints(g, 1, tolerance=1.0).tolist() == [[1.0, 1.0], [9.0, 9.0], [1.0, 1.0], [5.0, 5.0]]
    with pytest.raises(ValueError, match="k ≥ 1"):
        demo_waypoints(g, 0)
    cells = maze_waypoints(load_demo("maze_q4"), 10)
    assert cells[-1].tolist() == list(MAZE_GOAL) and (cells[1:] != cells[:-1]).any(-1).all()


def _corridor_env(demo_fraction: float, waypoints) -> object:
    cfg = build_config("maze", ["algo=a2", "demo=maze_q4", f"a2_demo_fraction={demo_fraction}"])
    env = maze.make_env(cfg, 1, 0, schedule=lambda: maze_schedule(cfg, waypoints))
    env.base_env.random_action_prob = 0.0  # the moves as given
    return env


def test_the_schedule_moves_to_the_next_waypoint_on_reaching_it_and_cuts_the_segment_there():
    # the corridor demo's moves from S = (11, 1): up to (10, 1), then right to (10, 2) and (10, 3)
    demo = maze_corridor_demo()
    waypoints = torch.tensor([[10.0, 1.0], [10.0, 3.0], [*MAZE_GOAL]])
    env = _corridor_env(1.0, waypoints)
    td = env.reset()
    assert td["observation"][0].tolist() == demo.states[0].tolist()
    assert td["waypoint"].item() == 0 and td["subgoal"][0].tolist() == [10.0, 1.0] and td["sequenced"].item()
    index, subgoal, replan, reward = [], [], [], []
    for a in demo.actions[:4].tolist():
        td = env.step(td.set("action", torch.tensor([a])))
        nxt = td["next"]
        index.append(nxt["waypoint"].item())
        subgoal.append(nxt["subgoal"][0].tolist())
        replan.append(nxt["replan"].item())
        reward.append(nxt["intrinsic_reward"].item())
        td = nxt
    assert index == [1, 1, 2, 2]
    assert subgoal == [[10.0, 3.0], [10.0, 3.0], [*MAZE_GOAL], [*MAZE_GOAL]]
    assert replan == [True, False, True, False]  # where a subtask ended
    assert reward == [1.0, 0.0, 1.0, 0.0]  # earned on the step that reached the waypoint in force
    plain = _corridor_env(0.0, waypoints).reset()  # not sequenced: the goal from the first step
    assert plain["waypoint"].item() == 2 and plain["subgoal"][0].tolist() == list(MAZE_GOAL)


def test_a_share_eta_of_the_episodes_is_sequenced():
    torch.manual_seed(0)
    env = _corridor_env(0.75, torch.tensor([[10.0, 1.0], [*MAZE_GOAL]]))
    shares = [env.reset()["sequenced"].item() for _ in range(400)]
    assert sum(shares) / 400 == pytest.approx(0.75, abs=0.06)


def test_success_rates_move_by_tau_towards_each_batch_share_and_only_where_tried():
    explore = AdaptiveExploration(3, eps_max=0.2, tau=0.5, n_actions=4)
    explore.update(torch.tensor([0, 0, 0, 0, 2]), torch.tensor([True, True, True, False, False]))
    assert explore.success.tolist() == pytest.approx([0.375, 0.0, 0.0])
    explore.update(torch.tensor([0]), torch.tensor([True]))
    assert explore.success.tolist() == pytest.approx([0.6875, 0.0, 0.0])
    assert explore.epsilon(torch.tensor([0, 1])).tolist() == pytest.approx([0.2 * 0.3125, 0.2])
    assert "success" in dict(explore.named_buffers())


def test_the_exploration_rule_acts_on_eps_and_sigma():
    torch.manual_seed(0)
    n = 4000
    td = TensorDict(
        {"waypoint": torch.zeros(n, 1, dtype=torch.int64), "action": torch.zeros(n, dtype=torch.int64)}, [n]
    )
    never = AdaptiveExploration(1, eps_max=1.0, n_actions=4)
    never.success.fill_(1.0)
    assert (never(td.clone())["action"] == 0).all()
    always = AdaptiveExploration(1, eps_max=1.0, n_actions=4)
    counts = torch.bincount(always(td.clone())["action"], minlength=4)
    assert (counts - n / 4).abs().max() < 0.05 * n  # uniform over the 4 moves
    cont = AdaptiveExploration(1, eps_max=0.0, sigma_max=0.1, action_limit=2.0)
    out = cont(
        TensorDict({"waypoint": torch.zeros(n, 1, dtype=torch.int64), "action": torch.zeros(n, 3)}, [n])
    )
    assert out["action"].std().item() == pytest.approx(0.2, rel=0.1)  # σ_max(1 − 0) · limit


def test_subtask_attempts_are_read_where_segments_end():
    batch = TensorDict(
        {
            "waypoint": torch.tensor([[0], [0], [1], [1]]),
            ("next", "replan"): torch.tensor([[False], [True], [False], [True]]),
            ("next", "intrinsic_reward"): torch.tensor([[0.0], [1.0], [0.0], [0.0]]),
        },
        [4],
    )
    index, reached = subtask_attempts(batch)
    assert index.tolist() == [0, 1] and reached.tolist() == [True, False]


# ---------------------------------------------------------------------------------------------- runs
RUN = ["train", "maze", "algo=a2", "demo=maze_q4", "eval_episodes=4", "num_envs=4", "rollout_len=50"]
RUN += ["ctrl_layout=batch", "hidden=64", "progress=false"]


def _waypoints_passed(run_dir) -> tuple[float, float]:
    """Waypoints passed per sequenced episode, the run's controller against uniform random moves (same envs)."""
    cfg, agent = load_run_agent(maze, run_dir)
    waypoints = maze_waypoints(load_demo("maze_q4"), cfg.k)
    env = maze.make_env(cfg, 50, 123, schedule=lambda: maze_schedule(cfg, waypoints))
    env.transform[0].demo_fraction = 1.0
    out = []
    for policy in (agent.eval_policy, lambda td: td.set("action", torch.randint(0, 4, td.batch_size))):
        torch.manual_seed(0)
        td = rollout_episodes(env, policy, cfg.max_steps)
        out.append(
            (td["next", "waypoint"].squeeze(-1) * first_episode_mask(td)).amax(-1).float().mean().item()
        )
    return out[0], out[1]


def test_a_short_a2_run_passes_more_demo_waypoints_than_a_random_policy(tmp_path):
    run_dir = tmp_path / "run"
    assert main([*RUN, "frames=10000", "eval_every=10000", "logger=none", f"run_dir={run_dir}"]) == 0
    trained, random = _waypoints_passed(run_dir)
    assert trained > random + 0.5, (trained, random)


def _rows(run_dir) -> list[dict[str, str]]:
    with open(run_dir / "metrics.csv", newline="") as f:
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(f)]


def test_an_a2_run_resumes_exactly_and_evaluates(tmp_path, capsys, monkeypatch):
    argv = [*RUN, "frames=1600", "eval_every=400", "checkpoint_every=400", "logger=none"]
    assert main([*argv, f"run_dir={tmp_path / 'ref'}"]) == 0
    run_dir = tmp_path / "run"
    with monkeypatch.context() as m:
        stop_run_at(m, maze.HRLDiscreteRecipe, 1000)
        assert main([*argv, f"run_dir={run_dir}"]) == 130
    assert main(["train", "--resume", str(run_dir)]) == 0
    assert _rows(run_dir) == _rows(tmp_path / "ref")
    capsys.readouterr()
    assert main(["eval", str(run_dir), "--episodes", "4"]) == 0
    assert "eval_reward:" in capsys.readouterr().out
