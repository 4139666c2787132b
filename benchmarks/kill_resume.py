"""Kill and resume: N Maze runs, each SIGKILLed at a random moment and resumed, against uninterrupted twins.

For every seed: an uninterrupted reference run; then the same run killed with SIGKILL after a random fraction of
the reference's wall time and continued with ``hrlfd train --resume`` (again and again if ``--kills`` > 1).
Checks that every resumed run finishes and that its ``metrics.csv`` equals the reference's on all columns but
``wall_s``; reports checkpoint size and write time (``system.csv``) and what the kill cost.

    python benchmarks/kill_resume.py [--runs 10] [--kills 1] [--out benchmarks/out/kill_resume] [key=value ...]
"""

from __future__ import annotations

import argparse
import csv
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

CONFIG = [
    "frames=12000",
    "adj_init_frames=3000",
    "adj_init_epochs=5",
    "adj_retrain_frames=4000",
    "adj_epochs=2",
    "warmup_transitions=100",
    "eval_every=1000",
    "eval_episodes=10",
    "hidden=64",
    "man_buffer=400",
    "checkpoint_every=1000",
    "progress=false",
    "logger=csv",
]


def _cmd(*args: str) -> list[str]:
    return [sys.executable, "-m", "hrlfd.cli", "train", *args]


def metrics(run_dir: Path) -> list[dict[str, str]]:
    with open(run_dir / "metrics.csv", newline="") as f:
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(f)]


def system(run_dir: Path) -> list[dict[str, str]]:
    with open(run_dir / "system.csv", newline="") as f:
        return list(csv.DictReader(f))


def one(out: Path, seed: int, kills: int, extra: list[str], rng: random.Random) -> dict:
    cfg = [*CONFIG, f"seed={seed}", *extra]
    ref, run = out / f"ref-s{seed}", out / f"killed-s{seed}"
    for d in (ref, run):
        shutil.rmtree(d, ignore_errors=True)
    t = time.perf_counter()
    subprocess.run(_cmd("maze", *cfg, f"run_dir={ref}"), check=True, capture_output=True)
    ref_wall = time.perf_counter() - t
    kill_at: list[float] = []
    t_total = time.perf_counter()
    while len(kill_at) < kills:
        if not kill_at:  # a fresh start (again, if the run finished before its kill)
            shutil.rmtree(run, ignore_errors=True)
            t_total = time.perf_counter()
            argv = _cmd("maze", *cfg, f"run_dir={run}")
        else:
            argv = _cmd("--resume", str(run))
        proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            proc.wait(timeout=rng.uniform(0.05, 0.8) * ref_wall)
            if kill_at:
                break  # a later life finished before its kill: the run is done
        except subprocess.TimeoutExpired:
            proc.send_signal(signal.SIGKILL)
            proc.wait()
            kill_at.append(round(time.perf_counter() - t_total, 1))
    proc = subprocess.Popen(
        _cmd("--resume", str(run)), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
    )
    _, err = proc.communicate()
    total = time.perf_counter() - t_total
    sys_rows = system(run)
    return {
        "seed": seed,
        "ref_wall_s": ref_wall,
        "killed_at_s": kill_at,
        "exit": proc.returncode,
        "err": err.strip().splitlines()[-1] if err.strip() else "",
        "equal": proc.returncode == 0 and metrics(run) == metrics(ref),
        "rows": len(metrics(run)),
        "checkpoint_mb": max(float(r["checkpoint_mb"]) for r in sys_rows if r["checkpoint_mb"] != "nan"),
        "checkpoint_s": max(float(r["checkpoint_s"]) for r in sys_rows if r["checkpoint_s"] != "nan"),
        "killed_total_wall_s": total,
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=10)
    p.add_argument("--kills", type=int, default=1)
    p.add_argument("--seed", type=int, default=0, help="seed of the kill times")
    p.add_argument("--out", default="benchmarks/out/kill_resume")
    p.add_argument("overrides", nargs="*")
    args = p.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rng = random.Random(args.seed)
    results = []
    for seed in range(args.runs):
        r = one(out, seed, args.kills, args.overrides, rng)
        results.append(r)
        print(
            f"seed {seed}: killed at {r['killed_at_s']} s of {r['ref_wall_s']:.1f} s, exit {r['exit']}, "
            f"metrics equal: {r['equal']} ({r['rows']} rows), checkpoint {r['checkpoint_mb']:.2f} MB "
            f"in ≤ {r['checkpoint_s'] * 1000:.0f} ms {r['err']}",
            flush=True,
        )
    lines = [
        "| seed | killed at (s) | reference wall (s) | killed + resumed wall (s) | exit | metrics.csv equal | "
        "rows | checkpoint MB | checkpoint write ms (max) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        lines.append(
            f"| {r['seed']} | {', '.join(map(str, r['killed_at_s'])) or '–'} | {r['ref_wall_s']:.1f} | "
            f"{r['killed_total_wall_s']:.1f} | {r['exit']} | {r['equal']} | {r['rows']} | "
            f"{r['checkpoint_mb']:.2f} | {r['checkpoint_s'] * 1000:.0f} |"
        )
    ok = sum(r["equal"] for r in results)
    lines.append(
        f"\n{ok}/{len(results)} resumed runs finished with metrics.csv equal to the uninterrupted run."
    )
    (out / "kill_resume.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    sys.exit(0 if ok == len(results) else 1)


if __name__ == "__main__":
    main()
