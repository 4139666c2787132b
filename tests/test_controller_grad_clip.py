"""``ctrl_max_grad_norm``: the A2C controller's step clips its gradient's global L2 norm (off, HRAC's, by default)."""

from __future__ import annotations

import pytest
import torch

from hrlfd.training import optimizer_step


def _step(max_grad_norm: float) -> tuple[torch.Tensor, torch.Tensor]:
    """One SGD(lr=1) step on 0.5·|w − t|² from w = 0: the step is the gradient itself, −(w − t) = t."""
    w = torch.nn.Parameter(torch.zeros(4))
    target = torch.tensor([3.0, -4.0, 0.0, 12.0])  # gradient norm 13
    opt = torch.optim.SGD([w], lr=1.0)
    loss = 0.5 * (w - target).pow(2).sum()
    optimizer_step(opt, loss, [w], "test loss", "a test", max_grad_norm)
    return w.detach(), target


def test_no_clipping_by_default_and_below_the_norm():
    for max_norm in (0.0, 13.5):
        step, target = _step(max_norm)
        assert torch.equal(step, target)


def test_a_larger_gradient_is_scaled_to_the_norm_keeping_its_direction():
    step, target = _step(1.3)
    assert step.norm().item() == pytest.approx(1.3, rel=1e-5)
    assert torch.allclose(step, target / 10, rtol=1e-5)


def test_the_maze_recipe_clips_every_controller_step_and_only_those(tmp_path, monkeypatch):
    from conftest import TINY_MAZE

    from hrlfd.cli import main

    clipped = []
    clip = torch.nn.utils.clip_grad_norm_

    def recording(params, max_norm, *args, **kwargs):
        params = list(params)
        norm = clip(params, max_norm, *args, **kwargs)
        after = torch.linalg.vector_norm(torch.stack([p.grad.norm() for p in params if p.grad is not None]))
        clipped.append((max_norm, norm.item(), after.item(), sum(p.numel() for p in params)))
        return norm

    monkeypatch.setattr(torch.nn.utils, "clip_grad_norm_", recording)
    argv = [
        *TINY_MAZE,
        "frames=1600",
        "ctrl_max_grad_norm=0.05",
        "logger=none",
        f"run_dir={tmp_path / 'run'}",
    ]
    assert main(["train", "maze", *argv]) == 0
    assert clipped, "no controller step was clipped"
    from hrlfd.agents.discrete import make_agent
    from hrlfd.registry import build_config

    agent = make_agent(build_config("maze", argv), torch.device("cpu"))
    controller_size = sum(p.numel() for m in (agent.ctrl_net, agent.ctrl_critic) for p in m.parameters())
    assert {c[0] for c in clipped} == {0.05} and {c[3] for c in clipped} == {controller_size}
    assert any(norm > 0.05 for _, norm, _, _ in clipped)  # the clip acted
    assert all(after <= 0.05 * (1 + 1e-4) for _, _, after, _ in clipped)
