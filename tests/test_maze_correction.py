"""HIRO's off-policy correction for the Maze's categorical controller (CellSubgoalCorrection)."""

import pytest
import torch

from hrlfd.envs.maze import MAZE_SHAPE, free_cells
from hrlfd.modules.correction import CellSubgoalCorrection
from hrlfd.modules.networks import mlp

RIGHT = 3


def _greedy_logits(s: torch.Tensor, g: torch.Tensor) -> torch.Tensor:
    """Logits −10·‖s + move − g‖ for the four moves: a controller that walks straight at its subgoal."""
    moves = torch.tensor([[-1.0, 0.0], [1.0, 0.0], [0.0, -1.0], [0.0, 1.0]])
    return -10.0 * (s.unsqueeze(-2) + moves - g.unsqueeze(-2)).norm(dim=-1)


def _segment(start_col: int, n: int, k: int = 10):
    """n moves to the right along row 11 from (11, start_col), padded to k."""
    obs = torch.zeros(1, k + 1, 2)
    cols = torch.arange(start_col, start_col + n + 1, dtype=torch.float32)
    obs[0, : n + 1, 0], obs[0, : n + 1, 1] = 11.0, cols
    actions = torch.zeros(1, k, dtype=torch.long)
    actions[0, :n] = RIGHT
    return obs, actions, torch.tensor([[n]])


def test_the_cell_that_explains_the_actions_replaces_an_inconsistent_subgoal():
    corr = CellSubgoalCorrection(_greedy_logits, free_cells(), MAZE_SHAPE)
    obs, actions, length = _segment(1, 5)
    g, idx = corr.correct(torch.tensor([[1.0, 1.0]]), obs, actions, length)  # stored: straight up, far away
    assert idx.item() != 0
    assert g[0, 0].item() == 11.0 and g[0, 1].item() >= 6.0  # a cell on row 11, right of where it stopped


def test_a_subgoal_that_explains_the_actions_as_well_as_any_cell_is_kept():
    corr = CellSubgoalCorrection(_greedy_logits, free_cells(), MAZE_SHAPE)
    obs, actions, length = _segment(1, 5)
    stored = torch.tensor([[11.0, 6.0]])  # the best cell itself (one past the end, on the row): a tie
    g, idx = corr.correct(stored, obs, actions, length)
    assert idx.item() == 0 and torch.equal(g, stored)


def test_table_scores_equal_the_network_on_every_candidate_and_honour_length():
    torch.manual_seed(0)
    net = mlp(4, 4, 32)
    cells = free_cells().float()
    corr = CellSubgoalCorrection(net, cells, MAZE_SHAPE)
    b, k = 6, 10
    obs = cells[torch.randint(0, len(cells), (b, k + 1))]
    actions = torch.randint(0, 4, (b, k))
    length = torch.tensor([10, 10, 7, 3, 1, 10]).reshape(b, 1)
    obs[2, 8:] = 0.0  # padding after a short segment is a wall cell, not a state
    stored = torch.rand(b, 2) * torch.tensor([12.0, 16.0])
    g, idx = corr.correct(stored, obs, actions, length)
    for r in range(b):  # brute force: every candidate through the network, one row at a time
        n = int(length[r])
        cands = torch.cat([stored[r : r + 1], cells])
        scores = torch.stack(
            [
                net(obs[r, :n], c.expand(n, 2)).log_softmax(-1).gather(-1, actions[r, :n, None]).sum()
                for c in cands
            ]
        )
        assert torch.allclose(scores.max(), scores[idx[r]], atol=1e-4)
        assert torch.equal(g[r], cands[idx[r]])


def test_invalidate_rebuilds_the_table_from_the_current_controller():
    net = mlp(4, 4, 16)
    corr = CellSubgoalCorrection(net, free_cells(), MAZE_SHAPE)
    obs, actions, length = _segment(1, 5)
    corr.correct(torch.tensor([[1.0, 1.0]]), obs, actions, length)
    before = corr.table.clone()
    with torch.no_grad():
        for p in net.parameters():
            p.add_(0.5)
    corr.correct(torch.tensor([[1.0, 1.0]]), obs, actions, length)
    assert torch.equal(corr.table, before)  # stale until invalidated (refresh period)
    corr.invalidate()
    corr.correct(torch.tensor([[1.0, 1.0]]), obs, actions, length)
    assert not torch.allclose(corr.table, before)


def test_controller_updates_drop_the_table_every_refresh_period():
    corr = CellSubgoalCorrection(mlp(4, 4, 16), free_cells(), MAZE_SHAPE, refresh_every=3)
    corr.refresh()
    corr.controller_updated()
    corr.controller_updated()
    assert corr.table is not None  # two updates old: still used
    corr.controller_updated()
    assert corr.table is None and corr.state_dict()["updates"] == 3
    corr.refresh()
    corr.controller_updated(4)  # several at once: 3 → 7 passes 6
    assert corr.table is None
    with pytest.raises(ValueError, match="refresh_every must be ≥ 1"):
        CellSubgoalCorrection(mlp(4, 4, 16), free_cells(), MAZE_SHAPE, refresh_every=0)


def test_the_buffer_transform_hands_out_corrected_batches_and_stores_nothing(tmp_path):
    from tensordict import TensorDict
    from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

    from hrlfd.modules.correction import SubgoalCorrection

    corr = CellSubgoalCorrection(_greedy_logits, free_cells(), MAZE_SHAPE)
    obs, actions, length = _segment(1, 5)
    rows = TensorDict(
        {
            "action": torch.tensor([[1.0, 1.0], [11.0, 6.0]]),  # inconsistent, then the best cell itself
            "obs_seq": obs.expand(2, -1, -1),
            "action_seq": actions.expand(2, -1),
            "length": length.expand(2, -1),
        },
        batch_size=[2],
    )
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(4), batch_size=2)
    rb.append_transform(SubgoalCorrection(corr.correct_batch))
    rb.extend(rows)
    batch = rb.sample()
    stored = rb.storage[batch["index"]]["action"]
    expected, chosen = corr.correct(stored, batch["obs_seq"], batch["action_seq"], batch["length"])
    torch.testing.assert_close(batch["action"], expected)
    assert torch.equal(batch["subgoal_kept"], chosen == 0)
    # the far, inconsistent subgoal is relabelled; the one that explains the actions is kept
    assert torch.equal(batch["subgoal_kept"], (stored == torch.tensor([11.0, 6.0])).all(-1))
    assert torch.equal(
        rb.storage[torch.arange(2)]["action"], rows["action"]
    )  # the storage keeps what was stored
    rb.dumps(tmp_path / "rb")
    assert not (tmp_path / "rb" / "transform.t").exists()  # no state of its own in a checkpoint
