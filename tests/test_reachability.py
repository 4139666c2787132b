"""The reachability term's readings (demo set, distance, form) against hand computations and the BFS truth."""

import pytest
import torch
from tensordict import TensorDict
from test_losses import _ConstQ
from torch import nn

from hrlfd.data.demo import load_demo, maze_reach_points, maze_reached_goal
from hrlfd.envs.maze import MAZE_GOAL, MAZE_SHAPE, bfs_distances, cell_distance_table, free_cells, wall_grid
from hrlfd.losses.manager import ManagerLoss
from hrlfd.losses.reachability import ReachabilityTerm
from hrlfd.modules.networks import ScaledSquash, mlp

W = MAZE_SHAPE[1]


class _Identity(nn.Module):
    def forward(self, x):
        return x


def _cell(r, c):
    return r * W + c


def test_cell_table_is_bfs_between_free_cells_and_charges_walls_their_way_out():
    table = cell_distance_table()
    cells = free_cells()
    for r, c in cells[::9].tolist():  # BFS from a spread of free cells
        bfs = bfs_distances((r, c))
        got = table[_cell(r, c), cells[:, 0] * W + cells[:, 1]]
        torch.testing.assert_close(got, bfs[cells[:, 0], cells[:, 1]].float())
    assert torch.equal(table, table.T) and (table.diagonal() == 0).all()
    walls = wall_grid()
    assert walls[3, 5] and not walls[2, 5] and not walls[4, 5]
    # the wall (3, 5) between (2, 5) and (4, 5): one step onto a free neighbour, then BFS from there
    assert table[_cell(3, 5), _cell(2, 5)] == 1
    d_via_top = 1 + bfs_distances((2, 5))[11, 1]
    d_via_bottom = 1 + bfs_distances((4, 5))[11, 1]
    assert table[_cell(3, 5), _cell(11, 1)] == min(d_via_top, d_via_bottom)


def test_all_with_psi_is_the_nearest_demo_point_in_estimated_steps():
    demo = torch.tensor([[0.0, 0.0], [10.0, 0.0]])
    term = ReachabilityTerm(demo, m=5.0, k=10.0, epsilon=2.0)  # d̃ = (k/ε)‖Δψ‖ = 5‖Δ‖
    here = torch.zeros(3, 2)
    goal = torch.tensor([[9.5, 0.0], [5.0, 0.0], [0.0, 3.0]])
    h = term(here, goal, _Identity())
    assert h[0] == 0  # 2.5 estimated steps < m
    torch.testing.assert_close(h[1], torch.tensor(25.0 / 5.0 - 1))
    torch.testing.assert_close(h[2], torch.tensor(15.0 / 5.0 - 1))


def test_table_distance_counts_exact_steps_and_ignores_straight_lines():
    demo = torch.tensor([[11.0, 1.0]])  # S
    term = ReachabilityTerm(
        demo,
        m=2.0,
        k=10.0,
        demo_set="all",
        distance="table",
        cell_table=cell_distance_table(),
        grid_shape=MAZE_SHAPE,
    )
    assert not term.differentiable
    # (11, 5): 4 steps along the bottom corridor; (8, 1): 3 rows up in a straight line, but a wall is between
    goal = torch.tensor([[11.0, 5.0], [8.0, 1.0], [11.2, 0.8]])
    h = term(torch.zeros(3, 2), goal, None)
    torch.testing.assert_close(h[0], torch.tensor(4 / 2 - 1.0))
    bfs = float(bfs_distances((11, 1))[8, 1])
    assert bfs > 3
    torch.testing.assert_close(h[1], torch.tensor(bfs / 2 - 1))
    assert h[2] == 0  # rounds to S itself


def _line_demo(n=30):
    """A straight demo along row 0: s^D_j = (0, j)."""
    return torch.stack([torch.zeros(n), torch.arange(n).float()], -1)


def test_time_reading_holds_the_subgoal_to_the_demo_near_the_same_time():
    demo = _line_demo()
    common = dict(m=1.0, k=1.0, epsilon=1.0, window=2)
    time_term = ReachabilityTerm(demo, demo_set="time", **common)
    all_term = ReachabilityTerm(demo, demo_set="all", **common)
    goal = torch.tensor([[0.0, 20.0], [0.0, 5.0]])
    t = torch.tensor([[5], [5]])
    here = torch.zeros(2, 2)
    assert (all_term(here, goal, _Identity()) == 0).all()  # both lie on the demo
    h = time_term(here, goal, _Identity(), t)
    torch.testing.assert_close(h[0], torch.tensor(13.0 - 1))  # nearest in j ∈ [3, 7] is (0, 7): 13 away
    assert h[1] == 0
    late = time_term(here, torch.tensor([[0.0, 29.0]]), _Identity(), torch.tensor([100]))
    assert late[0] == 0  # past the demo's end the window clamps to its last states
    with pytest.raises(ValueError, match="start times"):
        time_term(here, goal, _Identity())


def test_ahead_reading_pulls_forward_not_back():
    demo = _line_demo()
    term = ReachabilityTerm(demo, m=1.0, k=1.0, epsilon=1.0, demo_set="ahead", window=5)
    here = torch.tensor([[0.0, 10.0], [0.0, 10.0], [0.0, 10.0]])  # the agent sits at demo index 10
    goal = torch.tensor([[0.0, 4.0], [0.0, 14.0], [0.0, 25.0]])
    h = term(here, goal, _Identity())
    torch.testing.assert_close(h[0], torch.tensor(6.0 - 1))  # behind: 6 steps from (0, 10)
    assert h[1] == 0  # ahead, inside the window
    torch.testing.assert_close(h[2], torch.tensor(10.0 - 1))  # too far ahead: 10 from (0, 15)


def test_a_lead_starts_the_ahead_window_past_the_agent_and_clamps_at_the_demos_end():
    demo = _line_demo()
    term = ReachabilityTerm(demo, m=1.0, k=1.0, epsilon=1.0, demo_set="ahead", window=5, lead=4)
    here = torch.tensor([[0.0, 10.0]] * 4 + [[0.0, 28.0]])  # the agent at demo index 10, then near the end
    goal = torch.tensor([[0.0, 10.0], [0.0, 13.0], [0.0, 14.0], [0.0, 21.0], [0.0, 29.0]])
    h = term(here, goal, _Identity())
    torch.testing.assert_close(
        h[0], torch.tensor(4.0 - 1)
    )  # staying put: 4 steps from (0, 14), the window's start
    torch.testing.assert_close(h[1], torch.tensor(0.0))  # 1 step = m from the window's start: free
    assert h[2] == 0  # at index 10 + L
    torch.testing.assert_close(h[3], torch.tensor(2.0 - 1))  # past the window's end (0, 19)
    assert h[4] == 0  # near the end the window is the demo's last state
    at_zero = ReachabilityTerm(demo, m=1.0, k=1.0, epsilon=1.0, demo_set="ahead", window=5)
    assert at_zero(here[:1], goal[:1], _Identity())[0] == 0  # lead 0: staying put is free
    with pytest.raises(ValueError, match="window and lead must be ≥ 0"):
        ReachabilityTerm(demo, m=1.0, k=1.0, demo_set="ahead", lead=-1)


def test_reach_lead_needs_the_ahead_reading():
    from hrlfd.errors import HrlfdError
    from hrlfd.registry import build_config

    with pytest.raises(HrlfdError, match="reach_lead=5 needs reach_demo=ahead"):
        build_config("maze", ["reach_lead=5", "reach_demo=all"])
    assert build_config("maze", ["reach_lead=5"]).reach_lead == 5


def test_reachability_rejects_bad_readings():
    demo = _line_demo(3)
    with pytest.raises(ValueError, match="demo_set"):
        ReachabilityTerm(demo, m=1, k=1, demo_set="nearest")
    with pytest.raises(ValueError, match="cell_table"):
        ReachabilityTerm(demo, m=1, k=1, distance="table")
    with pytest.raises(ValueError, match="m, k and epsilon"):
        ReachabilityTerm(demo, m=0, k=1)


def test_incomplete_demo_gets_the_goal_appended():
    q4, q5 = load_demo("maze_q4"), load_demo("maze_q5")
    assert not maze_reached_goal(q4) and maze_reached_goal(q5)
    pts = maze_reach_points(q4)
    assert len(pts) == len(q4) + 1 and tuple(pts[-1].tolist()) == MAZE_GOAL
    assert len(maze_reach_points(q4, append_goal=False)) == len(q4)
    assert len(maze_reach_points(q5)) == len(q5)
    from hrlfd.data.demo import summarize_demo

    assert "appended" in summarize_demo(q4) and "appended" not in summarize_demo(q5)


def _manager(form, term, eta_adj=0.0, critics=None):
    actor = ScaledSquash(mlp(2, 2, 16), torch.zeros(2), torch.tensor([13.0, 17.0]), "sigmoid")
    return ManagerLoss(
        actor,
        critics or [mlp(4, 1, 16), mlp(4, 1, 16)],
        adjacency_network=_Identity(),
        reachability=term,
        reach_form=form,
        eta_adjacency=eta_adj,
        eta_reachability=3.0,
        input_keys=["observation"],
        action_low=torch.zeros(2),
        action_high=torch.tensor([13.0, 17.0]),
        gamma=0.5,
        policy_noise=0.0,
        loss_function="l2",
    )


def _batch():
    return TensorDict(
        {
            "observation": torch.tensor([[11.0, 1.0], [11.0, 1.0]]),
            "action": torch.tensor([[11.0, 1.0], [11.0, 9.0]]),
            "step": torch.tensor([[0], [0]]),
            ("next", "observation"): torch.tensor([[11.0, 2.0], [11.0, 3.0]]),
            ("next", "reward"): torch.tensor([[0.1], [0.2]]),
            ("next", "terminated"): torch.tensor([[False], [True]]),
        },
        batch_size=[2],
    )


def _table_term(demo, **kw):
    return ReachabilityTerm(
        demo, k=10.0, distance="table", cell_table=cell_distance_table(), grid_shape=MAZE_SHAPE, **kw
    )


def test_reward_form_shapes_the_critic_target_with_the_stored_subgoal():
    term = _table_term(torch.tensor([[11.0, 1.0]]), m=4.0)
    loss = _manager("reward", term, critics=[_ConstQ(2.0), _ConstQ(3.0)])
    td = _batch()
    captured = {}
    original = loss.target_value

    def spy(tensordict, reward, next_action=None):
        captured["reward"] = reward.clone()
        return original(tensordict, reward, next_action)

    loss.target_value = spy
    _, meta = loss.value_loss(td)
    # stored subgoal (11, 9) is 8 steps from S: H = 8/4 − 1 = 1, so r' = 0.2 − 3·1; (11, 1) is on the demo
    torch.testing.assert_close(captured["reward"], torch.tensor([[0.1], [0.2 - 3.0]]))
    torch.testing.assert_close(meta["reachability_hinge"], torch.tensor(0.5))
    # y = r' + γ(1 − term)·min Q' = r' + 0.5·2 on the first row, r' on the terminal one
    torch.testing.assert_close(meta["target_value"], torch.tensor((0.1 + 1.0 + 0.2 - 3.0) / 2))
    a_loss, a_meta = loss.actor_loss(td)
    assert a_meta["reachability_hinge"] == 0  # the reward form leaves the actor's loss alone
    torch.testing.assert_close(a_loss, torch.tensor(-2.0))


def test_actor_form_needs_a_differentiable_distance():
    term = _table_term(torch.tensor([[11.0, 1.0]]), m=4.0)
    with pytest.raises(ValueError, match="reach_form='reward'"):
        _manager("actor", term)


def test_actor_form_pulls_the_proposal_and_time_reading_reads_the_step_key():
    term = ReachabilityTerm(_line_demo(), m=1.0, k=1.0, epsilon=1.0, demo_set="time", window=0)
    loss = _manager("actor", term)
    td = _batch()
    a_loss, meta = loss.actor_loss(td)
    a_loss.backward()
    assert meta["reachability_hinge"] > 0
    assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in loss.actor.parameters())
    with torch.no_grad():
        g = loss.actor(td["observation"])
    expected = torch.relu((g - torch.tensor([0.0, 0.0])).norm(dim=-1) - 1).mean()  # t = 0: s^D_0 = (0, 0)
    torch.testing.assert_close(meta["reachability_hinge"], expected)


def test_q_weight_zero_steps_the_actor_on_its_hinges_alone():
    loss = _manager(
        "actor", ReachabilityTerm(_line_demo(), m=1.0, k=1.0), critics=[_ConstQ(7.0), _ConstQ(7.0)]
    )
    td = _batch()
    full, meta = loss.actor_loss(td, q_weight=1.0)
    hinge_only, _ = loss.actor_loss(td, q_weight=0.0)
    torch.testing.assert_close(full, hinge_only - 7.0)
    torch.testing.assert_close(hinge_only, meta["loss_reachability_hinge"])


def test_a_subgoal_in_a_wall_is_farther_than_any_reachable_cell():
    """(4, 3) is the wall between the left corridor (4, 2) and the goal (4, 4): one step from G on the plain
    table, but the controller never reaches a wall cell, so with ``unreachable`` it is farther than any cell."""
    table = cell_distance_table()
    kw = dict(m=1.0, k=10.0, distance="table", cell_table=table, grid_shape=MAZE_SHAPE)
    goal = torch.tensor([[4.0, 4.0]])
    walls = wall_grid().reshape(-1)
    plain = ReachabilityTerm(goal, **kw)
    strict = ReachabilityTerm(goal, unreachable=walls, **kw)
    target = torch.tensor([[4.0, 3.0], [4.0, 2.0], [0.2, 0.4]])  # a wall, a free cell, the corner wall (0, 0)
    here = torch.zeros(3, 2)
    assert plain(here, target)[0] == 0  # the wall counts as one step from G
    farthest = float(table[~walls][:, ~walls].max())
    assert strict.unreachable_distance == farthest + 1
    bfs = float(bfs_distances(MAZE_GOAL)[4, 2])
    torch.testing.assert_close(strict(here, target), torch.tensor([farthest, bfs - 1, farthest]))


def test_interpolated_table_equals_the_table_at_cells_and_pulls_the_subgoal_along_the_maze():
    """Read bilinearly, the exact distance field agrees with the cell lookup at cell centres, lies between its
    corners elsewhere, and its gradient moves a subgoal towards the demo by BFS, not through the wall."""
    table = cell_distance_table()
    kw = dict(m=1.0, k=10.0, distance="table", cell_table=table, grid_shape=MAZE_SHAPE)
    demo = torch.tensor([[11.0, 1.0], [11.0, 2.0], [11.0, 3.0]])
    cellwise = ReachabilityTerm(demo, **kw)
    smooth = ReachabilityTerm(demo, interpolate=True, **kw)
    assert smooth.differentiable and not cellwise.differentiable
    here = torch.zeros(4, 2)
    centres = torch.tensor([[11.0, 9.0], [7.0, 4.0], [2.0, 2.0], [10.0, 14.0]])
    torch.testing.assert_close(smooth(here, centres), cellwise(here, centres))
    between = torch.tensor([[11.0, 8.5]], requires_grad=True)  # between (11, 8) and (11, 9): 5 and 6 steps
    h = smooth(torch.zeros(1, 2), between)
    torch.testing.assert_close(h, torch.tensor([5.5 - 1]))
    h.sum().backward()
    assert between.grad[0, 1] > 0  # descent moves it left, towards the demo
    # in the left corridor above the bottom wall, S is 3 rows away in a straight line but 40-odd steps by the maze:
    # the field there is large, so the pull is not "down through the wall"
    above = torch.tensor([[8.0, 1.0]])
    assert float(smooth(torch.zeros(1, 2), above)) > 20


def test_psi_of_the_demo_is_computed_once_between_psi_steps_and_never_stale():
    torch.manual_seed(0)
    demo = torch.randn(30, 2)
    psi = mlp(2, 16, 4)
    term = ReachabilityTerm(demo, m=0.2, k=3.0, demo_set="ahead", window=5)
    demo_calls = []
    psi.register_forward_hook(lambda _m, args, _out: demo_calls.append(args[0] is term.demo_goals))
    here, target = torch.randn(8, 2), torch.randn(8, 2, requires_grad=True)

    def fresh() -> torch.Tensor:  # the term computed with ψ(demo) anew
        with torch.no_grad():
            d = (3.0 / 1.1) * torch.cdist(psi(here), psi(demo))
            mask = term.demo_mask(d, None, 8)
            dg = (3.0 / 1.1) * torch.cdist(psi(target), psi(demo))
            return torch.relu(torch.where(mask, dg, torch.inf).amin(-1) / 0.2 - 1.0)

    first = term(here, target, psi)
    second = term(here, target, psi)
    assert demo_calls.count(True) == 1  # "ahead" reads ψ(demo) twice per call, four times here: computed once
    torch.testing.assert_close(first, second, rtol=0, atol=0)
    torch.testing.assert_close(first.detach(), fresh(), rtol=0, atol=0)
    opt = torch.optim.Adam(psi.parameters(), lr=0.1)
    (psi(demo).sum()).backward()
    opt.step()  # ψ's training round: the embeddings must be recomputed
    demo_calls.clear()
    third = term(here, target, psi)
    assert demo_calls.count(True) == 1
    torch.testing.assert_close(third.detach(), fresh(), rtol=0, atol=0)
    assert not torch.equal(third, first)
    other = mlp(2, 16, 4)  # another ψ (a loaded checkpoint, a copy): its own embeddings
    torch.testing.assert_close(term.psi_demo(other), other(demo).detach(), rtol=0, atol=0)


def test_a_per_point_radius_measures_each_distance_in_its_own_points_radius():
    """H = min_j [d_j / m_j − 1]_+: a point with a larger radius forgives more, and a uniform radius is the
    single-m term exactly, for ψ distances and for the interpolated exact field alike."""
    demo = torch.tensor([[0.0, 0.0], [10.0, 0.0]])
    wide_end = ReachabilityTerm(demo, m=5.0, k=10.0, epsilon=2.0, radius=torch.tensor([5.0, 20.0]))
    here = torch.zeros(3, 2)
    goal = torch.tensor([[5.0, 0.0], [0.0, 2.0], [13.0, 0.0]])  # d̃ = 5‖Δ‖ steps from each point
    h = wide_end(here, goal, _Identity())
    torch.testing.assert_close(h[0], torch.tensor(0.25))  # min(25/5, 25/20) − 1
    torch.testing.assert_close(h[1], torch.tensor(10.0 / 5.0 - 1))  # min(10/5, 51/20) − 1: the first point's
    assert h[2] == 0  # 15 steps from the second point, inside its radius 20
    same = ReachabilityTerm(demo, m=5.0, k=10.0, epsilon=2.0, radius=torch.full((2,), 5.0))
    single = ReachabilityTerm(demo, m=5.0, k=10.0, epsilon=2.0)
    torch.testing.assert_close(same(here, goal, _Identity()), single(here, goal, _Identity()))
    cells = torch.tensor([[11.0, 1.0], [11.0, 3.0]])
    kw = dict(m=1.0, k=10.0, distance="table", cell_table=cell_distance_table(), grid_shape=MAZE_SHAPE)
    smooth = ReachabilityTerm(cells, interpolate=True, radius=torch.tensor([1.0, 4.0]), **kw)
    at = torch.tensor([[11.0, 8.0], [11.0, 8.5]])  # 7 and 5 | 7.5 and 5.5 steps from the two points
    torch.testing.assert_close(smooth(torch.zeros(2, 2), at), torch.tensor([5.0 / 4 - 1, 5.5 / 4 - 1]))
    with pytest.raises(ValueError, match="one value > 0 per demo point"):
        ReachabilityTerm(demo, m=5.0, k=10.0, radius=torch.tensor([5.0]))
    with pytest.raises(ValueError, match="one value > 0 per demo point"):
        ReachabilityTerm(demo, m=5.0, k=10.0, radius=torch.tensor([5.0, 0.0]))


def test_half_gap_gives_the_appended_goal_half_the_demos_gap_to_it():
    """``reach_goal_radius=half_gap``: the quality-3 demo ends 28 BFS steps from G, so G's radius is 14 and a
    subgoal midway between the demo's end and G is not penalized; at the default radius it is."""
    from hrlfd.agents.discrete import make_reachability
    from hrlfd.errors import HrlfdError
    from hrlfd.registry import build_config

    q3 = load_demo("maze_q3")
    end = tuple(q3.states[-1, :2].long().tolist())
    gap = int(bfs_distances(end)[MAZE_GOAL])
    assert gap == 28
    paper = make_reachability(build_config("maze", ["m=3", "reach_demo=all"]), q3)
    ours = make_reachability(
        build_config("maze", ["m=3", "reach_demo=all", "reach_goal_radius=half_gap"]), q3
    )
    assert paper.radius is None
    assert ours.radius[:-1].eq(3.0).all() and ours.radius[-1] == gap / 2
    dist_end, dist_goal = bfs_distances(end), bfs_distances()
    way = (
        (dist_end + dist_goal == gap) & (dist_end >= 12) & (dist_goal >= 12)
    )  # on a shortest path, far from both
    midway = way.nonzero().float()
    assert len(midway) > 0
    here = torch.tensor([end], dtype=torch.float32).expand(len(midway), 2)
    d_demo = cell_distance_table()[
        (midway[:, 0] * W + midway[:, 1]).long()[:, None], (q3.states[:, 0] * W + q3.states[:, 1]).long()
    ].amin(-1)
    expected = torch.relu(torch.minimum(d_demo / 3.0, dist_goal[way].float() / 14.0) - 1.0)
    torch.testing.assert_close(ours(here, midway), expected)
    assert (paper(here, midway) > ours(here, midway)).all()
    with pytest.raises(HrlfdError, match="half_gap needs reach_distance=bfs"):
        build_config("maze", ["reach_goal_radius=half_gap", "reach_distance=psi"])
