"""UOF (Yang et al. 2021) on the continuous recipes: relative options placed at each episode's anchor and goal,
the option values reading the task's goal, the controller's hindsight relabelling through TorchRL's
HERReplayBuffer, and a drawer-open run that resumes exactly and evaluates."""

import torch
from conftest import TINY_ANT, TINY_METAWORLD, stopped_and_resumed
from tensordict import TensorDict
from torchrl.envs import TransformedEnv

import hrlfd.recipes.hrl_continuous as continuous
from hrlfd.agents.continuous_methods import evaluation_transform
from hrlfd.agents.uof_continuous import (
    ACHIEVED,
    GOAL,
    SEGMENT_END,
    hindsight_buffer,
    hindsight_rows,
    with_options,
)
from hrlfd.cli import main
from hrlfd.data.buffers import LOW_LEVEL_KEYS
from hrlfd.data.demo import save_demo
from hrlfd.envs.maze import MazeEnv
from hrlfd.evaluate import load_run_agent
from hrlfd.modules.options import OptionStep
from hrlfd.registry import build_config
from hrlfd.transforms.options import OptionTermination


# ---------------------------------------------------------------------------------------------- options
def test_relative_options_sit_at_each_episodes_anchor_move_with_the_goal_transition_and_end_on_reaching():
    torch.manual_seed(0)
    base = MazeEnv((3,), max_steps=50, random_start=True, seed=1)
    base.random_action_prob = 0.0
    term = OptionTermination(
        2, radius=0.0, max_steps=5, norm="inf", demo_fraction=1.0, relative=True, anchor=(0, 2)
    )
    env = TransformedEnv(base, term)
    offsets = torch.tensor([[0.0, 1.0], [0.0, 2.0]])  # one then two cells right of each episode's start
    step = OptionStep(torch.nn.Linear(2, 2), offsets, input_dim=2, relative=True, anchored=True)
    td = step(env.reset())
    start = td["observation"].clone()
    assert (td["option"] == 0).all()
    assert torch.equal(td["subgoal"], offsets[0].expand(3, 2))  # (w_0 + anchor) − φ(s)
    td = env.step(td.set("action", torch.full((3,), 3, dtype=torch.int64)))  # right
    nxt = td["next"]
    moved = (nxt["observation"] - start).abs().sum(-1) > 0
    assert moved.any()
    w0 = start + offsets[0]
    torch.testing.assert_close(nxt["subgoal"], w0 - nxt["observation"])  # HIRO's h, w_0 fixed
    assert torch.equal(nxt["option_reached"].squeeze(-1), moved)  # reached where the move happened
    assert torch.equal(nxt["replan"].squeeze(-1), moved)
    again = step(nxt.clone())
    torch.testing.assert_close(again["subgoal"][moved], (start + offsets[1] - nxt["observation"])[moved])
    assert (again["option"][moved] == 1).all() and (again["option"][~moved] == 0).all()
    assert torch.equal(again["waypoint_anchor"], start)  # carried


def test_the_last_option_is_the_episodes_goal_and_the_option_values_read_it(tmp_path):
    from hrlfd.data.ant_demos import demo_from_trajectory, register_ant_validators
    from hrlfd.envs.ant_maze import ANT_MAZE_ENV_ID

    states = torch.stack([torch.cat([torch.tensor([0.4 * i, 0.0]), torch.zeros(28)]) for i in range(30)])
    demo = demo_from_trajectory(states, torch.zeros(29, 8), ANT_MAZE_ENV_ID, k=10)
    register_ant_validators()
    cfg = build_config("ant_maze", [*TINY_ANT, "algo=uof", f"demo={save_demo(demo, tmp_path / 'demo.pt')}"])
    agent = continuous.make_agent(cfg, torch.device("cpu"))
    listed = torch.tensor([[2.0, 0.0], [4.0, 0.0]])
    agent, loss = with_options(cfg, agent, listed)
    act = agent.policy[0]
    assert act.n_options == 3 and loss.q_nets[0][0].in_features == 30 + 2  # state ⊕ the goal G
    env = continuous.make_env(cfg, 3, 0, schedule=lambda: evaluation_transform(cfg))
    td = env.reset()
    td["option"] = torch.full((3, 1), 1)  # the demonstrated order moves to option 2, the goal
    td["sequenced"] = torch.ones(3, 1, dtype=torch.bool)
    out = act(td)
    assert (out["option"] == 2).all()
    torch.testing.assert_close(out["subgoal"], td["desired_goal"] - td["observation"][:, :2])
    x = torch.cat([td["observation"], td["desired_goal"]], -1)
    q = act.q_net(x)
    greedy = agent.eval_policy[0](td.clone().set("sequenced", torch.zeros(3, 1, dtype=torch.bool)))
    assert torch.equal(greedy["option"].squeeze(-1), q.argmax(-1))


# ---------------------------------------------------------------------------------------------- hindsight
def _batch(n: int = 2, t: int = 6) -> TensorDict:
    gen = torch.Generator().manual_seed(3)
    obs = torch.randn(n, t + 1, 4, generator=gen)
    goal = torch.randn(n, 1, 2, generator=gen).expand(n, t + 1, 2)
    replan = torch.zeros(n, t, 1, dtype=torch.bool)
    replan[0, 2] = True
    return TensorDict(
        {
            "observation": obs[:, :-1],
            "subgoal": goal[:, :-1] - obs[:, :-1, :2],
            "action": torch.randn(n, t, 3, generator=gen),
            ("next", "observation"): obs[:, 1:],
            ("next", "subgoal"): goal[:, 1:] - obs[:, 1:, :2],
            ("next", "intrinsic_reward"): -(goal[:, 1:] - obs[:, 1:, :2]).norm(dim=-1, keepdim=True),
            ("next", "done"): torch.zeros(n, t, 1, dtype=torch.bool),
            ("next", "terminated"): torch.zeros(n, t, 1, dtype=torch.bool),
            ("next", "replan"): replan,
        },
        [n, t],
    )


def test_hindsight_rows_carry_the_absolute_goals_and_end_segments_at_option_and_batch_ends():
    batch = _batch()
    rows = hindsight_rows(batch)
    assert set(LOW_LEVEL_KEYS) <= set(rows.keys(True, True)) and rows.shape == (12,)
    torch.testing.assert_close(rows[GOAL], (batch["observation"][..., :2] + batch["subgoal"]).reshape(-1, 2))
    torch.testing.assert_close(rows[ACHIEVED], batch["next", "observation"][..., :2].reshape(-1, 2))
    assert rows[SEGMENT_END].squeeze(-1).nonzero().squeeze(-1).tolist() == [2, 5, 11]


def test_the_controller_buffer_relabels_with_goals_achieved_later_in_the_segment():
    overrides = [
        *TINY_ANT,
        "algo=uof",
        "demo=x.pt",
        "uof_her_ratio=1.0",
        "ctrl_batch=64",
        "ctrl_rew_scale=0.5",
    ]
    rb = hindsight_buffer(build_config("ant_maze", overrides), torch.device("cpu"))  # a 2-d goal space
    rows = hindsight_rows(_batch())
    rb.extend(rows)
    torch.manual_seed(0)
    sample = rb.sample()
    achieved = rows[ACHIEVED]
    seg = torch.tensor([0, 0, 0, 1, 1, 1, 2, 2, 2, 2, 2, 2])  # the segments of rows 0–2, 3–5, 6–11
    for row in sample.unbind(0):
        g = row[GOAL]
        match = (achieved - g).abs().amax(-1) < 1e-6
        assert match.any()  # a goal some row achieved
        j = int(match.nonzero()[0])
        i = int(((rows["observation"] - row["observation"]).abs().amax(-1) < 1e-6).nonzero()[0])
        assert seg[j] == seg[i] and j >= i  # later in the same segment ("future")
        s, s2 = row["observation"][:2], row["next", "observation"][:2]
        torch.testing.assert_close(row["subgoal"], g - s)
        torch.testing.assert_close(row["next", "subgoal"], g - s2)
        torch.testing.assert_close(row["next", "intrinsic_reward"], -0.5 * (g - s2).norm().reshape(1))
    assert (sample[GOAL] != rows[GOAL][0]).any()  # not every row's goal is the one it was stored with


# ---------------------------------------------------------------------------------------------- a run
def test_a_drawer_open_uof_run_learns_its_options_resumes_exactly_and_evaluates(
    tmp_path, drawer_demo, capsys, monkeypatch
):
    argv = ["train", "drawer_open", "algo=uof", f"demo={drawer_demo}", *TINY_METAWORLD]
    ref, resumed, run_dir = stopped_and_resumed(
        monkeypatch, continuous.HRLContinuousRecipe, argv, tmp_path, 100
    )
    assert resumed == ref
    assert all(r["loss_options"] for r in ref) and float(ref[-1]["option_epsilon"]) < 1.0
    assert float(ref[-1]["hl_buffer"]) == 0  # no HRAC manager
    _, agent = load_run_agent(continuous, run_dir)
    assert isinstance(agent.eval_policy[0], OptionStep) and agent.eval_policy[0].greedy
    capsys.readouterr()
    assert main(["eval", str(run_dir), "--episodes", "2"]) == 0
    assert "eval_success:" in capsys.readouterr().out
