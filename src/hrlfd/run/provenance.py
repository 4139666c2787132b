"""What code a run ran: recorded in ``run.json`` for every life of the run (its start and each resume).

A result is only comparable with another when both name the code they came from. ``hrlfd train`` appends one
entry per life to ``run.json``'s ``lives``: when it started, whether it resumed, hrlfd's version, the git commit
of the source checkout hrlfd was imported from and whether that checkout had uncommitted changes to tracked files
(both None for an installed wheel), and the versions of torch and TorchRL. W&B records the same of the working
directory's repository, which need not be hrlfd's.
"""

from __future__ import annotations

import json
import subprocess
import time
from collections.abc import Iterable
from pathlib import Path


def _git(root: Path, *args: str) -> str | None:
    try:
        out = subprocess.run(
            ["git", "-C", str(root), *args], capture_output=True, text=True, timeout=10, check=True
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip()


def source_checkout() -> Path | None:
    """The git checkout whose ``src/hrlfd`` this hrlfd was imported from (an editable install), else None: a
    wheel inside some other repository (a virtual environment within a checkout) does not count."""
    import hrlfd

    package = Path(hrlfd.__file__).resolve().parent
    root = package.parents[1]
    if package != root / "src" / "hrlfd" or not (root / "pyproject.toml").is_file():
        return None
    top = _git(root, "rev-parse", "--show-toplevel")
    return root if top is not None and Path(top).resolve() == root else None


def code_version() -> dict[str, str | bool | None]:
    """hrlfd's version, its checkout's commit and dirtiness (None outside a checkout), torch's and TorchRL's."""
    import torch
    import torchrl

    import hrlfd

    root = source_checkout()
    commit = None if root is None else _git(root, "rev-parse", "HEAD")
    status = None if commit is None else _git(root, "status", "--porcelain", "--untracked-files=no")
    return {
        "hrlfd": hrlfd.__version__,
        "git_commit": commit,
        "git_dirty": None if status is None else bool(status),
        "torch": torch.__version__,
        "torchrl": torchrl.__version__,
    }


def life_record(resumed: bool) -> dict[str, str | bool | None]:
    """One entry of ``run.json``'s ``lives``: the start time (UTC, ISO 8601), ``resumed`` and :func:`code_version`."""
    started = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    return {"started": started, "resumed": resumed, **code_version()}


def recorded_code(run_dir: Path) -> list[str]:
    """The code each life of a run ran, as labels: the commit's first 10 hex digits, ``+changes`` where tracked
    files had uncommitted changes, ``"unrecorded"`` where ``run.json`` names none (no record, or not a checkout)."""
    path = Path(run_dir) / "run.json"
    try:
        lives = json.loads(path.read_text()).get("lives", []) if path.is_file() else []
    except (OSError, ValueError, AttributeError):
        lives = []
    labels = []
    for life in lives:
        commit = life.get("git_commit") if isinstance(life, dict) else None
        labels.append(
            "unrecorded" if not commit else commit[:10] + ("+changes" if life.get("git_dirty") else "")
        )
    return labels or ["unrecorded"]


def code_summary(runs: Iterable[tuple[str, Path]]) -> tuple[str, dict[str, list[str]]]:
    """One line saying which code the named runs ran, and {label: [run names]} (:func:`recorded_code`); a run
    resumed on other code counts under each label."""
    by_code: dict[str, list[str]] = {}
    for name, run_dir in runs:
        for label in dict.fromkeys(recorded_code(run_dir)):
            by_code.setdefault(label, []).append(name)
    parts = [f"{label} ({len(n)} run{'s' * (len(n) != 1)})" for label, n in sorted(by_code.items())]
    if not by_code:
        return "Code: no runs yet.", by_code
    if len(by_code) == 1:
        return f"Code: every run on {parts[0]}.", by_code
    return f"Code: the runs are on {len(by_code)} versions, compare with care: {', '.join(parts)}.", by_code
