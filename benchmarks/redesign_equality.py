"""Are two runs' ``metrics.csv`` the same, every column but ``wall_s``? (The check that a refactor left training
bit-identical: the same command on the old and the new code, on the CPU.)

    python benchmarks/redesign_equality.py RUN_DIR_A RUN_DIR_B

Prints ``equal`` (exit 0) or ``unequal`` with the first differing row and its differing columns (exit 1).
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

IGNORED = ("wall_s",)


def read_rows(run_dir: Path) -> tuple[list[str], list[dict[str, str]]]:
    """The columns (``wall_s`` left out) and rows of ``run_dir/metrics.csv``."""
    with open(Path(run_dir) / "metrics.csv", newline="") as f:
        reader = csv.DictReader(f)
        rows = list(reader)
        columns = [c for c in reader.fieldnames or [] if c not in IGNORED]
    return columns, [{c: r.get(c, "") for c in columns} for r in rows]


def compare(a: Path, b: Path) -> str | None:
    """None when the two runs logged the same rows; else a line saying where they first differ."""
    cols_a, rows_a = read_rows(a)
    cols_b, rows_b = read_rows(b)
    if cols_a != cols_b:
        return f"columns differ: only in A {sorted(set(cols_a) - set(cols_b))}, only in B {sorted(set(cols_b) - set(cols_a))}"
    for i, (ra, rb) in enumerate(zip(rows_a, rows_b)):
        if ra != rb:
            diff = {c: (ra[c], rb[c]) for c in cols_a if ra[c] != rb[c]}
            return f"row {i} (frames {ra.get('frames')}) differs: {diff}"
    if len(rows_a) != len(rows_b):
        return f"A has {len(rows_a)} rows, B {len(rows_b)}"
    return None


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run_a", type=Path)
    p.add_argument("run_b", type=Path)
    args = p.parse_args()
    diff = compare(args.run_a, args.run_b)
    n = len(read_rows(args.run_a)[1])
    print(f"equal ({n} rows)" if diff is None else f"unequal: {diff}")
    return 0 if diff is None else 1


if __name__ == "__main__":
    sys.exit(main())
