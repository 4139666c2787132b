import torch

from hrlfd.data.adjacency import AdjacencyGraph


def _traj(cells):
    return torch.tensor(cells, dtype=torch.float32).unsqueeze(0)


def test_labels_on_a_known_trajectory():
    g = AdjacencyGraph(k=3)
    cells = [[0, 0], [0, 1], [0, 2], [0, 3], [0, 4]]
    g.add_batch(_traj(cells), torch.zeros(1, 5, dtype=torch.long))
    idx = {tuple(c): i for i, c in enumerate(g.cells.tolist())}
    m = g.matrix
    a = lambda x, y: bool(m[idx[x], idx[y]])  # noqa: E731
    assert a((0, 0), (0, 1)) and a((0, 0), (0, 2))  # offsets 1 and 2 = k − 1
    assert not a((0, 0), (0, 3))  # offset 3 = k: not adjacent
    assert a((0, 3), (0, 1)) and a((0, 1), (0, 3))  # symmetric
    pairs = g.pairs()
    assert pairs.shape[0] == 10 and pairs["label"].sum() == 7


def test_pairs_do_not_cross_trajectories_and_carry_across_batches():
    g = AdjacencyGraph(k=3)
    g.add_batch(_traj([[0, 0], [0, 1]]), torch.tensor([[0, 0]]))
    g.add_batch(_traj([[0, 2], [5, 5]]), torch.tensor([[0, 1]]))
    idx = {tuple(c): i for i, c in enumerate(g.cells.tolist())}
    assert g.matrix[idx[(0, 0)], idx[(0, 2)]]  # two batches, same trajectory, offset 2
    assert not g.matrix[idx[(0, 1)], idx[(5, 5)]]  # different trajectories
    assert g.states_since_training == 4


def test_rounding_and_state_dict_round_trip():
    g = AdjacencyGraph(k=2)
    g.add_batch(_traj([[0.4, 0.4], [1.6, 0.2]]), torch.zeros(1, 2, dtype=torch.long))
    assert sorted(map(tuple, g.cells.tolist())) == [(0, 0), (2, 0)]
    h = AdjacencyGraph(k=2)
    h.load_state_dict(g.state_dict())
    assert torch.equal(h.cells, g.cells) and torch.equal(h.matrix, g.matrix)


def test_add_trajectory_marks_without_counting_or_carry():
    g = AdjacencyGraph(k=3)
    g.add_trajectory(torch.tensor([[0.0, 0.0], [0.0, 1.0], [0.0, 2.0], [0.0, 3.0]]))
    idx = {tuple(c): i for i, c in enumerate(g.cells.tolist())}
    assert g.matrix[idx[(0, 0)], idx[(0, 2)]] and not g.matrix[idx[(0, 0)], idx[(0, 3)]]
    assert g.states_since_training == 0 and g._carry is None
