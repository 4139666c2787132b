"""``hrlfd demo extract``: a successful but suboptimal episode of a run's agent becomes a demo."""

import dataclasses

import pytest
import torch
from tensordict.nn import TensorDictModule
from test_cli import EXTRA as CLI_EXTRA

import hrlfd.evaluate
from hrlfd.cli import main
from hrlfd.config import parse_config
from hrlfd.data.demo import load_demo
from hrlfd.data.extract import RolloutInfo, demo_from_rollout, rank_episodes
from hrlfd.data.maze_demos import _BfsPlanner
from hrlfd.envs.maze import MAZE_ENV_ID, MAZE_GOAL, MAZE_SHAPE, MAZE_START, bfs_distances, free_cells
from hrlfd.errors import HrlfdError
from hrlfd.evaluate import first_episode_mask, rollout_episodes, rollout_run
from hrlfd.recipes import hrl_discrete as maze

INFO = RolloutInfo(MAZE_ENV_ID, "absolute", has_success=True, source="scripted")


class _TablePolicy(torch.nn.Module):
    """Subgoal = G and the action of a (13, 17) table at the agent's cell."""

    def __init__(self, table: torch.Tensor) -> None:
        super().__init__()
        self.table = table

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        cell = obs.long()
        goal = torch.tensor(MAZE_GOAL, dtype=torch.float32).expand(obs.shape[0], 2)
        return goal, self.table[cell[:, 0], cell[:, 1]]


def _rollout(table: torch.Tensor, n: int = 16, seed: int = 3):
    cfg = parse_config(maze.Config, ["logger=none"])
    env = maze.make_env(cfg, n, seed)
    policy = TensorDictModule(_TablePolicy(table), ["observation"], ["subgoal", "action"])
    return rollout_episodes(env, policy, cfg.max_steps)


def _bfs_table() -> torch.Tensor:
    planner = _BfsPlanner(MAZE_GOAL)
    table = torch.zeros(MAZE_SHAPE, dtype=torch.int64)
    for r, c in free_cells().tolist():
        table[r, c] = planner.action((r, c))
    return table


def test_extracted_demo_is_the_ranked_successful_episode(tmp_path):
    # 16 BFS walkers and 4 that never leave the start: both kinds of episode
    td = torch.cat([_rollout(_bfs_table()), _rollout(torch.zeros(MAZE_SHAPE, dtype=torch.int64), n=4)], 0)
    mask = first_episode_mask(td)
    steps = mask.sum(-1)
    reached = (td["next", "terminated"].squeeze(-1) & mask).any(-1)
    assert reached[:16].all() and not reached[16:].any()
    demos = {pick: demo_from_rollout(td, INFO, pick) for pick in ("best", "median", "worst")}
    lengths = sorted(steps[reached].tolist())
    assert [len(demos[p]) for p in ("best", "median", "worst")] == [
        lengths[0],
        lengths[(len(lengths) - 1) // 2],
        lengths[-1],
    ]
    dist = bfs_distances(MAZE_GOAL)
    for pick, demo in demos.items():
        i = demo.metadata["episode"]
        assert reached[i], pick
        assert tuple(demo.states[0].long().tolist()) == MAZE_START
        last = demo.states[-1].long()
        assert dist[last[0], last[1]] == 1  # the next step entered G
        torch.testing.assert_close(demo.actions, td["action"][i, : len(demo)])
        assert (demo.subgoals == torch.tensor(MAZE_GOAL, dtype=torch.float32)).all()
        assert demo.metadata["success_rate"] == pytest.approx(reached.float().mean().item())
        assert demo.metadata["return"] == pytest.approx(5.8, abs=1e-4)  # reaching G from S
        # the env rewards of the episode, step by step: they sum to the measured return and are the Maze's
        assert torch.equal(demo.rewards, td["next", "reward"][i, : len(demo), 0])
        assert float(demo.rewards.double().sum()) == pytest.approx(demo.metadata["return"], abs=1e-5)
        assert torch.equal(dataclasses.replace(demo, rewards=None).env_rewards("test"), demo.rewards)
    path = tmp_path / "median.pt"
    from hrlfd.data.demo import save_demo

    save_demo(demos["median"], path)
    again = load_demo(path, env_id=MAZE_ENV_ID)
    assert torch.equal(again.states, demos["median"].states) and again.metadata["pick"] == "median"
    assert torch.equal(again.rewards, demos["median"].rewards)


def test_no_successful_episode_is_a_clear_error():
    td = _rollout(torch.zeros(MAZE_SHAPE, dtype=torch.int64), n=4)  # always "up"
    with pytest.raises(HrlfdError, match="no episode of 4 reached the goal"):
        demo_from_rollout(td, INFO)
    # without a goal (Ant Gather) every episode qualifies and the return ranks them
    order, _, returns = rank_episodes(td, has_success=False)
    assert returns[order].tolist() == sorted(returns.tolist(), reverse=True)


def test_cli_extracts_from_a_run(tmp_path, capsys, monkeypatch, shared_maze_run):
    # test_cli's hrac run (read-only: what is extracted is written beside it)
    run_dir = shared_maze_run(*CLI_EXTRA, "algo=hrac", "demo=null", "logger=none")
    td, info = rollout_run(maze, run_dir, episodes=3)  # the run's own agent, from its checkpoint
    assert td.shape == (3, 200) and info.env_id == MAZE_ENV_ID and info.source == str(run_dir)
    torch.rand(5)  # whatever the global RNG did in between, the same seed gives the same episodes
    again, _ = rollout_run(maze, run_dir, episodes=3)
    assert torch.equal(again["action"], td["action"]) and torch.equal(again["observation"], td["observation"])
    other, _ = rollout_run(maze, run_dir, episodes=3, seed=7)
    assert not torch.equal(other["observation"], td["observation"])
    assert {"observation", "subgoal", "action"} <= set(td.keys())
    capsys.readouterr()
    # the tiny agent does not reach the goal: one line, exit code 2
    assert main(["demo", "extract", str(run_dir), "episodes=3"]) == 2
    assert "no episode of 3 reached the goal" in capsys.readouterr().err
    assert main(["demo", "extract", str(run_dir), "pick=fastest"]) == 2
    assert "unknown pick 'fastest'" in capsys.readouterr().err
    # an agent that does reach it (the BFS walker standing in for a trained one)
    scripted = _rollout(_bfs_table())
    monkeypatch.setattr(
        hrlfd.evaluate, "rollout_run", lambda recipe, run_dir, episodes, seed: (scripted, INFO)
    )
    out = tmp_path / "extracted.pt"
    assert main(["demo", "extract", str(run_dir), "pick=worst", f"out={out}"]) == 0
    assert capsys.readouterr().out.strip().splitlines()[-1] == f"demo: {out}"
    demo = load_demo(out, env_id=MAZE_ENV_ID)
    assert demo.metadata["source"] == "extracted" and demo.metadata["pick"] == "worst"
    assert demo.rewards.shape == (len(demo),)
    assert float(demo.rewards.double().sum()) == pytest.approx(demo.metadata["return"], abs=1e-5)
