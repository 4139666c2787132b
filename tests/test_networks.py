import pytest
import torch
from torch import nn

from hrlfd.config import parse_config
from hrlfd.modules.networks import ScaledInput


class _Cat(nn.Module):
    def forward(self, *xs):
        return torch.cat(xs, -1)


def test_scaled_input_scales_and_offsets_the_goal():
    s, g, a = torch.tensor([[4.0, 6.0]]), torch.tensor([[6.0, 2.0]]), torch.tensor([[9.0]])
    out = ScaledInput(_Cat(), torch.tensor([2.0, 2.0]), 2, goal_offset=True)(s, g, a)
    assert out.tolist() == [[2.0, 3.0, 1.0, -2.0, 9.0]]  # s/2, (g − s)/2, action untouched
    assert ScaledInput(_Cat(), 2.0, 1)(s, g).tolist() == [[2.0, 3.0, 6.0, 2.0]]
    needs_both = r"goal_offset needs the \(observation, subgoal\) inputs to be scaled"
    with pytest.raises(ValueError, match=needs_both):
        ScaledInput(_Cat(), 1.0, 1, goal_offset=True)
    # first=1: only the subgoal of (s, g, a) is divided (Meta-World's g/σ)
    assert ScaledInput(_Cat(), 2.0, 1, first=1)(s, g, a).tolist() == [[4.0, 6.0, 3.0, 1.0, 9.0]]
    with pytest.raises(ValueError, match=needs_both):
        ScaledInput(_Cat(), 1.0, 2, goal_offset=True, first=1)


def test_maze_agent_uses_raw_inputs_unless_asked():
    from hrlfd.recipes import hrl_discrete as maze

    raw = maze.make_agent(parse_config(maze.Config, ["algo=hrac", "demo=null"]), torch.device("cpu"))
    assert not any(isinstance(m, ScaledInput) for m in raw.controller.modules())
    opt = maze.make_agent(
        parse_config(maze.Config, ["algo=hrac", "demo=null", "scaled_inputs=true", "ctrl_goal_offset=true"]),
        torch.device("cpu"),
    )
    assert any(isinstance(m, ScaledInput) and m.goal_offset for m in opt.controller.modules())


def test_layer_norm_mlp_bounds_what_it_extrapolates():
    from hrlfd.modules.networks import mlp

    torch.manual_seed(0)
    plain, normed = mlp(6, 1, hidden=16), mlp(6, 1, hidden=16, layer_norm=True)
    assert not any(isinstance(m, nn.LayerNorm) for m in plain.modules())
    norms = [m for m in normed.modules() if isinstance(m, nn.LayerNorm)]
    assert [n.normalized_shape for n in norms] == [(16,), (16,)]  # one per hidden layer, before its ReLU
    x = torch.randn(64, 6)
    # LayerNorm output has norm √h (unit affine at init), so |Q| ≤ ‖w_last‖·√h + |b| however far x goes
    last = normed[-1]
    bound = last.weight.norm().item() * 16**0.5 + last.bias.abs().item()
    far = x * 1e6
    assert normed(far).abs().max().item() <= bound + 1e-4
    assert plain(far).abs().max().item() > 1e3  # a plain ReLU MLP grows linearly with its input
