"""UOF (Yang et al. 2021) on the Maze: option termination, the option policy (demonstrated order, ε-greedy), the
intra-option targets, the ε schedule, and runs that learn and resume."""

import csv
import math

import pytest
import torch
from conftest import maze_corridor_demo, stop_run_at
from tensordict import TensorDict
from tensordict.nn import TensorDictSequential
from torch import nn

import hrlfd.recipes.hrl_discrete as maze
from hrlfd.agents.uof import maze_option_termination, option_attempts, option_transitions
from hrlfd.cli import main
from hrlfd.data.demo import load_demo, save_demo
from hrlfd.envs.maze import MAZE_GOAL
from hrlfd.evaluate import first_episode_mask, load_run_agent, rollout_episodes
from hrlfd.losses.uof import UOFOptionLoss, option_epsilon
from hrlfd.modules.options import OptionStep
from hrlfd.registry import build_config

CORRIDOR = torch.tensor([[10.0, 1.0], [10.0, 3.0], [*MAZE_GOAL]])


def _env(demo_fraction: float = 1.0, option_steps: int = 20):
    cfg = build_config(
        "maze",
        [
            "algo=uof",
            "demo=maze_q4",
            f"uof_demo_fraction={demo_fraction}",
            f"uof_option_steps={option_steps}",
        ],
    )
    env = maze.make_env(cfg, 1, 0, schedule=lambda: maze_option_termination(cfg))
    env.base_env.random_action_prob = 0.0  # the moves as given
    return env


class _Fixed(nn.Module):
    """Option values that do not depend on the state."""

    def __init__(self, values):
        super().__init__()
        self.values = torch.tensor(values)

    def forward(self, x):
        return self.values.expand(*x.shape[:-1], -1)


def _walk(env, step, actions):
    td, out = env.reset(), []
    for a in actions:
        td = step(td)
        acted = (td["option"].item(), td["subgoal"][0].tolist())
        nxt = env.step(td.set("action", torch.tensor([a])))["next"]
        out.append(
            (*acted, nxt["option_reached"].item(), nxt["replan"].item(), nxt["intrinsic_reward"].item())
        )
        td = nxt
    return out


def test_options_follow_the_demonstrated_order_and_end_where_their_waypoint_is_reached():
    step = OptionStep(_Fixed([0.0, 0.0, 9.0]), CORRIDOR, input_dim=2)
    step.epsilon.fill_(0.0)
    got = _walk(_env(1.0), step, maze_corridor_demo().actions.tolist())  # up, right, right, right
    assert got == [
        (0, [10.0, 1.0], True, True, 1.0),
        (1, [10.0, 3.0], False, False, 0.0),
        (1, [10.0, 3.0], True, True, 1.0),
        (2, [*MAZE_GOAL], False, False, 0.0),
    ]


def test_an_option_times_out_and_the_greedy_choice_takes_the_highest_value():
    step = OptionStep(_Fixed([0.0, 5.0, 1.0]), CORRIDOR, input_dim=2)
    step.epsilon.fill_(0.0)
    got = _walk(_env(0.0, option_steps=2), step, [1, 1, 1, 1])  # bumping into the south wall: never reached
    assert [g[0] for g in got] == [1, 1, 1, 1]  # not sequenced: argmax, picked again at each time-out
    assert [g[3] for g in got] == [False, True, False, True]


def test_epsilon_one_picks_options_uniformly_and_no_replan_keeps_the_option():
    torch.manual_seed(0)
    step = OptionStep(_Fixed([0.0, 5.0, 1.0]), CORRIDOR, input_dim=2)  # ε = 1 at the start
    n = 3000
    td = TensorDict(
        {
            "observation": torch.zeros(n, 2),
            "option": torch.ones(n, 1, dtype=torch.int64),
            "subgoal": torch.zeros(n, 2),
            "replan": (torch.arange(n) % 2 == 0).reshape(n, 1),
            "sequenced": torch.zeros(n, 1, dtype=torch.bool),
        },
        [n],
    )
    out = step(td)
    picked = out["option"][0::2].reshape(-1)
    assert (torch.bincount(picked, minlength=3) - n / 6).abs().max() < 0.1 * n / 2
    assert (out["option"][1::2] == 1).all() and (out["subgoal"][1::2] == 0).all()
    assert torch.equal(out["subgoal"][0::2], CORRIDOR[picked])


def test_the_intra_option_target_continues_the_option_or_switches_to_the_best():
    loss = UOFOptionLoss([_Fixed([1.0, 2.0, 3.0]), _Fixed([1.5, 0.5, 4.0])], gamma=0.9, input_dim=2)
    td = TensorDict(
        {
            "observation": torch.zeros(3, 2),
            "option": torch.tensor([[0], [1], [0]]),
            ("next", "observation"): torch.zeros(3, 2),
            ("next", "reward"): torch.tensor([[0.1], [-0.1], [0.1]]),
            ("next", "replan"): torch.tensor([[False], [True], [True]]),
            ("next", "terminated"): torch.tensor([[False], [False], [True]]),
        },
        [3],
    )
    # min of the twin targets: (1.0, 0.5, 3.0); continuing o = 0 → 1.0, switching → max = 3.0, terminal → 0
    assert loss.target(td).reshape(-1).tolist() == pytest.approx([0.1 + 0.9 * 1.0, -0.1 + 0.9 * 3.0, 0.1])
    clipped = UOFOptionLoss(
        [_Fixed([1.0]), _Fixed([1.0])], gamma=0.9, input_dim=2, target_low=-1, target_high=0.5
    )
    one = td[:1].clone().set("option", torch.zeros(1, 1, dtype=torch.int64))
    assert clipped.target(one).item() == 0.5


def test_epsilon_decays_exponentially_from_start_to_end():
    assert option_epsilon(0, 1.0, 0.02, 500) == 1.0
    assert option_epsilon(500, 1.0, 0.02, 500) == pytest.approx(0.02 + 0.98 / math.e)
    assert option_epsilon(10**6, 1.0, 0.02, 500) == pytest.approx(0.02)


def test_every_step_is_an_option_transition_and_ended_options_are_attempts():
    batch = TensorDict(
        {
            "observation": torch.zeros(2, 3, 2),
            "option": torch.tensor([[[0], [0], [1]], [[2], [2], [2]]]),
            ("next", "observation"): torch.ones(2, 3, 2),
            ("next", "reward"): torch.zeros(2, 3, 1),
            ("next", "replan"): torch.tensor([[[False], [True], [False]], [[False], [False], [True]]]),
            ("next", "terminated"): torch.zeros(2, 3, 1, dtype=torch.bool),
            ("next", "option_reached"): torch.tensor(
                [[[False], [True], [False]], [[False], [False], [False]]]
            ),
        },
        [2, 3],
    )
    assert option_transitions(batch).batch_size == torch.Size([6])
    index, reached = option_attempts(batch)
    assert index.tolist() == [0, 2] and reached.tolist() == [True, False]


# ---------------------------------------------------------------------------------------------- runs
RUN = ["train", "maze", "algo=uof", "eval_episodes=4", "num_envs=4", "rollout_len=50", "ctrl_layout=batch"]
RUN += ["hidden=64", "progress=false", "logger=none"]


def _dense_demo(tmp_path):
    """The q4 demo with each step's subgoal its next state: with k = 2 its waypoints lie two cells apart."""
    demo = load_demo("maze_q4")
    nxt = torch.cat([demo.states[1:], demo.states[-1:]])
    return save_demo(
        maze_corridor_demo(states=demo.states, subgoals=nxt, actions=demo.actions), tmp_path / "d.pt"
    )


def _options_reached(run_dir) -> tuple[float, float]:
    """Options reached per episode in the demonstrated order: the run's controller against uniform moves."""
    cfg, agent = load_run_agent(maze, run_dir)
    env = maze.make_env(cfg, 50, 123, schedule=lambda: maze_option_termination(cfg))
    env.transform[0].demo_fraction = 1.0
    step = OptionStep(agent.eval_policy[0].q_net, agent.eval_policy[0].waypoints, input_dim=2)
    step.epsilon.fill_(0.0)

    def uniform(td):
        return td.set("action", torch.randint(0, 4, td.batch_size))

    out = []
    for controller in (agent.controller, uniform):
        torch.manual_seed(0)
        td = rollout_episodes(env, TensorDictSequential(step, controller), cfg.max_steps)
        out.append(
            (td["next", "option_reached"].squeeze(-1) & first_episode_mask(td)).sum(-1).float().mean().item()
        )
    return out[0], out[1]


def test_a_short_uof_run_reaches_more_demonstrated_options_than_a_random_controller(tmp_path):
    run_dir = tmp_path / "run"
    demo = _dense_demo(tmp_path)
    assert main([*RUN, f"demo={demo}", "k=2", "frames=10000", "eval_every=10000", f"run_dir={run_dir}"]) == 0
    trained, random = _options_reached(run_dir)
    assert trained > 1.5 * random and trained > random + 2, (trained, random)


def _rows(run_dir) -> list[dict[str, str]]:
    with open(run_dir / "metrics.csv", newline="") as f:
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(f)]


def test_a_uof_run_resumes_exactly_and_evaluates(tmp_path, capsys, monkeypatch):
    argv = [*RUN, "demo=maze_q4", "frames=1600", "eval_every=400", "checkpoint_every=400", "uof_batch=32"]
    assert main([*argv, f"run_dir={tmp_path / 'ref'}"]) == 0
    run_dir = tmp_path / "run"
    with monkeypatch.context() as m:
        stop_run_at(m, maze.HRLDiscreteRecipe, 1000)
        assert main([*argv, f"run_dir={run_dir}"]) == 130
    assert main(["train", "--resume", str(run_dir)]) == 0
    ref = _rows(tmp_path / "ref")
    assert _rows(run_dir) == ref and float(ref[-1]["loss_options"]) > 0
    capsys.readouterr()
    assert main(["eval", str(run_dir), "--episodes", "4"]) == 0
    assert "eval_reward:" in capsys.readouterr().out
