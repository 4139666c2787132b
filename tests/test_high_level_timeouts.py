r"""The manager's transitions at time-outs, and the switch that makes a time-out terminal in the TD target:

.. math::
    y = R\cdot c + \gamma_h\,(1 - \mathrm{term})\min_i Q'_i(s', \pi'_h(s')),\qquad
    \mathrm{term} = \begin{cases}\mathrm{done} & \text{time-out terminal (HRAC's Maze, Ant)}\\
    \mathrm{terminated} & \text{otherwise (bootstrapped through the time-out)}\end{cases}

Pinned on a hand-made collector batch (every field of each closing row read back), through the Maze recipe's
buffer (``man_timeout_terminal``) and through the continuous recipe's losses (``time_limit_terminal``, both
levels)."""

import pytest
import torch
from tensordict import TensorDict
from torch import nn
from torchrl.envs.utils import ExplorationType, set_exploration_type

import hrlfd.recipes.hrl_continuous as continuous
import hrlfd.recipes.hrl_discrete as maze
from hrlfd.config import parse_config
from hrlfd.data.buffers import high_level_transitions, low_level_transitions
from hrlfd.losses.manager import ManagerLoss
from hrlfd.registry import build_config

E, T, K = 2, 6, 3
#: env 0: a segment closes at 2; the goal is reached at 4 (terminated, a 2-step segment); a new episode at 5.
#: env 1: a segment closes at 2; the episode times out at 3 (truncated, a 1-step segment); a new one from 4.
CLOSING = [(0, 2), (0, 4), (1, 2), (1, 3)]
TERMINATED, TRUNCATED = (0, 4), (1, 3)
LENGTH = {(0, 2): 3, (0, 4): 2, (1, 2): 3, (1, 3): 1}
STEP_AFTER = {(0, 2): 3, (0, 4): 5, (1, 2): 3, (1, 3): 4}  # StepCounter's count after the closing step


def _collector_batch(obs_dim=4, goal_dim=2, action_dim=1, goal_key=None, seed=0):
    """A [E, T] batch as the env transforms write it, random where the builder only copies."""
    gen = torch.Generator().manual_seed(seed)

    def r(*shape):
        return torch.randn(E, T, *shape, generator=gen)

    flag = torch.zeros(E, T, 1, dtype=torch.bool)
    replan, done, terminated, truncated = flag.clone(), flag.clone(), flag.clone(), flag.clone()
    length = torch.randint(1, K + 1, (E, T, 1), generator=gen)
    step = torch.randint(0, 20, (E, T, 1), generator=gen) + K
    for row in CLOSING:
        replan[row] = True
        length[row], step[row] = LENGTH[row], STEP_AFTER[row]
    done[TERMINATED] = done[TRUNCATED] = terminated[TERMINATED] = truncated[TRUNCATED] = True
    data = {
        "observation": r(obs_dim),
        "subgoal": r(goal_dim),
        "action": r(action_dim),
        ("next", "observation"): r(obs_dim),
        ("next", "subgoal"): r(goal_dim),
        ("next", "intrinsic_reward"): r(1),
        ("next", "reward"): r(1),
        ("next", "replan"): replan,
        ("next", "done"): done,
        ("next", "terminated"): terminated,
        ("next", "truncated"): truncated,
        ("next", "step_count"): step,
        ("next", "segment", "observation"): r(obs_dim),
        ("next", "segment", "subgoal"): r(goal_dim),
        ("next", "segment", "reward"): r(1),
        ("next", "segment", "obs_seq"): r(K + 1, obs_dim),
        ("next", "segment", "action_seq"): r(K, action_dim),
        ("next", "segment", "length"): length,
    }
    if goal_key is not None:
        data[goal_key] = r(goal_dim)
        data[("next", goal_key)] = r(goal_dim)
    return TensorDict(data, batch_size=[E, T])


@pytest.mark.parametrize("timeout_terminal", [False, True])
def test_each_closing_row_becomes_one_manager_transition(timeout_terminal):
    batch = _collector_batch(goal_key="desired_goal")
    hl = high_level_transitions(
        batch, timeout_terminal=timeout_terminal, reward_scale=0.1, goal_key="desired_goal", start_step=True
    )
    assert hl.batch_size == (len(CLOSING),)
    for i, row in enumerate(CLOSING):  # row-major order, each field from the row that closes the segment
        seg = batch["next", "segment"][row]
        torch.testing.assert_close(hl["observation"][i], seg["observation"])  # s: the segment's start
        torch.testing.assert_close(hl["action"][i], seg["subgoal"])  # g as proposed at the start
        torch.testing.assert_close(hl["next", "reward"][i], 0.1 * seg["reward"])  # c · R
        torch.testing.assert_close(hl["obs_seq"][i], seg["obs_seq"])
        torch.testing.assert_close(hl["action_seq"][i], seg["action_seq"])
        torch.testing.assert_close(
            hl["next", "observation"][i], batch["next", "observation"][row]
        )  # not a reset
        assert int(hl["length"][i]) == LENGTH[row]
        assert int(hl["step"][i]) == STEP_AFTER[row] - LENGTH[row]  # the segment's start time
        torch.testing.assert_close(hl["desired_goal"][i], batch["desired_goal"][row])
        torch.testing.assert_close(hl["next", "desired_goal"][i], batch["next", "desired_goal"][row])
        assert bool(hl["next", "done"][i]) == (row in (TERMINATED, TRUNCATED))
        terminal = row == TERMINATED or (timeout_terminal and row == TRUNCATED)
        assert bool(hl["next", "terminated"][i]) == terminal


class _ConstQ(nn.Module):
    def __init__(self, value):
        super().__init__()
        self.value, self.w = value, nn.Parameter(torch.zeros(1))

    def forward(self, *xs):
        return torch.full((*xs[0].shape[:-1], 1), self.value) + 0 * self.w


@pytest.mark.parametrize("timeout_terminal", [False, True])
def test_manager_td_target_stops_at_the_time_out_only_when_it_is_terminal(timeout_terminal):
    """min Q' = 2, γ = 0.5: y = R + 1 where the episode goes on or times out (bootstrapped), y = R at the goal,
    and at the time-out too when it is terminal."""
    hl = high_level_transitions(_collector_batch(), timeout_terminal=timeout_terminal)
    loss = ManagerLoss(
        nn.Linear(4, 2),
        [_ConstQ(2.0), _ConstQ(3.0)],
        adjacency_network=nn.Identity(),
        eta_adjacency=0.0,
        input_keys=["observation"],
        action_low=-torch.ones(2),
        action_high=torch.ones(2),
        gamma=0.5,
        policy_noise=0.0,
    )
    reward = hl["next", "reward"][:, 0]
    y = loss.target_value(hl, hl["next", "reward"])[:, 0]
    bootstrap = torch.tensor([1.0, 0.0, 1.0, 0.0 if timeout_terminal else 1.0])
    torch.testing.assert_close(y, reward + bootstrap)


@pytest.mark.parametrize("timeout_terminal", [False, True])
def test_maze_recipe_stores_time_outs_as_its_switch_says(tmp_path, timeout_terminal):
    """15-step episodes, k = 10: each episode's second segment is cut to 5 steps by the time-out. What the
    recipe puts in its manager buffer, and the manager's TD target on it: y = R at a time-out iff the switch is
    on, y = R + γ_h min Q'(s', π'_h(s')) elsewhere (no goal is reached)."""
    cfg = parse_config(
        maze.Config,
        [
            "algo=hrac",
            "demo=null",
            "max_steps=15",
            "hidden=16",
            "warmup_transitions=1000",  # no updates: the buffer is what is read
            "adj_retrain_frames=0",
            f"man_timeout_terminal={str(timeout_terminal).lower()}",
        ],
    )
    recipe = maze.HRLDiscreteRecipe(cfg, tmp_path, torch.device("cpu"), None)
    recipe.setup()
    recipe.agent.gate.set_mode("uniform")
    with set_exploration_type(ExplorationType.RANDOM):
        batch = maze.make_env(cfg, 2, seed=0).rollout(30, recipe.agent.policy, break_when_any_done=False)
    episode = torch.arange(30) // 15
    batch["collector", "traj_ids"] = torch.stack([episode, episode + 2])
    done = batch["next", "done"].squeeze(-1)
    assert not batch["next", "terminated"].any() and done.sum() == 4
    recipe._hierarchy_batch(batch, done)
    hl = recipe.hl_rb[: len(recipe.hl_rb)]
    assert len(hl) == 8  # 2 envs × 2 episodes × (10 + 5)
    time_out = hl["next", "done"][:, 0]
    assert time_out.sum() == 4 and (hl["length"][time_out] == 5).all() and (hl["step"][time_out] == 10).all()
    assert torch.equal(hl["next", "terminated"][:, 0], time_out & timeout_terminal)
    man = recipe.losses.manager
    with torch.no_grad():
        s2 = hl["next", "observation"]
        a2 = man.actor_target(s2)
        q = torch.minimum(man.critics_target[0](s2, a2), man.critics_target[1](s2, a2))[:, 0]
        y = man.target_value(hl, hl["next", "reward"])[:, 0]
    reward = hl["next", "reward"][:, 0]
    expected = reward + cfg.man_gamma * q * (~(time_out & timeout_terminal)).float()
    torch.testing.assert_close(y, expected)


@pytest.mark.parametrize("time_limit_terminal", [False, True])
def test_continuous_switch_stops_both_td_targets_at_the_time_out(time_limit_terminal):
    """Ant Maze: the manager's y = 0.1·R + γ_h(1 − d)min Q'(s', G', π'_h) and the controller's
    y = r^l + γ_l(1 − d)min Q'(s̄', g', π'_l) with d = done (time-outs included) under the switch, d = terminated
    without it; the env's own terminal stops both either way."""
    cfg = build_config(
        "ant_maze", ["hidden=16", "device=cpu", "algo=hrac", f"time_limit_terminal={time_limit_terminal}"]
    )
    task = cfg.task
    agent = continuous.make_agent(cfg, torch.device("cpu"))
    losses = continuous.make_losses(cfg, agent, None, torch.device("cpu"))
    man, ctrl = losses.manager, losses.controller
    man.policy_noise = ctrl.policy_noise = 0.0
    batch = _collector_batch(task.obs_dim, task.goal_dim, task.action_dim, goal_key=task.goal_key)
    hl = high_level_transitions(batch, reward_scale=cfg.man_rew_scale, goal_key=task.goal_key)  # as _store
    assert cfg.man_rew_scale != 1 and (hl["next", "reward"] != 0).all()
    ll = low_level_transitions(batch)
    with torch.no_grad():
        s2, goal2 = hl["next", "observation"], hl["next", task.goal_key]
        a2 = man.actor_target(s2, goal2)
        q_man = torch.minimum(man.critics_target[0](s2, goal2, a2), man.critics_target[1](s2, goal2, a2))
        y = man.target_value(hl, hl["next", "reward"])
        stop = torch.tensor([0.0, 1.0, 0.0, 1.0 if time_limit_terminal else 0.0])[:, None]
        torch.testing.assert_close(y, hl["next", "reward"] + cfg.man_gamma * (1 - stop) * q_man)
        s2, g2 = ll["next", "observation"], ll["next", "subgoal"]
        a2 = ctrl.actor_target(s2, g2)
        q_ctrl = torch.minimum(ctrl.critics_target[0](s2, g2, a2), ctrl.critics_target[1](s2, g2, a2))
        r = ll["next", "intrinsic_reward"]
        y = ctrl.target_value(ll, r)
        stop = torch.zeros(E, T, 1)
        stop[TERMINATED] = 1.0
        stop[TRUNCATED] = float(time_limit_terminal)
        torch.testing.assert_close(y, r + cfg.ctrl_gamma * (1 - stop.reshape(-1, 1)) * q_ctrl)
    assert q_man.abs().min() > 1e-4 and q_ctrl.abs().min() > 1e-4  # a bootstrap term there to be stopped
