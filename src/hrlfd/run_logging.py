"""Run logging: ``metrics.csv`` always, plus TorchRL's W&B (offline by default) or CSV logger."""

from __future__ import annotations

import csv
import math
import os
from pathlib import Path
from typing import Any

from hrlfd.errors import HrlfdError

LOGGERS = ("wandb", "csv", "none")
FIRST_COLUMNS = ["frames", "wall_s", "eval_reward", "eval_success"]


class RunLogger:
    """Writes one ``metrics.csv`` row per evaluation and mirrors every row to the chosen TorchRL logger.

    ``metrics.csv`` is flushed row by row, so a crash loses no logged evaluation. Extends nothing: TorchRL's
    ``WandbLogger``/``CSVLogger`` do the backend work; this class fixes the columns and the file.
    """

    def __init__(
        self,
        run_dir: Path,
        backend: str = "wandb",
        *,
        project: str = "hrlfd",
        exp_name: str = "run",
        config: dict[str, Any] | None = None,
        wandb_mode: str = "offline",
    ) -> None:
        if backend not in LOGGERS:
            raise HrlfdError(f"unknown logger {backend!r}; expected one of {', '.join(LOGGERS)}")
        self.run_dir = Path(run_dir)
        self.path = self.run_dir / "metrics.csv"
        self.columns: list[str] | None = None
        self.backend = None
        if backend == "wandb":
            os.environ.setdefault("WANDB_SILENT", "true")
            try:
                from torchrl.record.loggers import WandbLogger

                self.backend = WandbLogger(
                    exp_name=exp_name,
                    offline=wandb_mode == "offline",
                    save_dir=str(self.run_dir),
                    project=project,
                    config=config or {},
                    log_env_packages=False,
                )
            except Exception as e:  # wandb could not start at all
                raise HrlfdError(
                    f"W&B could not start ({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}); "
                    "use logger=csv"
                ) from None
        elif backend == "csv":
            from torchrl.record.loggers import CSVLogger

            self.backend = CSVLogger(exp_name=exp_name, log_dir=str(self.run_dir / "logs"))

    def log(self, row: dict[str, float]) -> None:
        new_cols = [k for k in row if self.columns is None or k not in self.columns]
        if self.columns is None or new_cols:
            old_rows = self._read_rows() if self.columns is not None else []
            rest = sorted({*(self.columns or []), *new_cols} - set(FIRST_COLUMNS))
            self.columns = [*FIRST_COLUMNS, *rest]
            self._write([dict(zip(self.columns, [""] * len(self.columns))) | r for r in old_rows], mode="w")
        self._write([{c: _fmt(row.get(c)) for c in self.columns}], mode="a")
        if self.backend is not None:
            step = int(row["frames"])
            self.backend.log_metrics({k: float(v) for k, v in row.items() if _finite(v)}, step=step)

    def _read_rows(self) -> list[dict[str, str]]:
        if not self.path.is_file():
            return []
        with open(self.path, newline="") as f:
            return list(csv.DictReader(f))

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
