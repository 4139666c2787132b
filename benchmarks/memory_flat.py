"""Memory of a long Maze run: RSS must stay flat once the buffers have filled.

Runs ``hrlfd train maze frames=N`` (default 1M frames, the recipe's defaults otherwise) in a subprocess and
reads the resident set size the run logs at every evaluation (``system.csv``, column ``rss_mb``). Reports RSS
at 30 % of the run, at the end, the maximum after 30 %, and the growth (target: < 5 %).

    python benchmarks/memory_flat.py [--frames 1000000] [--out benchmarks/out/memory] [key=value ...]
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
import time
from pathlib import Path


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=1_000_000)
    p.add_argument("--out", default="benchmarks/out/memory")
    p.add_argument("overrides", nargs="*")
    args = p.parse_args()
    out = Path(args.out)
    run_dir = out / f"run-{args.frames}"
    if not (run_dir / "curve.png").is_file():
        if run_dir.exists():
            import shutil

            shutil.rmtree(run_dir)
        cmd = [sys.executable, "-m", "hrlfd.cli", "train", "maze", f"frames={args.frames}", "logger=csv"]
        cmd += ["progress=false", f"run_dir={run_dir}", *args.overrides]
        t = time.perf_counter()
        res = subprocess.run(cmd, capture_output=True, text=True)
        print(f"run: exit {res.returncode} in {time.perf_counter() - t:.0f} s", flush=True)
        if res.returncode != 0:
            sys.exit(res.stderr[-2000:])
    rows = list(csv.DictReader((run_dir / "system.csv").read_text().splitlines()))
    frames = [int(r["frames"]) for r in rows]
    rss = [float(r["rss_mb"]) for r in rows]
    i30 = next(i for i, f in enumerate(frames) if f >= 0.3 * args.frames)
    growth = (rss[-1] - rss[i30]) / rss[i30]
    after = max(rss[i30:])
    result = {
        "frames": args.frames,
        "rss_mb_at_30pct": rss[i30],
        "rss_mb_at_end": rss[-1],
        "rss_mb_max_after_30pct": after,
        "growth_30_to_100pct": growth,
        "max_growth_after_30pct": (after - rss[i30]) / rss[i30],
        "peak_rss_mb": float(rows[-1]["peak_rss_mb"]),
        "checkpoint_mb": float(rows[-1]["checkpoint_mb"]),
        "checkpoint_s": float(rows[-1]["checkpoint_s"]),
        "wall_s": float(rows[-1]["wall_s"]),
    }
    (out / "memory.json").write_text(json.dumps(result, indent=2))
    for k, v in result.items():
        print(f"{k}: {v:.4g}" if isinstance(v, float) else f"{k}: {v}")
    print("PASS" if growth < 0.05 else "FAIL", "(growth < 5 % between 30 % and 100 % of the run)")


if __name__ == "__main__":
    main()
