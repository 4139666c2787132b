"""Wall time of the test suite: the README's test command (``python -m pytest``), as CI runs it.

Runs the suite ``--rounds`` times from the repository root, each in a fresh pytest process (its xdist workers as
``pyproject.toml`` sets them, unless ``--args`` replaces them), and prints per round the wall time, the CPU time of
the process tree that pytest waited for (user + sys), the 1-minute load average before it started (anything
much above 0 means the machine was not idle) and pytest's summary line; ``--durations N`` adds pytest's N slowest
test phases. ``--pause PID ...`` stops those processes (SIGSTOP) for the measurement and continues them after, so a
long background run can stay alive. ``--checkout NAME=DIR`` (repeatable) times other checkouts' suites in the
same rounds, each with its own ``DIR/.venv/bin/python`` and its own ``pyproject.toml`` options (a baseline is an
older commit's git worktree), in an order that alternates every round (A B, B A, …) so that a change in the
machine's speed falls on both alike; it prints every checkout's median wall time ÷ the first one's. Writes
``--json``. It asserts nothing; a failing suite is reported as such.

    python benchmarks/suite_time.py --rounds 1 --durations 30 --json runs/suite_time.json
    python benchmarks/suite_time.py --args "-n 3 --dist worksteal" --pause 973 977
    python benchmarks/suite_time.py --rounds 2 --checkout new=. --checkout old=/tmp/old --settle 20
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shlex
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def one_round(args: list[str], durations: int, root: Path = ROOT, python: str = sys.executable) -> dict:
    """One ``python -m pytest`` run in ``root``: its wall and child CPU seconds, load before, exit code and
    summary."""
    cmd = [python, "-m", "pytest", "-p", "no:cacheprovider", *args]
    if durations:
        cmd.append(f"--durations={durations}")
    load = os.getloadavg()[0]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    proc = subprocess.run(cmd, cwd=root, capture_output=True, text=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    lines = proc.stdout.strip().splitlines()
    slow = [ln for ln in lines if ln[:1].isdigit() and "s " in ln and "::" in ln][:durations]
    return {
        "command": shlex.join(cmd[1:]),
        "wall_s": round(wall, 1),
        "cpu_s": round((after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime), 1),
        "load_before": round(load, 2),
        "returncode": proc.returncode,
        "summary": lines[-1] if lines else proc.stderr.strip()[-300:],
        "slowest": slow,
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rounds", type=int, default=1)
    p.add_argument("--args", default="", help="pytest arguments added after pyproject's (e.g. '-n 3')")
    p.add_argument("--durations", type=int, default=0, help="list pytest's N slowest test phases")
    p.add_argument("--pause", type=int, nargs="*", default=[], metavar="PID", help="SIGSTOP these meanwhile")
    p.add_argument("--settle", type=float, default=0.0, help="seconds to wait after pausing, before round 0")
    p.add_argument(
        "--checkout",
        action="append",
        default=[],
        metavar="NAME=DIR",
        help="time DIR's suite with DIR/.venv/bin/python (repeatable; default: this checkout)",
    )
    p.add_argument("--json", type=Path, default=None)
    a = p.parse_args()
    checkouts = [(n, Path(d).resolve()) for n, _, d in (c.partition("=") for c in a.checkout)]
    checkouts = [(n, root, root / ".venv" / "bin" / "python") for n, root in checkouts]
    for name, _, python in checkouts:
        if not python.exists():
            p.error(f"--checkout {name}: {python} does not exist")
    if not checkouts:
        checkouts = [("this", ROOT, Path(sys.executable))]
    results = []
    for pid in a.pause:
        os.kill(pid, signal.SIGSTOP)
    time.sleep(a.settle)
    try:
        for i in range(a.rounds):
            for name, root, python in checkouts if i % 2 == 0 else checkouts[::-1]:
                r = {"checkout": name, **one_round(shlex.split(a.args), a.durations, root, str(python))}
                results.append(r)
                print(
                    f"round {i} {name}: wall {r['wall_s']} s, cpu {r['cpu_s']} s, load before {r['load_before']}, "
                    f"exit {r['returncode']}: {r['summary']}",
                    flush=True,
                )
                for line in r["slowest"]:
                    print("   ", line)
    finally:
        for pid in a.pause:
            os.kill(pid, signal.SIGCONT)
    if len(checkouts) > 1:
        medians = {
            n: statistics.median(r["wall_s"] for r in results if r["checkout"] == n) for n, _, _ in checkouts
        }
        first = medians[checkouts[0][0]]
        for name, m in medians.items():
            print(f"{name}: median wall {m:.1f} s, {m / first:.3f} × {checkouts[0][0]}")
    if a.json is not None:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
