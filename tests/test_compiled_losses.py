"""``compile=`` / ``cudagraphs=``: which functions are compiled and how, the refusals, and (on a CUDA machine) a
CUDA-graph run that gives the eager run's numbers. The CPU equality of a whole compiled run is measured by
``benchmarks/compiled_run_equality.py`` (a minute of compilation, too slow for the suite)."""

import pytest
import torch

from hrlfd.agents.continuous import make_agent, make_losses
from hrlfd.cli import main
from hrlfd.errors import HrlfdError
from hrlfd.registry import build_config
from hrlfd.run.compiled import compile_losses

TINY = ["algo=hrac", "demo=null", "hidden=16", "device=cpu"]


def recorded_compiles(monkeypatch) -> list[tuple[str, str | None]]:
    calls = []

    def fake_compile(fn, mode=None):
        calls.append((fn.__func__.__name__, type(fn.__self__).__name__, mode))
        return fn

    monkeypatch.setattr(torch, "compile", fake_compile)
    return calls


def test_compile_replaces_both_levels_value_and_actor_losses(monkeypatch):
    calls = recorded_compiles(monkeypatch)
    cfg = build_config("ant_maze", [*TINY, "compile=true"])
    losses = make_losses(cfg, make_agent(cfg, torch.device("cpu")), None, torch.device("cpu"))
    assert calls == [
        ("value_loss", "ManagerLoss", None),
        ("actor_loss", "ManagerLoss", None),
        ("value_loss", "ControllerTD3Loss", None),
        ("actor_loss", "ControllerTD3Loss", None),
    ]
    assert (
        losses.manager.value_loss.__func__ is type(losses.manager).value_loss
    )  # the (fake) compiled function
    assert torch._inductor.config.fallback_random  # eager's random stream for the target noise


def test_eager_by_default(monkeypatch):
    calls = recorded_compiles(monkeypatch)
    cfg = build_config("ant_maze", TINY)
    make_losses(cfg, make_agent(cfg, torch.device("cpu")), None, torch.device("cpu"))
    assert calls == [] and not cfg.compile and not cfg.cudagraphs


def test_cudagraphs_compile_in_reduce_overhead_mode_and_open_a_step_per_update(monkeypatch):
    calls = recorded_compiles(monkeypatch)
    steps = []
    monkeypatch.setattr(torch.compiler, "cudagraph_mark_step_begin", lambda: steps.append(1))
    cfg = build_config("ant_maze", TINY)
    losses = make_losses(cfg, make_agent(cfg, torch.device("cpu")), None, torch.device("cpu"))
    compile_losses([losses.controller], torch.device("cuda"), cudagraphs=True)  # a name; no CUDA is touched
    assert calls == [
        ("value_loss", "ControllerTD3Loss", "reduce-overhead"),
        ("actor_loss", "ControllerTD3Loss", "reduce-overhead"),
    ]
    batch = make_batch(cfg)
    losses.controller.value_loss(batch)
    losses.controller.actor_loss(batch)
    assert steps == [1]  # one new step per value_loss call, none for the actor's


def make_batch(cfg):
    from tensordict import TensorDict

    task, n = cfg.task, 4
    obs = torch.randn(n, task.obs_dim)
    return TensorDict(
        {
            "observation": obs,
            "subgoal": torch.randn(n, task.goal_dim),
            "action": torch.rand(n, task.action_dim) * 2 - 1,
            "next": {
                "observation": torch.randn(n, task.obs_dim),
                "subgoal": torch.randn(n, task.goal_dim),
                "intrinsic_reward": torch.randn(n, 1),
                "terminated": torch.zeros(n, 1, dtype=torch.bool),
                "done": torch.zeros(n, 1, dtype=torch.bool),
                "replan": torch.zeros(n, 1, dtype=torch.bool),
            },
        },
        [n],
    )


def test_cudagraphs_without_cuda_is_refused_in_one_line(capsys):
    with pytest.raises(HrlfdError, match="cudagraphs=true needs a CUDA device; the run's device is cpu"):
        compile_losses([], torch.device("cpu"), cudagraphs=True)
    assert main(["train", "ant_maze", *TINY, "cudagraphs=true"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["hrlfd: error: cudagraphs=true needs a CUDA device; device=cpu has none"]


@pytest.mark.skipif(torch.cuda.is_available(), reason="device=auto finds a GPU here")
def test_cudagraphs_with_device_auto_and_no_gpu_is_refused_before_the_run_dir(tmp_path, capsys):
    run_dir = tmp_path / "run"
    argv = [
        "train",
        "ant_maze",
        "algo=hrac",
        "demo=null",
        "device=auto",
        "cudagraphs=true",
        f"run_dir={run_dir}",
    ]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["hrlfd: error: cudagraphs=true needs a CUDA device; device=auto resolved to cpu"]
    assert not run_dir.exists()


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_a_cuda_graph_run_gives_the_eager_runs_numbers(tmp_path):
    import csv

    from conftest import TINY_ANT

    base = [*(a for a in TINY_ANT if not a.startswith("device=")), "algo=hrac", "demo=null", "logger=csv"]
    runs = {}
    for name, extra in (("eager", []), ("graphs", ["cudagraphs=true"])):
        assert main(["train", "ant_maze", *base, "device=cuda", *extra, f"run_dir={tmp_path / name}"]) == 0
        with (tmp_path / name / "metrics.csv").open() as f:
            runs[name] = list(csv.DictReader(f))
    assert [r["frames"] for r in runs["eager"]] == [r["frames"] for r in runs["graphs"]]
    for a, b in zip(runs["eager"], runs["graphs"]):
        for key in ("loss_controller_critic", "loss_manager_critic", "eval_reward"):
            assert float(a[key]) == pytest.approx(float(b[key]), rel=1e-3, abs=1e-5)
