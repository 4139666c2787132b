"""What every recipe's training loop shares: ψ training passes, Adam, the collectors (fresh or continuing a
checkpoint's) and the update steps of both levels (checked finite by :mod:`hrlfd.numerics`)."""

from __future__ import annotations

import math
from collections.abc import Callable

import torch
from torchrl.envs import EnvBase

from hrlfd.checkpoint import is_ray_collector, load_collector_state, set_rng_state
from hrlfd.data.adjacency import AdjacencyGraph
from hrlfd.numerics import check_grads, check_loss


def train_adjacency(
    losses, opt, graph: AdjacencyGraph, epochs: int, batch_size: int, device, max_pairs: int | None = None
) -> float:
    """``epochs`` passes of the contrastive loss over the labelled cell pairs; returns the last epoch's mean.

    Every pair in every epoch (HRAC) by default; with ``max_pairs``, each epoch takes a fresh uniform sample of
    that many pairs without replacement (for 3-D goal spaces, where n cells give n(n−1)/2 pairs: 1.1M at HRAC's
    1500-cell capacity, ≈ 8 minutes per round on one core).
    """
    pairs = graph.pairs().to(device)
    a, b, label = pairs["cell_a"], pairs["cell_b"], pairs["label"]
    n = label.shape[0]
    if n == 0:
        return float("nan")
    per_epoch = n if max_pairs is None else min(n, max_pairs)
    for _ in range(epochs):
        perm = torch.randperm(n, device=device)[:per_epoch]
        total = torch.zeros((), device=device)
        for start in range(0, per_epoch, batch_size):
            idx = perm[start : start + batch_size]
            loss, _ = losses.adjacency.contrastive(a[idx], b[idx], label[idx])
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            total += loss.detach()
    mean = total.item() / math.ceil(per_epoch / batch_size)
    graph.states_since_training = 0
    return mean


def adam(params, lr: float, weight_decay: float = 0.0) -> torch.optim.Adam:
    """``torch.optim.Adam`` with the fused kernel: the same update rule, one kernel for all parameters, so a step on
    these small MLPs, which every update takes, costs a fraction of the default's (timings:
    ``docs/results/micro_benchmarks.md``)."""
    return torch.optim.Adam(params, lr=lr, weight_decay=weight_decay, fused=True)


def ray_init_config(address: str | None = None) -> dict:
    """The ``ray.init`` keywords of a Ray collector's runtime (TorchRL's ``DEFAULT_RAY_INIT_CONFIG`` without the
    dashboard, at ``address`` or local); sets ``RAY_worker_niceness=0`` unless set, as Ray's default 15 starves the
    envs under load."""
    import os

    from torchrl.collectors.distributed.ray import DEFAULT_RAY_INIT_CONFIG

    os.environ.setdefault("RAY_worker_niceness", "0")
    return {**DEFAULT_RAY_INIT_CONFIG, "address": address, "include_dashboard": False}


def make_collector(
    env_fn: Callable[[], EnvBase],
    policy,
    *,
    frames_per_batch: int,
    total_frames: int,
    num_workers: int,
    seed: int,
    backend: str = "local",
    ray_address: str | None = None,
    **device_kwargs,
):
    """TorchRL's ``Collector`` on ``env_fn()`` in this process (its carrier and env state checkpoint exactly), or
    with ``num_workers > 0`` a ``MultiSyncCollector`` over that many processes, batches stacked
    ``[workers, envs, T]``, ``frames_per_batch`` per worker, started from a fork server that has imported this
    process's modules (:mod:`hrlfd.run.workers`). ``set_seed`` gives every worker its own env, torch and
    NumPy seeds; ``update_policy_weights_`` ships every parameter and buffer of ``policy`` (both levels, the
    manager's mode) to the workers.

    ``backend="ray"``: TorchRL's ``RayCollector`` with ``num_workers`` remote ``Collector`` actors (one CPU each,
    on the cluster at ``ray_address``, or on a local Ray it starts), synchronous, batches stacked the same way;
    its weights travel by TorchRL's ``RayWeightSyncScheme``; :func:`carry_into_phase` takes it into a run's next
    phase."""
    from torchrl.collectors import Collector, MultiSyncCollector

    if backend == "ray":
        from torchrl.collectors.distributed import RayCollector

        collector = RayCollector(
            [env_fn] * num_workers,
            policy,
            frames_per_batch=frames_per_batch * num_workers,
            total_frames=total_frames,
            sync=True,
            collector_class=Collector,
            collector_kwargs=[{"auto_register_policy_transforms": False} for _ in range(num_workers)],
            remote_configs={"num_cpus": 1},
            ray_init_config=ray_init_config(ray_address),
            **device_kwargs,
        )
        collector.set_seed(seed)
        collector.update_policy_weights_()  # the remote copies start from the trainer's weights and modes
        return collector
    if num_workers > 0:
        from hrlfd.run.workers import start_workers_from_forkserver

        start_workers_from_forkserver()
        collector = MultiSyncCollector(
            [env_fn] * num_workers,
            policy,
            frames_per_batch=frames_per_batch * num_workers,
            total_frames=total_frames,
            cat_results="stack",
            **device_kwargs,
        )
        collector.set_seed(seed)
        return collector
    return Collector(
        env_fn(),
        policy,
        frames_per_batch=frames_per_batch,
        total_frames=total_frames,
        auto_register_policy_transforms=False,
        **device_kwargs,
    )


def carry_into_phase(collector, *, frames: int, seed: int, env_call: str, **kwargs):
    """A ``RayCollector``'s remote actors carried into the run's next phase, in place of a new collector.

    Starting a ``RayCollector`` creates remote actors that import torch, TorchRL and the recipe, then join
    TorchRL's weight-sync process group (seconds per start: ``docs/results/micro_benchmarks.md``). Here each remote
    collector's env calls its method ``env_call`` with ``kwargs`` (the phase's switch), the envs are reseeded with
    ``seed`` as a new collector's ``set_seed`` would, and reset (fresh episodes and trajectory ids); the collector
    then allows ``frames`` more frames. The caller sends the policy's weights before the first batch.
    """
    if not is_ray_collector(collector):
        raise TypeError(f"only a RayCollector is carried into a phase, got {type(collector).__name__}")
    n = collector.num_collectors
    collector.map_fn(f"env.{env_call}", list_of_kwargs=[kwargs] * n)
    collector.set_seed(seed)
    collector.map_fn("reset")
    collector.total_frames = collector.collected_frames + frames
    return collector


def close_collector(collector) -> None:
    """``collector.shutdown()``, then its weight-sync schemes' own shutdown while the interpreter still runs:
    TorchRL 0.14's ``SharedMemWeightSyncScheme`` left to its ``__del__`` at exit starts a queue thread during
    finalization and hangs the process after a run with worker processes."""
    collector.shutdown()
    for scheme in (getattr(collector, "_weight_sync_schemes", None) or {}).values():
        scheme.shutdown()


def resumed_collector(build, total: int, seed: int, done: int, saved: dict | None):
    """The collector ``build(total, seed)`` returns, continuing ``saved`` (a checkpoint's ``collector`` entry).

    An exact entry (single process) restores the collector's carrier and env state, then the RNG state of the
    checkpoint, because building a collector runs the policy once (spec inference) and draws from the global
    RNG. An inexact one (worker processes, or an extended run) restarts the in-flight episodes: the remaining
    ``total − done`` frames on env seeds ``seed + done``, so no seed is reused.
    """
    exact = saved is not None and saved.get("exact")
    if saved is not None and not exact:
        total, seed = total - done, seed + done
    collector = build(total, seed)
    if exact:
        load_collector_state(collector, saved)
        set_rng_state(saved["rng"])
    return collector


def manager_td3_step(losses, opts, batch, q_weight: float | None, tau: float, where: str) -> dict[str, float]:
    """One critic step, one actor step with the −Q term weighted by ``q_weight`` (None: no actor step), and the
    target networks' Polyak step; returns the logged terms (each checked finite)."""
    man = losses.manager
    q_loss, q_meta = man.value_loss(batch)
    if "td_error" in q_meta:  # a prioritized batch: |δ| for its buffer (ForgER)
        batch.set("td_error", q_meta.pop("td_error"))
    out = {"loss_manager_critic": check_loss("loss_manager_critic", q_loss.item(), where)}
    for name in ("reachability_hinge", "manager_shaping_reward"):  # terms of the critic's target, when on
        if name in q_meta:
            out[name] = check_loss(name, q_meta[name].item(), where)
    opts["man_critic"].zero_grad(set_to_none=True)
    q_loss.backward()
    check_grads("loss_manager_critic", man.critic_parameters(), where)
    opts["man_critic"].step()
    if q_weight is not None:
        a_loss, meta = man.actor_loss(batch, q_weight)
        values = torch.stack([a_loss.detach(), meta["adjacency_hinge"], meta["reachability_hinge"]]).tolist()
        for name, v in zip(("loss_manager_actor", "adjacency_hinge", "reachability_hinge"), values):
            out.setdefault(name, check_loss(name, v, where))
        if "loss_bc" in meta:
            out["loss_manager_bc"] = check_loss("loss_manager_bc", meta["loss_bc"].item(), where)
        opts["man_actor"].zero_grad(set_to_none=True)
        a_loss.backward()
        check_grads("loss_manager_actor", man.actor_parameters(), where)
        opts["man_actor"].step()
    man.update_targets(tau)
    return out


_A2C_TERMS = ("loss_objective", "loss_critic", "loss_entropy", "shaping_reward", "demo_potential", "entropy")


def controller_a2c_step(losses, opts, batch, where: str, max_grad_norm: float = 0.0) -> dict[str, float]:
    """One A2C step of the discrete controller; returns the logged terms (each checked finite). ``max_grad_norm``
    > 0 clips the step's gradient to that global L2 norm (``torch.nn.utils.clip_grad_norm_``, as A2C
    implementations commonly do; HRAC does not)."""
    out = losses.controller(batch)
    loss = out["loss_objective"] + out["loss_critic"] + out["loss_entropy"]
    terms = _A2C_TERMS + (("loss_bc",) if "loss_bc" in out.keys() else ())
    values = dict(zip(terms, torch.stack([out[k].detach() for k in terms]).tolist()))
    for name in terms:
        check_loss(name, values[name], where)
    if "loss_bc" in values:  # ForgER's imitation term on the demo rows
        loss = loss + out["loss_bc"]
    optimizer_step(
        opts["controller"], loss, losses.controller.parameters(), "controller loss", where, max_grad_norm
    )
    logged = {
        "loss_controller": values["loss_objective"] + values["loss_critic"] + values["loss_entropy"],
        "shaping_reward": values["shaping_reward"],
        "demo_potential": values["demo_potential"],
        "entropy": values["entropy"],
    }
    if "loss_bc" in values:
        logged["loss_controller_bc"] = values["loss_bc"]
    return logged


def optimizer_step(
    opt: torch.optim.Optimizer, loss: torch.Tensor, params, name: str, where: str, max_grad_norm: float = 0.0
) -> None:
    """Backward ``loss``, check its gradients finite (:func:`hrlfd.numerics.check_grads`), clip their global norm
    to ``max_grad_norm`` where it is > 0, step ``opt``."""
    params = list(params)
    opt.zero_grad(set_to_none=True)
    loss.backward()
    check_grads(name, params, where)
    if max_grad_norm > 0:
        torch.nn.utils.clip_grad_norm_(params, max_grad_norm)
    opt.step()


_TD3_TERMS = (
    "loss_controller_critic",
    "loss_controller_actor",
    "shaping_reward",
    "demo_potential",
    "controller_q",
)


def controller_td3_step(losses, opts, batch, tau: float, where: str) -> dict[str, float]:
    """One TD3 iteration of the continuous controller: critic step, actor step (no delay), Polyak ``tau``;
    returns the logged terms (each checked finite)."""
    ctrl = losses.controller
    q_loss, meta = ctrl.value_loss(batch)
    if "td_error" in meta:  # a prioritized batch: |δ| for its buffer (ForgER)
        batch.set("td_error", meta.pop("td_error"))
    optimizer_step(opts["ctrl_critic"], q_loss, ctrl.critic_parameters(), "loss_controller_critic", where)
    a_loss, a_meta = ctrl.actor_loss(batch)
    optimizer_step(opts["ctrl_actor"], a_loss, ctrl.actor_parameters(), "loss_controller_actor", where)
    ctrl.update_targets(tau)
    values = torch.stack(
        [q_loss.detach(), a_loss.detach(), meta["shaping_reward"], meta["demo_potential"], meta["pred_value"]]
    )
    out = {n: check_loss(n, v, where) for n, v in zip(_TD3_TERMS, values.tolist())}
    if "loss_bc" in a_meta:
        out["loss_controller_bc"] = check_loss("loss_controller_bc", a_meta["loss_bc"].item(), where)
    return out
