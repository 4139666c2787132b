"""Weight sync to the Maze's collector workers: the manager, ψ (inside the exploration filter), the manager's
exploration mode and the controller all reach every worker process; and how the workers start (a fork server
that has imported the run, or spawned) does not change what they collect."""

import functools
import sys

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


def _two_batches(cfg, start: str, monkeypatch) -> list:
    import multiprocessing as mp

    import hrlfd.run.workers as workers

    if start == "spawn":  # the start method TorchRL sets on import, kept
        monkeypatch.setattr(workers, "start_workers_from_forkserver", lambda: mp.get_start_method())
        mp.set_start_method("spawn", force=True)
    torch.manual_seed(0)
    agent = maze.make_agent(cfg, torch.device("cpu"))
    env_fn = functools.partial(maze.make_env, cfg, cfg.num_envs, cfg.seed)
    collector = make_collector(
        env_fn, agent.policy, frames_per_batch=cfg.frames_per_batch, total_frames=1600, num_workers=1, seed=3
    )
    try:
        assert mp.get_start_method() == start
        return [b.clone() for b, _ in zip(collector, range(2))]
    finally:
        close_collector(collector)


def test_workers_collect_the_same_batches_whichever_way_they_start(monkeypatch):
    """A fork-server worker (the default) returns bit for bit what a spawned one returns: same seeds, weights
    and transitions."""
    import multiprocessing as mp

    before = mp.get_start_method(allow_none=True)
    cfg = parse_config(maze.Config, ["algo=hrac", "demo=null", "rollout_len=10", "hidden=16"])
    try:
        with monkeypatch.context() as m:
            spawned = _two_batches(cfg, "spawn", m)
        forked = _two_batches(cfg, "forkserver", monkeypatch)
    finally:
        mp.set_start_method(before, force=True)
    for a, b in zip(spawned, forked, strict=True):
        assert set(a.keys(True, True)) == set(b.keys(True, True))
        for key in a.keys(True, True):
            torch.testing.assert_close(a[key], b[key], rtol=0, atol=0, msg=str(key))
    assert not (spawned[0]["action"] == spawned[1]["action"]).all()  # two different batches were compared


def test_the_fork_server_preloads_the_run_and_keeps_a_callers_fork():
    import multiprocessing as mp

    from hrlfd.run.workers import preload_modules, start_workers_from_forkserver

    before = mp.get_start_method(allow_none=True)
    try:
        mp.set_start_method("spawn", force=True)
        assert start_workers_from_forkserver() == "forkserver" == mp.get_start_method()
        loaded = preload_modules()
        assert loaded[:3] == ["torch", "tensordict", "torchrl"] and "hrlfd.recipes.hrl_discrete" in loaded
        assert all(m in sys.modules for m in loaded)
        mp.set_start_method("fork", force=True)
        assert start_workers_from_forkserver() == "fork" == mp.get_start_method()
    finally:
        mp.set_start_method(before, force=True)
