"""Run directories, devices and seeding, shared by every recipe."""

from __future__ import annotations

import os
import random
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import OmegaConf

from hrlfd.config import DEVICES
from hrlfd.errors import HrlfdError

__all__ = ["DEVICES"]


def resolve_device(name: str) -> torch.device:
    """``auto`` → CUDA when available, else CPU; ``cuda`` without a GPU is an error."""
    if name not in DEVICES and not name.startswith("cuda:"):
        raise HrlfdError(f"unknown device {name!r}; expected auto, cpu or cuda")
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise HrlfdError("device=cuda requested but no CUDA device is available; use device=cpu or auto")
    return torch.device(name)


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)


def default_run_dir(recipe: str, algo: str, seed: int) -> Path:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{recipe}-{algo}-s{seed}-{stamp}-{os.getpid()}"


def create_run_dir(path: str | os.PathLike | None, recipe: str, algo: str, seed: int) -> Path:
    """Create the run directory; an existing non-empty one is refused."""
    run_dir = Path(path) if path else default_run_dir(recipe, algo, seed)
    if run_dir.exists() and any(run_dir.iterdir()):
        raise HrlfdError(f"run_dir '{run_dir}' already exists and is not empty")
    run_dir.mkdir(parents=True, exist_ok=True)
    return run_dir


def save_config(run_dir: Path, cfg: Any) -> None:
    OmegaConf.save(OmegaConf.structured(cfg), run_dir / "config.yaml")


def load_config(run_dir: Path) -> dict:
    """A run directory's saved config as a plain dict; a missing, unreadable or non-mapping file is one error."""
    path = Path(run_dir) / "config.yaml"
    if not path.is_file():
        raise HrlfdError(f"'{run_dir}' is not a run directory (no config.yaml)")
    try:
        cfg = OmegaConf.to_container(OmegaConf.load(path))
    except Exception as e:  # YAML, encoding and OmegaConf errors alike: the file is not a config
        raise HrlfdError(f"'{path}' is not a readable config ({type(e).__name__})") from None
    if not isinstance(cfg, dict) or not all(isinstance(k, str) for k in cfg):
        raise HrlfdError(f"'{path}' is not a config (expected a mapping of keys to values)")
    return cfg


def atomic_save(obj: Any, path: Path) -> int:
    """``torch.save`` to a temporary file then rename: the previous file survives a failed write."""
    tmp = path.with_name(path.name + ".tmp")
    torch.save(obj, tmp)
    with open(tmp, "rb") as f:
        os.fsync(f.fileno())
    os.replace(tmp, path)
    return path.stat().st_size


def run_info(run_dir: Path, life: dict | None = None) -> dict:
    """``<run_dir>/run.json``: what outlives every life of a run: the W&B run id, and under ``lives`` one record
    per life (:func:`hrlfd.run.provenance.life_record`), ``life`` appended when given."""
    import json
    import uuid

    path = Path(run_dir) / "run.json"
    info = json.loads(path.read_text()) if path.is_file() else {"wandb_id": uuid.uuid4().hex[:12]}
    if life is None and path.is_file():
        return info
    if life is not None:
        info.setdefault("lives", []).append(life)
    tmp = path.with_name("run.json.tmp")
    tmp.write_text(json.dumps(info, indent=1))
    os.replace(tmp, path)
    return info
