"""Weight sync to the Maze's collector workers: the manager, ψ (inside the exploration filter), the manager's
exploration mode and the controller all reach every worker process; Ray's remote collectors carry from ψ's
exploration phase into the main phase; a phase kept open stops before its collector's iterator shuts it down; and
how the workers start (a fork server that has imported the run, or spawned) does not change what they collect."""

import functools
import sys

import pytest
import torch
from torch import nn

import hrlfd.recipes.hrl_discrete as maze
from hrlfd.config import parse_config
from hrlfd.envs.maze import MAZE_START
from hrlfd.run.state import run_phase
from hrlfd.training import carry_into_phase, close_collector, make_collector


def _last_linear(net: nn.Module) -> nn.Linear:
    return [m for m in net.modules() if isinstance(m, nn.Linear)][-1]


@pytest.fixture(scope="module")
def ray_runtime():
    """One local Ray for the module's Ray tests, started as :func:`~hrlfd.training.make_collector` starts it: a
    ``RayCollector`` that finds Ray running neither starts nor stops it, so the tests share one start."""
    import ray

    from hrlfd.training import ray_init_config

    ray.init(**ray_init_config())
    yield
    ray.shutdown()


@pytest.mark.parametrize("backend", ["local", "ray"])
def test_every_worker_runs_the_trainers_weights_and_mode(backend, request):
    """Local worker processes (MultiSyncCollector) and Ray's remote collectors (RayCollector) alike; the envs run
    ψ's exploration phase (random starts). The Ray collector then carries its actors into the main phase."""
    if backend == "ray":
        request.getfixturevalue("ray_runtime")
    cfg = parse_config(
        maze.Config,
        ["algo=hrac", "demo=null", "num_workers=2", "ctrl_layout=batch", "rollout_len=10", "hidden=16"],
    )
    agent = maze.make_agent(cfg, torch.device("cpu"))
    agent.gate.set_mode("uniform")
    env_fn = functools.partial(maze.make_env, cfg, cfg.num_envs, cfg.seed, pretrain=True)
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
        start = torch.tensor(MAZE_START, dtype=torch.float32)
        assert not (first["observation"][:, :, 0] == start).all(-1).all()  # random starts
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
        if backend == "ray":
            ids_before = batch["collector", "traj_ids"].flatten(1).amax(1)
            carry_into_phase(
                collector, frames=first.numel(), seed=cfg.seed, env_call="base_env.set_exploration", on=False
            )
            collector.update_policy_weights_()
            # its iterator ends at the new total (list() would ask the RayCollector for a len it lacks)
            main = [b for b in collector]
            assert len(main) == 1 and main[0].shape == (2, cfg.num_envs, 10)
            assert (main[0]["observation"][:, :, 0] == start).all()  # the task's start: the envs switched
            assert (main[0]["collector", "traj_ids"][:, :, 0] > ids_before[:, None]).all()  # fresh episodes
            assert (main[0]["action"] == 2).all()  # the same actors, the weights they were sent
    finally:
        close_collector(collector)
        schemes = getattr(collector, "_weight_sync_schemes", None) or {}
        assert all(getattr(s, "_is_shutdown", True) for s in schemes.values())  # none left to __del__ at exit


def test_a_ray_run_starts_one_collector_and_carries_it_into_the_main_phase(
    tmp_path, monkeypatch, ray_runtime
):
    """``collector=ray``: ψ's exploration phase builds the run's only collector; the main phase continues it."""
    import csv

    from conftest import TINY_MAZE

    from hrlfd.cli import main as cli

    built, carried = [], []
    make, carry = maze.make_collector, maze.carry_into_phase
    monkeypatch.setattr(
        maze, "make_collector", lambda *a, **k: built.append(k["total_frames"]) or make(*a, **k)
    )
    monkeypatch.setattr(maze, "carry_into_phase", lambda c, **k: carried.append(k["frames"]) or carry(c, **k))
    run_dir = tmp_path / "run"
    argv = [*TINY_MAZE, "frames=1600", "num_workers=2", "collector=ray", "logger=csv", f"run_dir={run_dir}"]
    assert cli(["train", "maze", *argv]) == 0
    assert built == [800] and carried == [800]  # 5 batches of 2 workers × 80 frames in each phase
    with (run_dir / "metrics.csv").open(newline="") as f:
        assert [int(r["frames"]) for r in csv.DictReader(f)][-1] == 1600


class _RayLikeCollector:
    """Counts frames as ``RayCollector`` does, and shuts itself down when its iterator passes the last batch."""

    def __init__(self, total: int, per_batch: int) -> None:
        self.total_frames, self.per_batch, self.collected_frames, self.shut = total, per_batch, 0, False

    def __iter__(self):
        while self.collected_frames < self.total_frames:
            self.collected_frames += self.per_batch
            yield torch.zeros(self.per_batch)
        self.shut = True

    def shutdown(self) -> None:
        self.shut = True

    def update_policy_weights_(self) -> None:
        pass


@pytest.mark.parametrize("keep_open", [True, False])
def test_a_phase_kept_open_ends_at_its_last_batch(keep_open):
    boundaries = []
    recipe = type("R", (), {"_boundary": lambda self, c: boundaries.append(c.collected_frames)})()
    collector = _RayLikeCollector(total=250, per_batch=100)
    batches = []
    run_phase(recipe, collector, batches.append, keep_open=keep_open)
    assert len(batches) == 3 and boundaries == [100, 200, 300]
    assert collector.shut is not keep_open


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


def test_a_fork_server_context_preloads_its_modules_and_spawns_without_a_fork_server(monkeypatch):
    """The sweep's trials start from :func:`fork_server_context`: a fork server importing the given modules, or
    ``spawn`` on a platform without one."""
    import multiprocessing as mp
    from multiprocessing import forkserver

    from hrlfd.run import workers

    before = list(getattr(forkserver._forkserver, "_preload_modules", []))
    method = mp.get_start_method(allow_none=True)
    try:
        ctx = workers.fork_server_context(["torch", "hrlfd.cli"])
        assert ctx.get_start_method() == "forkserver"
        assert forkserver._forkserver._preload_modules == ["torch", "hrlfd.cli"]
        monkeypatch.setattr(workers, "has_fork_server", lambda: False)
        assert workers.fork_server_context(["torch"]).get_start_method() == "spawn"
        assert mp.get_start_method(allow_none=True) == method  # a context: the global start method is kept
    finally:
        mp.set_forkserver_preload(before)
