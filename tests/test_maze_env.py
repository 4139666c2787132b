import torch
from torchrl.envs import check_env_specs

from hrlfd.envs.maze import (
    MAZE_GOAL,
    MAZE_START,
    MazeEnv,
    all_pairs_adjacent,
    bfs_distances,
    free_cell_distances,
    free_cells,
    wall_grid,
)


def test_layout_facts():
    walls = wall_grid()
    assert walls.shape == (13, 17)
    assert not walls[MAZE_START] and not walls[MAZE_GOAL]
    assert len(free_cells()) == 126
    assert bfs_distances()[MAZE_START] == 58


def test_free_cell_distances_are_shortest_paths_between_every_pair():
    """d(i, i) = 0 and, for j ≠ i, d(i, j) = 1 + the least d(i, n) over j's free 4-neighbours n (Bellman), for
    every source i at once; symmetric; the start–goal entry is the layout's 58."""
    cells, dist = free_cells(), free_cell_distances()
    assert dist.shape == (126, 126) and dist.dtype == torch.int64 and (dist >= 0).all()
    assert torch.equal(dist, dist.T) and (dist.diagonal() == 0).all()
    neighbour = (cells[:, None, :] - cells[None, :, :]).abs().sum(-1) == 1  # (F, F)
    via = torch.where(neighbour[None, :, :], dist[:, None, :], 10**6).amin(-1)  # (source, j): min over n of j
    off = ~torch.eye(126, dtype=torch.bool)
    assert torch.equal(dist[off], (via + 1)[off])
    index = {tuple(c): i for i, c in enumerate(cells.tolist())}
    assert dist[index[MAZE_START], index[MAZE_GOAL]] == 58
    assert torch.equal(dist[:, index[MAZE_GOAL]], bfs_distances()[cells[:, 0], cells[:, 1]])


def test_specs_batched_and_single():
    check_env_specs(MazeEnv((3,), seed=0))
    check_env_specs(MazeEnv((), seed=0))


def test_return_telescopes_to_bfs_progress():
    env = MazeEnv((64,), seed=3)
    td = env.rollout(200, break_when_any_done=False)
    done = td["next", "done"].squeeze(-1)
    first = (torch.cumsum(done.int(), -1) - done.int()) == 0  # up to the first episode's end
    ret = (td["next", "reward"].squeeze(-1) * first).sum(-1)
    idx = first.sum(-1) - 1
    final = td["next", "observation"][torch.arange(64), idx].long()
    d_final = env.bfs_distance(final)
    torch.testing.assert_close(ret, 0.1 * (58 - d_final).float(), atol=1e-5, rtol=0)


def test_goal_terminates_with_reward_and_wall_gives_zero():
    env = MazeEnv((), random_action_prob=0.0)
    td = env.reset()
    env._pos = torch.tensor([4, 5])  # right of G
    out = env.step(td.set("action", torch.tensor(2)))["next"]  # left, into G
    assert out["terminated"].item() and out["done"].item()
    assert abs(out["reward"].item() - 0.1) < 1e-6
    env.reset()
    out = env.step(env.reset().set("action", torch.tensor(1)))["next"]  # down from S is a wall
    assert out["observation"].tolist() == [11.0, 1.0] and out["reward"].item() == 0.0


def test_truncation_at_200_steps():
    env = MazeEnv((2,), seed=0)
    td = env.rollout(200, break_when_any_done=False)
    trunc = td["next", "truncated"].squeeze(-1)
    assert not td["next", "terminated"].any()  # random walks that never reach G: both time out
    assert trunc.nonzero().tolist() == [[0, 199], [1, 199]]
    assert torch.equal(td["next", "done"].squeeze(-1), trunc)


def test_random_action_noise_rate_and_seeding():
    env = MazeEnv((4000,), random_action_prob=0.25, seed=0)
    td = env.reset()
    td["action"] = torch.full((4000,), 3)  # right, from S: (11, 2) unless replaced
    nxt = env.step(td)["next", "observation"]
    moved_right = (nxt[:, 1] == 2).float().mean().item()
    assert 0.78 < moved_right < 0.84  # 0.75 + 0.25/4


def test_same_seed_same_trajectory():
    def roll(seed):
        env = MazeEnv((4,), seed=seed)
        td = env.reset()
        out = []
        for t in range(30):
            td["action"] = torch.full((4,), t % 4)
            td = env.step(td)["next"]
            out.append(td["observation"])
        return torch.stack(out)

    assert torch.equal(roll(1), roll(1))
    assert not torch.equal(roll(1), roll(2))


def test_random_start_never_goal_and_pure_exploration_does_not_end():
    env = MazeEnv((500,), random_start=True, pure_exploration=True, seed=0)
    obs = env.reset()["observation"].long()
    assert not ((obs == torch.tensor(MAZE_GOAL)).all(-1)).any()
    assert not wall_grid()[obs[:, 0], obs[:, 1]].any()
    td = env.rollout(100, break_when_any_done=False)
    assert not td["next", "terminated"].any()


def test_all_pairs_adjacency_truth():
    adj = all_pairs_adjacent(10)
    assert adj.shape == (126, 126) and adj.diagonal().all() and torch.equal(adj, adj.T)
    cells = free_cells()
    i = ((cells == torch.tensor(MAZE_START)).all(-1)).nonzero().item()
    j = ((cells == torch.tensor(MAZE_GOAL)).all(-1)).nonzero().item()
    assert not adj[i, j]
