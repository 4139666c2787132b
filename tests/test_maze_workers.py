"""Weight sync to the Maze's collector workers: the manager, ψ (inside the exploration filter), the manager's
exploration mode and the controller all reach every worker process."""

import functools

import pytest
import torch
from torch import nn

import hrlfd.recipes.hrl_discrete as maze
from hrlfd.config import parse_config
from hrlfd.training import close_collector, make_collector


def _last_linear(net: nn.Module) -> nn.Linear:
    return [m for m in net.modules() if isinstance(m, nn.Linear)][-1]


@pytest.mark.parametrize("backend", ["local", "ray"])
def test_every_worker_runs_the_trainers_weights_and_mode(backend):
    """Local worker processes (MultiSyncCollector) and Ray's remote collectors (RayCollector) alike."""
    cfg = parse_config(
        maze.Config,
        ["algo=hrac", "demo=null", "num_workers=2", "ctrl_layout=batch", "rollout_len=10", "hidden=16"],
    )
    agent = maze.make_agent(cfg, torch.device("cpu"))
    agent.gate.set_mode("uniform")
    env_fn = functools.partial(maze.make_env, cfg, cfg.num_envs, cfg.seed)
    collector = make_collector(
        env_fn,
        agent.policy,
        frames_per_batch=cfg.frames_per_batch,
        total_frames=2000,
        num_workers=cfg.num_workers,
        seed=cfg.seed,
        backend=backend,
    )
    try:
        it = iter(collector)
        first = next(it)
        assert first.shape == (2, cfg.num_envs, 10)
        with torch.no_grad():
            # the manager proposes σ(1)·(13, 17) everywhere; ψ puts every candidate far from φ(s), so the noisy
            # mode's filter rejects all 20 and falls back to that noise-free proposal; the controller picks 2
            manager_out = _last_linear(agent.manager.module)
            manager_out.weight.zero_()
            manager_out.bias.fill_(1.0)
            for p in agent.psi.parameters():
                p.mul_(1e4)
            ctrl_out = _last_linear(agent.ctrl_net)
            ctrl_out.weight.zero_()
            ctrl_out.bias.copy_(torch.tensor([0.0, 0.0, 60.0, 0.0]))
        agent.gate.set_mode("noisy")
        collector.update_policy_weights_()
        batch = next(it)
        replan = batch["replan"].squeeze(-1)
        assert replan.sum() >= 2 * cfg.num_envs  # each worker's envs proposed anew
        expected = torch.sigmoid(torch.tensor(1.0)) * torch.tensor([13.0, 17.0])
        torch.testing.assert_close(batch["subgoal"][replan], expected.expand(int(replan.sum()), 2))
        assert (batch["action"] == 2).all()
    finally:
        close_collector(collector)
        schemes = getattr(collector, "_weight_sync_schemes", None) or {}
        assert all(getattr(s, "_is_shutdown", True) for s in schemes.values())  # none left to __del__ at exit
        if backend == "ray":
            import ray

            ray.shutdown()
