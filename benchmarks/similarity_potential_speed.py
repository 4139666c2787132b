"""The similarity potential Φ at the Ant controller's shapes: one centred matmul over [features, actions]
(``hrlfd.modules.SimilarityPotential``) against the previous form (``torch.cdist`` of the features, squared, plus
a second ``cdist`` of the actions), forward and backward, and both against the exact exponent in float64.

Shapes: a batch of 128 (s, g, a) rows (30-d Ant states, φ = x, y, 8-d actions) against a demo of 500 rows with
coordinates up to ±20, where ``cdist``'s matmul path loses digits near the demo. Figures:
``docs/results/micro_benchmarks.md``.

    python benchmarks/similarity_potential_speed.py [--batch 128] [--demo 500] [--iters 300] [--reps 5]
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch

from hrlfd.modules.similarity import SimilarityPotential


def previous(pot: SimilarityPotential, s, g, a) -> torch.Tensor:
    """Φ as computed before: cdist then square, a second cdist for the actions."""
    x = pot.features(s, g)
    sq = torch.cdist(x, pot.demo_features).square()
    log_k = -0.5 * torch.cdist(a / pot.sigma_a, pot.demo_actions).square()
    return (-0.5 * sq + log_k).amax(-1).exp()


def exact(pot: SimilarityPotential, s, g, a) -> torch.Tensor:
    """Φ from float64 broadcast differences: no cancellation."""
    x = torch.cat([pot.features(s, g), a / pot.sigma_a], -1).double()
    d = torch.cat([pot.demo_features, pot.demo_actions], -1).double()
    return (-0.5 * (x[:, None] - d[None]).square().sum(-1)).amax(-1).exp()


def timed(fn, iters: int) -> float:
    t0 = time.perf_counter()
    for _ in range(iters):
        fn()
    return (time.perf_counter() - t0) / iters


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--batch", type=int, default=128)
    p.add_argument("--demo", type=int, default=500)
    p.add_argument("--iters", type=int, default=300)
    p.add_argument("--reps", type=int, default=5)
    args = p.parse_args()
    torch.set_num_threads(1)
    gen = torch.Generator().manual_seed(0)
    t = torch.linspace(0, 1, args.demo).unsqueeze(-1)
    demo_s = torch.cat([20 * t, 16 * t.sqrt(), torch.randn(args.demo, 28, generator=gen)], -1)
    demo_a = torch.rand(args.demo, 8, generator=gen) * 60 - 30
    demo_g = torch.randn(args.demo, 2, generator=gen) * 3
    pot = SimilarityPotential(
        demo_s, demo_g, demo_a, sigma_s=1.0, sigma_g=1.0, sigma_a=10.0, subgoal_weight=2.0
    )
    rows = torch.randint(0, args.demo, (args.batch,), generator=gen)
    s = demo_s[rows] + 0.05 * torch.randn(args.batch, 30, generator=gen)  # near the demo: Φ not ≈ 0
    g = demo_g[rows] + 0.05 * torch.randn(args.batch, 2, generator=gen)
    a = (demo_a[rows] + 0.5 * torch.randn(args.batch, 8, generator=gen)).requires_grad_()

    truth = exact(pot, s, g, a.detach())
    err_new = (pot(s, g, a).double() - truth).abs().max().item()
    err_old = (previous(pot, s, g, a).double() - truth).abs().max().item()

    def step(fn):
        def run():
            a.grad = None
            fn(pot, s, g, a).sum().backward()

        return run

    new_t, old_t = [], []
    for _ in range(args.reps):  # interleaved, so both see the same machine state
        new_t.append(timed(step(lambda p_, *x: p_(*x)), args.iters))
        old_t.append(timed(step(previous), args.iters))
    new_ms, old_ms = statistics.median(new_t) * 1e3, statistics.median(old_t) * 1e3
    print(f"batch {args.batch} x demo {args.demo}, forward + backward, median of {args.reps} x {args.iters}")
    print(
        f"previous (cdist, squared; second cdist for actions): {old_ms:.3f} ms, max |Φ − exact| {err_old:.2e}"
    )
    print(
        f"one centred matmul:                                  {new_ms:.3f} ms, max |Φ − exact| {err_new:.2e}"
    )
    print(f"speed-up {old_ms / new_ms:.2f}x")


if __name__ == "__main__":
    main()
