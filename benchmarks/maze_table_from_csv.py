"""``maze_compare.py``'s table from metrics CSV files: the committed rows of runs whose directories are gone.

Each ``--group "LABEL=GLOB"`` is one row of the table: the files GLOB matches (relative to the repository root,
``**`` allowed), one per seed, the seed read from ``-s<N>`` in the file's name. The numbers are those of
``maze_compare.py`` (frames to 5.5: median with unreached = ∞, IQM with unreached = the run's last frame, both
IQMs with rliable's 95 % stratified-bootstrap intervals; the worst seed's stability; the final steps to goal;
frames per second). ``--common-seeds`` keeps only the seeds every group has, so that groups with unfinished
seeds are compared on the same ones. Prints the table, and writes it to ``--out`` when given.

    python benchmarks/maze_table_from_csv.py --group "hrac=docs/results/maze_until/heldout2/hrac-s*.csv" \\
        --group "rbrs_forger=docs/results/maze_heldout/rbrs_forger-s*.csv" [--common-seeds] [--until 500000] \\
        [--out table.md]
"""

from __future__ import annotations

import argparse
import glob
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))

import maze_compare as mc  # noqa: E402  (a sibling script, not a package)

from hrlfd.sweep.stats import seeds_label  # noqa: E402
from hrlfd.sweep.trial import read_rows  # noqa: E402


def group_rows(pattern: str, until: int | None) -> dict[int, list[dict[str, float]]]:
    """{seed: rows} of the CSV files ``pattern`` matches; one line naming the problem if it matches none or a
    name holds no seed."""
    files = sorted(glob.glob(pattern if Path(pattern).is_absolute() else str(ROOT / pattern), recursive=True))
    if not files:
        raise SystemExit(f"maze_table_from_csv: no file matches {pattern!r}")
    runs = {}
    for f in files:
        m = re.search(r"-s(\d+)(?:-[^/]*)?\.csv$", f)
        if m is None:
            raise SystemExit(f"maze_table_from_csv: {f}: no -s<seed> in the file's name")
        rows = [r for r in read_rows(Path(f)) if until is None or r["frames"] <= until]
        if rows:
            runs[int(m.group(1))] = rows
    return runs


def main(argv: list[str] | None = None) -> str:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--group", action="append", required=True, metavar="LABEL=GLOB")
    p.add_argument("--until", type=int, default=None, help="the evaluations up to this many frames")
    p.add_argument("--stable-until", type=int, default=500_000)
    p.add_argument("--reps", type=int, default=2000)
    p.add_argument("--common-seeds", action="store_true", help="only the seeds every group has (paired)")
    p.add_argument("--out", type=Path, default=None)
    a = p.parse_args(argv)
    groups = {}
    for item in a.group:
        label, sep, pattern = item.partition("=")
        if not sep or not label or not pattern:
            p.error(f"--group wants LABEL=GLOB, got {item!r}")
        groups[label] = group_rows(pattern, a.until)
    if a.common_seeds:
        common = set.intersection(*(set(runs) for runs in groups.values()))
        if not common:
            raise SystemExit("maze_table_from_csv: the groups share no seed")
        groups = {label: {s: r for s, r in runs.items() if s in common} for label, runs in groups.items()}
    lines, used = [], set()
    for label, runs in groups.items():
        used |= set(runs)
        s = mc.summarize_config(runs, a.reps, 0, a.stable_until)
        lines.append(mc.table_row(label, s, "–"))
    head = (
        f"Seeds used: {seeds_label(sorted(used))}; evaluations up to "
        f"{f'{a.until} frames' if a.until else 'the end'}; IQM intervals: 95 % stratified bootstrap (rliable), "
        f"{a.reps} resamples, seed 0."
    )
    table = f"{head}\n\n{mc.markdown_table(lines)}"
    print(table)
    if a.out is not None:
        a.out.write_text(table + "\n")
    return table


if __name__ == "__main__":
    main()
