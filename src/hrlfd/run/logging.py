"""Run logging: ``metrics.csv`` always, plus TorchRL's W&B (offline by default) or CSV logger; the running means
between evaluations, the machine's row (``system.csv``) and the progress bar."""

from __future__ import annotations

import csv
import math
import os
import resource
from pathlib import Path
from typing import Any

from hrlfd.errors import HrlfdError

LOGGERS = ("wandb", "csv", "none")
FIRST_COLUMNS = ["frames", "wall_s", "eval_reward", "eval_success"]
SYSTEM_COLUMNS = ["frames", "wall_s"]


class CsvTable:
    """One CSV file with a growing set of columns: appended row by row with fsync, rewritten atomically
    (temporary file, then rename) when a new column appears or when a resumed run drops the rows logged after
    its checkpoint."""

    def __init__(self, path: Path, first_columns: list[str]) -> None:
        self.path, self.first = Path(path), list(first_columns)
        self.columns: list[str] | None = None

    def read(self) -> list[dict[str, str]]:
        if not self.path.is_file():
            return []
        with open(self.path, newline="") as f:
            return list(csv.DictReader(f))

    def truncate_after(self, frames: int) -> None:
        """Keep the rows with ``frames ≤ frames`` (a resumed run logs the later ones again)."""
        if not self.path.is_file():
            return
        with open(self.path, newline="") as f:
            reader = csv.DictReader(f)
            header, rows = reader.fieldnames, list(reader)
        self.columns = list(header) if header else None
        if self.columns is not None:
            self._write([r for r in rows if int(float(r["frames"])) <= frames], mode="w")

    def append(self, row: dict[str, Any]) -> None:
        new_cols = [k for k in row if self.columns is None or k not in self.columns]
        if self.columns is None or new_cols:
            old_rows = self.read() if self.columns is not None else []
            rest = sorted({*(self.columns or []), *new_cols} - set(self.first))
            self.columns = [*self.first, *rest]
            self._write([dict.fromkeys(self.columns, "") | r for r in old_rows], mode="w")
        self._write([{c: _fmt(row.get(c)) for c in self.columns}], mode="a")

    def _write(self, rows: list[dict[str, str]], mode: str) -> None:
        """Rewrite (mode "w", header first, atomically) or append rows; fsync so a crash loses no row."""
        target = self.path.with_name(self.path.name + ".tmp") if mode == "w" else self.path
        with open(target, mode, newline="") as f:
            w = csv.writer(f)
            if mode == "w":
                w.writerow(self.columns)
            for r in rows:
                w.writerow([r.get(c, "") for c in self.columns])
            f.flush()
            os.fsync(f.fileno())
        if mode == "w":
            os.replace(target, self.path)


class RunLogger:
    """Writes one ``metrics.csv`` row per evaluation and mirrors every row to the chosen TorchRL logger.

    ``metrics.csv`` holds what the run computes (deterministic for a seed on CPU, ``wall_s`` aside);
    ``system.csv`` holds what the machine measures (frames/s, memory, checkpoint size and time). Both are
    flushed row by row, so a crash loses no logged row. ``resume_frames`` drops the rows logged after a
    checkpoint, so a resumed run leaves no duplicate and no gap; ``wandb_id`` resumes the same W&B run.
    Extends nothing: TorchRL's ``WandbLogger``/``CSVLogger`` do the backend work.
    """

    def __init__(
        self,
        run_dir: Path,
        backend: str = "wandb",
        *,
        project: str = "hrlfd",
        group: str | None = None,
        exp_name: str = "run",
        config: dict[str, Any] | None = None,
        wandb_mode: str = "offline",
        wandb_id: str | None = None,
        resume_frames: int | None = None,
    ) -> None:
        if backend not in LOGGERS:
            raise HrlfdError(f"unknown logger {backend!r}; expected one of {', '.join(LOGGERS)}")
        self.run_dir = Path(run_dir)
        self.metrics = CsvTable(self.run_dir / "metrics.csv", FIRST_COLUMNS)
        self.system = CsvTable(self.run_dir / "system.csv", SYSTEM_COLUMNS)
        for table in (self.metrics, self.system):
            if resume_frames is None:
                table.path.unlink(missing_ok=True)
            else:
                table.truncate_after(resume_frames)
        self.path = self.metrics.path
        self.backend = None
        if backend == "wandb":
            os.environ.setdefault("WANDB_SILENT", "true")
            try:
                from torchrl.record.loggers import WandbLogger

                self.backend = WandbLogger(
                    exp_name=exp_name,
                    offline=wandb_mode == "offline",
                    save_dir=str(self.run_dir),
                    id=wandb_id,
                    project=project,
                    group=group,
                    config=config or {},
                    log_env_packages=False,
                )
                self.backend.experiment  # noqa: B018  (starts the run now, not at the first row)
            except Exception as e:  # wandb could not start at all
                raise HrlfdError(
                    f"W&B could not start ({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}); "
                    "use logger=csv"
                ) from None
        elif backend == "csv":
            from torchrl.record.loggers import CSVLogger

            self.backend = CSVLogger(exp_name=exp_name, log_dir=str(self.run_dir / "logs"))

    def log(self, row: dict[str, float]) -> None:
        self.metrics.append(row)
        self._mirror(row)

    def log_system(self, row: dict[str, float]) -> None:
        self.system.append(row)
        self._mirror({f"system/{k}" if k != "frames" else k: v for k, v in row.items()})

    def log_video(self, path: Path, frames: int, caption: str = "") -> None:
        """An evaluation video already saved at ``path`` (a GIF), mirrored to W&B as ``eval/video``."""
        if self.backend is not None and type(self.backend).__name__ == "WandbLogger":
            import wandb

            self.backend.experiment.log(
                {"eval/video": wandb.Video(str(path), caption=caption)}, step=int(frames)
            )

    def _mirror(self, row: dict[str, float]) -> None:
        if self.backend is not None:
            step = int(row["frames"])
            self.backend.log_metrics({k: float(v) for k, v in row.items() if _finite(v)}, step=step)

    def close(self) -> None:
        if self.backend is not None and hasattr(self.backend, "experiment"):
            exp = self.backend.experiment
            if hasattr(exp, "finish"):
                exp.finish()


def _finite(v: Any) -> bool:
    return isinstance(v, (int, float)) and math.isfinite(v)


def _fmt(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v)
    return str(v)


class Means:
    """Running means of the logged training terms between two evaluations."""

    def __init__(self) -> None:
        self.sums: dict[str, float] = {}
        self.counts: dict[str, int] = {}

    def add(self, values: dict[str, float]) -> None:
        for k, v in values.items():
            self.sums[k] = self.sums.get(k, 0.0) + v
            self.counts[k] = self.counts.get(k, 0) + 1

    def pop(self) -> dict[str, float]:
        out = {k: self.sums[k] / self.counts[k] for k in self.sums}
        self.sums, self.counts = {}, {}
        return out

    def state_dict(self) -> dict:
        return {"sums": dict(self.sums), "counts": dict(self.counts)}

    def load_state_dict(self, state: dict) -> None:
        self.sums, self.counts = dict(state["sums"]), dict(state["counts"])


def rss_mb() -> float:
    """Current resident set size (Linux ``/proc/self/statm``; peak RSS elsewhere)."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
    except (OSError, ValueError, IndexError):
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def system_row(frames: int, wall: float, checkpoint_info: dict[str, float]) -> dict[str, float]:
    """What the machine measured at an evaluation: frames/s, memory, the last checkpoint's size and write time."""
    return {
        "frames": frames,
        "wall_s": wall,
        "fps": frames / max(wall, 1e-9),
        "rss_mb": rss_mb(),
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        **checkpoint_info,
    }


def progress_bar(cfg, initial: int = 0):
    """tqdm over the run's frames (``None`` with ``progress=false``)."""
    if not cfg.progress:
        return None
    from tqdm import tqdm

    return tqdm(
        total=cfg.frames,
        initial=initial,
        unit="frame",
        unit_scale=True,
        dynamic_ncols=True,
        desc=f"{cfg.recipe}/{cfg.algo}",
    )


def timed_batches(collector, name: str = "collect"):
    """The collector's batches, each ``next`` timed under TorchRL's :class:`~torchrl.timeit` as ``name``."""
    from torchrl import timeit

    it = iter(collector)
    while True:
        with timeit(name):
            batch = next(it, None)
        if batch is None:
            return
        yield batch


def phase_times() -> dict[str, float]:
    """Seconds spent per timed phase since the last call (TorchRL's ``timeit`` registry, then erased)."""
    from torchrl import timeit

    out = {f"time_{name}_s": total for name, total in timeit.todict(percall=False).items()}
    timeit.erase()
    return out
