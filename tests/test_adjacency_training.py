"""``hrlfd.training.train_adjacency``: every pair per epoch by default (HRAC), a fresh sample with ``max_pairs``."""

from types import SimpleNamespace

import pytest
import torch

from hrlfd.data.adjacency import AdjacencyGraph
from hrlfd.losses.adjacency import AdjacencyLoss
from hrlfd.modules.networks import AdjacencyNetwork
from hrlfd.training import adam, train_adjacency


class _CountingAdam(torch.optim.Adam):
    def __init__(self, params) -> None:
        super().__init__(params, lr=1e-3)
        self.steps = 0

    def step(self, closure=None):
        self.steps += 1
        return super().step(closure)


def _graph(n_cells: int = 30) -> AdjacencyGraph:
    graph = AdjacencyGraph(k=3)
    walk = torch.stack([torch.arange(n_cells, dtype=torch.float32), torch.zeros(n_cells)], dim=-1)
    graph.add_trajectory(walk)  # 30 cells on a line: 435 pairs
    return graph


def _losses() -> SimpleNamespace:
    torch.manual_seed(0)
    return SimpleNamespace(adjacency=AdjacencyLoss(AdjacencyNetwork(2), margin_pos=1.0, margin_neg=1.2))


@pytest.mark.parametrize(("max_pairs", "steps_per_epoch"), [(None, 28), (100, 7), (10_000, 28)])
def test_steps_per_epoch_follow_max_pairs(max_pairs, steps_per_epoch):
    losses = _losses()
    opt = _CountingAdam(losses.adjacency.parameters())
    loss = train_adjacency(losses, opt, _graph(), epochs=3, batch_size=16, device="cpu", max_pairs=max_pairs)
    assert opt.steps == 3 * steps_per_epoch  # ceil(435 / 16) = 28, ceil(100 / 16) = 7
    assert torch.isfinite(torch.tensor(loss))


def test_sampled_epochs_still_learn_the_labels():
    """With a quarter of the pairs per epoch ψ still separates adjacent from distant cells."""
    graph, losses = _graph(), _losses()
    opt = adam(losses.adjacency.parameters(), lr=2e-3)
    before = train_adjacency(losses, opt, graph, epochs=1, batch_size=16, device="cpu", max_pairs=110)
    after = train_adjacency(losses, opt, graph, epochs=40, batch_size=16, device="cpu", max_pairs=110)
    assert after < 0.5 * before


def test_adj_max_pairs_defaults_and_bad_value():
    from hrlfd.errors import HrlfdError
    from hrlfd.registry import build_config

    assert build_config("ant_maze", ["algo=hrac"]).adj_max_pairs is None  # HRAC: every pair
    assert build_config("drawer_open", ["algo=hrac"]).adj_max_pairs == 131_072
    with pytest.raises(HrlfdError, match="adj_max_pairs must be ≥ 1"):
        build_config("ant_maze", ["algo=hrac", "adj_max_pairs=0"])
