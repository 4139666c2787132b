"""Resumable checkpoints: everything a run needs to continue as if it had never stopped.

A checkpoint is a directory ``<run_dir>/checkpoint/`` holding ``state.pt`` (networks, target networks,
optimizers, counters, RNG states, collector carrier and env runtime state, adjacency graph, …) and one
sub-directory per replay buffer written with TorchRL's :meth:`ReplayBuffer.dumps`. It is written as
``checkpoint.tmp/`` and swapped in by two renames (old → ``checkpoint.old/``, tmp → ``checkpoint/``), so a
write that dies at any moment leaves the previous checkpoint readable: :func:`load_checkpoint` falls back to
``checkpoint.old/`` when ``checkpoint/`` is missing or incomplete.

What TorchRL's ``Collector.state_dict`` leaves out (its docstring says runtime env state is not serialisable in
general) is added here for single-process collectors: the carrier TensorDict (the observation, subgoal, step
counters and segment buffers about to be acted on) and the base env's ``runtime_state()``.

Checkpoints cannot run code. ``state.pt`` holds tensors and plain Python values only (dict, list, tuple, str,
int, float, bool, None, ``torch.Size``), so every load uses ``torch.load(..., weights_only=True)``: NumPy arrays
and scalars (the NumPy RNG state, the envs' MuJoCo state) and TensorDicts (the carrier) are stored through
:func:`to_plain` and rebuilt by :func:`from_plain`, and :func:`save_checkpoint` refuses to write anything else.
A ``state.pt`` that would unpickle any other global (an older format, or a file made to run code: a shared run
directory is untrusted input) is refused with one :class:`~hrlfd.errors.HrlfdError` line; so is a replay-buffer
directory holding a file that TorchRL would unpickle (see :func:`_check_buffer_dir`).

A checkpoint whose files were lost (a directory copied without its large files, a ``state.pt`` deleted) is
refused too, before anything is read: :func:`load_checkpoint` raises one line naming the missing or short file
rather than let a resume start again from frame 0 and rewrite the run's ``metrics.csv``.
"""

from __future__ import annotations

import json
import math
import os
import pickle
import random
import re
import shutil
import time
import warnings
from collections import OrderedDict
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import ReplayBuffer

from hrlfd.errors import HrlfdError

CHECKPOINT = "checkpoint"
STATE_FILE = "state.pt"
FORMAT_VERSION = 2  # 2: tensors and plain Python values only, loaded with ``weights_only=True``


# ---------------------------------------------------------------------------------------------- plain values
_NDARRAY, _TENSORDICT = "__ndarray__", "__tensordict__"
_PLAIN_LEAVES = (str, bytes, int, float, bool, type(None), torch.Size, torch.dtype, torch.device)


def to_plain(obj: Any) -> Any:
    """``obj`` with every NumPy array / scalar and TensorDict replaced by tensors and plain values (tagged dicts
    that :func:`from_plain` turns back into the same dtype, shape and structure, bit for bit); dicts, lists and
    tuples are walked, tensors and plain Python values kept as they are.

    Raises ``TypeError`` for anything else (and for object arrays): it could only be stored by pickling code.
    """
    if isinstance(obj, np.ndarray | np.generic):
        arr = np.asarray(obj)
        if arr.dtype.hasobject or arr.dtype.fields is not None:
            raise TypeError(f"a NumPy array of dtype {arr.dtype} cannot be stored in a checkpoint")
        out = {_NDARRAY: arr.dtype.str, "shape": list(arr.shape), "scalar": isinstance(obj, np.generic)}
        try:  # the array's own dtype as a tensor (every bool, int, uint, float and complex dtype)
            out["data"] = torch.from_numpy(np.array(arr, copy=True, order="C"))
        except (TypeError, ValueError):  # others (bytes, datetimes, another byte order, …): the raw bytes
            out["bytes"] = torch.frombuffer(bytearray(arr.tobytes()), dtype=torch.uint8)
        return out
    if isinstance(obj, TensorDictBase):
        data = {}
        for key, value in obj.items():
            if not isinstance(value, torch.Tensor | TensorDictBase):
                raise TypeError(f"TensorDict entry {key!r} of type {type(value).__name__} cannot be stored")
            data[key] = to_plain(value)
        device = None if obj.device is None else str(obj.device)
        return {_TENSORDICT: data, "batch_size": list(obj.batch_size), "device": device}
    if isinstance(obj, torch.Tensor) or type(obj) in _PLAIN_LEAVES:
        return obj
    if type(obj) in (dict, OrderedDict, list, tuple):
        if isinstance(obj, dict):
            return type(obj)((k, to_plain(v)) for k, v in obj.items())
        return type(obj)(to_plain(v) for v in obj)
    raise TypeError(f"a {type(obj).__module__}.{type(obj).__qualname__} cannot be stored in a checkpoint")


def from_plain(obj: Any) -> Any:
    """Inverse of :func:`to_plain`."""
    if type(obj) is dict:
        if _NDARRAY in obj:
            dtype = np.dtype(obj[_NDARRAY])
            if "data" in obj:
                arr = obj["data"].cpu().numpy().astype(dtype, copy=True)
            else:
                arr = np.frombuffer(obj["bytes"].cpu().numpy().tobytes(), dtype=dtype).copy()
            arr = arr.reshape(obj["shape"])
            return arr[()] if obj["scalar"] else arr
        if _TENSORDICT in obj:
            td = TensorDict({}, batch_size=obj["batch_size"], device=obj["device"])
            for key, value in obj[_TENSORDICT].items():
                td.set(key, from_plain(value))
            return td
        return {k: from_plain(v) for k, v in obj.items()}
    if type(obj) is OrderedDict:
        return OrderedDict((k, from_plain(v)) for k, v in obj.items())
    if type(obj) in (list, tuple):
        return type(obj)(from_plain(v) for v in obj)
    return obj


def _find_non_plain(obj: Any, where: str) -> str | None:
    """Where in ``obj`` (and what) a value that ``weights_only=True`` would refuse sits, or None."""
    if type(obj) in _PLAIN_LEAVES or type(obj) in (torch.Tensor, torch.nn.Parameter):
        return None
    if type(obj) in (dict, OrderedDict):
        for k, v in obj.items():
            if type(k) not in (str, int):
                return f"{where}: key {k!r} of type {type(k).__name__}"
            if (found := _find_non_plain(v, f"{where}[{k!r}]")) is not None:
                return found
        return None
    if type(obj) in (list, tuple):
        for i, v in enumerate(obj):
            if (found := _find_non_plain(v, f"{where}[{i}]")) is not None:
                return found
        return None
    return f"{where}: {type(obj).__module__}.{type(obj).__qualname__}"


# ---------------------------------------------------------------------------------------------- RNG
def rng_state() -> dict[str, Any]:
    """The global RNG states a run draws from: torch (CPU and every CUDA device), NumPy (its MT19937 key array
    as a uint32 tensor, through :func:`to_plain`), Python (a tuple of ints)."""
    state = {
        "torch": torch.get_rng_state(),
        "numpy": to_plain(np.random.get_state()),
        "python": random.getstate(),
    }
    if torch.cuda.is_available() and torch.cuda.is_initialized():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def set_rng_state(state: dict[str, Any]) -> None:
    torch.set_rng_state(state["torch"])
    np.random.set_state(from_plain(state["numpy"]))
    random.setstate(state["python"])
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


# ---------------------------------------------------------------------------------------------- collectors
def _base_env(env):
    return getattr(env, "base_env", env)


def env_runtime_state(env) -> dict[str, Any] | None:
    """The base env's ``runtime_state()`` (positions, step counters, generator), or None if it has none."""
    base = _base_env(env)
    return base.runtime_state() if hasattr(base, "runtime_state") else None


def load_env_runtime_state(env, state: dict[str, Any] | None) -> None:
    if state is not None:
        _base_env(env).load_runtime_state(state)


def collector_exact(collector) -> bool:
    """True when the collector's in-flight episodes can be saved exactly (single process, env with state)."""
    return hasattr(collector, "_carrier") and hasattr(_base_env(collector.env), "runtime_state")


def is_ray_collector(collector) -> bool:
    """Whether ``collector`` is TorchRL's ``RayCollector`` (without importing Ray when it is not)."""
    import sys

    ray_module = sys.modules.get("torchrl.collectors.distributed.ray")
    return ray_module is not None and isinstance(collector, ray_module.RayCollector)


def collector_state(collector) -> dict[str, Any]:
    """``Collector.state_dict()`` (frames, iteration, trajectory-id pool) without the policy weights (saved
    with the agent), plus the carrier and the env runtime state when the collector runs in this process.

    Multi-process and Ray collectors keep their envs in the workers: only the frame counter is saved and the
    in-flight episodes restart on resume.
    """
    if not collector_exact(collector):
        if is_ray_collector(collector):  # its state is one per remote collector; it counts the frames
            return {"exact": False, "frames": int(collector.collected_frames)}
        return {"exact": False, "frames": int(collector.state_dict().get("frames", 0))}
    sd = collector.state_dict()
    sd.pop("policy_state_dict", None)
    return {
        "exact": True,
        "collector": sd,
        "carrier": to_plain(collector._carrier.clone()),
        "env": env_runtime_state(collector.env),
    }


def load_collector_state(collector, state: dict[str, Any]) -> None:
    if not state.get("exact") or not collector_exact(collector):
        return
    sd = state["collector"]
    collector.load_state_dict(sd, strict=False)
    # load_state_dict starts fresh trajectories; the saved carrier continues the old ones instead.
    if "traj_pool" in sd:
        collector._traj_pool.load_state_dict(sd["traj_pool"])
    carrier = from_plain(state["carrier"])
    if collector._carrier.device is not None:
        carrier = carrier.to(collector._carrier.device)
    collector._carrier.update(carrier)
    load_env_runtime_state(collector.env, state["env"])


# ---------------------------------------------------------------------------------------------- files
def _fsync_tree(root: Path) -> None:
    for path in root.rglob("*"):
        if path.is_file():
            with open(path, "rb") as f:
                os.fsync(f.fileno())


def _tree_bytes(root: Path) -> int:
    return sum(p.stat().st_size for p in root.rglob("*") if p.is_file())


def save_checkpoint(
    run_dir: Path, state: dict[str, Any], buffers: dict[str, ReplayBuffer] | None = None
) -> tuple[int, float]:
    """Write ``state`` and the replay ``buffers`` atomically; returns (bytes on disk, seconds taken).

    ``state`` must hold tensors and plain Python values only (see :func:`to_plain`): anything else raises
    ``TypeError`` naming where it sits, before anything is written, as no load could read it back.
    """
    t0 = time.perf_counter()
    if (found := _find_non_plain(state, "state")) is not None:
        raise TypeError(f"checkpoint state holds a value that is not a tensor or plain type at {found}")
    run_dir = Path(run_dir)
    tmp, final, old = (run_dir / f"{CHECKPOINT}{s}" for s in (".tmp", "", ".old"))
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    filled = {}
    for name, rb in (buffers or {}).items():
        filled[name] = len(rb) > 0
        if filled[name]:
            with warnings.catch_warnings():
                # A buffer restored by ``loads`` has no ``_last_cursor`` until its next write; TorchRL warns
                # because save hooks would need it. We register no hooks: the cursor lives in the writer state.
                warnings.filterwarnings("ignore", message="last_cursor is None")
                rb.dumps(tmp / name)
    torch.save({**state, "format": FORMAT_VERSION, "buffers": filled}, tmp / STATE_FILE)
    _fsync_tree(tmp)
    if final.exists():
        shutil.rmtree(old, ignore_errors=True)
        os.replace(final, old)
    os.replace(tmp, final)
    shutil.rmtree(old, ignore_errors=True)
    return _tree_bytes(final), time.perf_counter() - t0


def checkpoint_path(run_dir: Path) -> Path | None:
    """The complete checkpoint directory of ``run_dir`` (``checkpoint/``, else ``checkpoint.old/``), or None when
    it has none. A checkpoint directory without ``state.pt`` raises: :func:`save_checkpoint` never leaves one
    (it renames a finished ``checkpoint.tmp/``), so its files were lost, and going on as if there were none would
    restart the run over its rows."""
    for name in (CHECKPOINT, f"{CHECKPOINT}.old"):
        path = Path(run_dir) / name
        if (path / STATE_FILE).is_file():
            return path
    for name in (CHECKPOINT, f"{CHECKPOINT}.old"):
        if (Path(run_dir) / name).is_dir():
            raise _incomplete(Path(run_dir) / name, f"{STATE_FILE} is missing")
    return None


def _refused_global(e: pickle.UnpicklingError) -> str | None:
    """The global a ``weights_only`` (or :class:`_NoGlobalsUnpickler`) load refused, named in its message."""
    found = re.search(r"GLOBAL ([\w.]+)", str(e))
    return found.group(1) if found else None


def _refused(file: Path, what: str) -> HrlfdError:
    return HrlfdError(
        f"checkpoint '{file}' is not a plain-tensor checkpoint (refusing to unpickle {what}): only tensors "
        f"and plain values are loaded, and checkpoints older than format {FORMAT_VERSION} are refused too"
    )


def load_state(file: Path, map_location="cpu") -> dict[str, Any]:
    """The state dict in ``file`` (a checkpoint's ``state.pt``) as stored: tensors and plain values, read with
    ``torch.load(..., weights_only=True)``. The one way every checkpoint is read (resume, ``hrlfd eval``,
    ``hrlfd demo extract``, tests).

    Raises :class:`~hrlfd.errors.HrlfdError` (one line) when the file would unpickle any other global (an older
    format, or a pickle made to run code: nothing is executed), cannot be read (truncated, not a checkpoint)
    or has another format version.
    """
    file = Path(file)
    try:
        with warnings.catch_warnings():  # a raw (non-zip) pickle: torch warns about its protocol first
            warnings.filterwarnings("ignore", message="Detected pickle protocol")
            state = torch.load(file, map_location=map_location, weights_only=True)
    except pickle.UnpicklingError as e:  # what weights_only=True raises, for a global it does not allow too
        if (what := _refused_global(e)) is not None:
            raise _refused(file, what) from None
        raise HrlfdError(f"checkpoint '{file.parent}' cannot be read (UnpicklingError)") from None
    except Exception as e:  # truncated, empty, not a torch file
        raise HrlfdError(f"checkpoint '{file.parent}' cannot be read ({type(e).__name__})") from None
    if not isinstance(state, dict) or state.get("format") != FORMAT_VERSION:
        got = state.get("format") if isinstance(state, dict) else None
        raise HrlfdError(
            f"checkpoint '{file.parent}' has format {got!r}, expected {FORMAT_VERSION} "
            "(written by another hrlfd version)"
        )
    return state


class _NoGlobalsUnpickler(pickle.Unpickler):
    """Unpickles plain containers and values only: every global (class, function) lookup is refused."""

    def find_class(self, module: str, name: str):
        raise pickle.UnpicklingError(f"GLOBAL {module}.{name}")


def _check_buffer_dir(path: Path, name: str) -> None:
    """Refuse a replay-buffer directory that TorchRL's ``ReplayBuffer.loads`` would unpickle code from.

    ``loads`` reads JSON metadata (``buffer_metadata.json``, the writer's and storage's ``metadata.json``,
    TensorDict's ``meta.json``) and raw ``*.memmap`` tensor data, which cannot run code; but it also calls
    ``pickle.load`` on ``prefetch.pkl`` (always written; ours is ``{"version", "capacity", "queue": ()}``),
    ``TensorDict.load_memmap`` unpickles ``other.pickle`` / ``pickle.pkl`` sidecars of non-tensor fields (its
    ``allow_pickle`` default still loads them in tensordict 0.14), and ``torch.load`` reads ``transform.t`` and
    some samplers' ``*.pt``. Ours never write those, so any file but JSON and memmap data is refused, and
    ``prefetch.pkl`` must unpickle without a single global.
    """
    root = path / name
    if not root.is_dir():
        raise _incomplete(path, f"its replay buffer {name}/ is missing")
    for file in sorted(root.rglob("*")):
        if file.is_dir() or file.suffix in (".json", ".memmap"):
            continue
        rel = file.relative_to(path)
        if file == root / "prefetch.pkl":
            try:
                with open(file, "rb") as f:
                    _NoGlobalsUnpickler(f).load()
            except pickle.UnpicklingError as e:
                if (what := _refused_global(e)) is not None:
                    raise _refused(file, what) from None
                raise HrlfdError(f"checkpoint '{path}' cannot be read ({rel}: UnpicklingError)") from None
            except Exception as e:
                raise HrlfdError(f"checkpoint '{path}' cannot be read ({rel}: {type(e).__name__})") from None
            continue
        raise HrlfdError(
            f"checkpoint '{path}' is not a plain-tensor checkpoint (refusing to unpickle {rel}): "
            "a replay buffer holds only JSON metadata and memmap data"
        )
    _check_memmap_sizes(path, root)


def _check_memmap_sizes(path: Path, root: Path) -> None:
    """Refuse a buffer directory whose ``*.memmap`` files are missing or shorter than their TensorDict
    ``meta.json`` says (shape × dtype size): a copy that dropped large files, or a disk that filled up."""
    for meta in sorted(root.rglob("meta.json")):
        try:
            entries = json.loads(meta.read_text())
        except (OSError, ValueError):
            raise HrlfdError(f"checkpoint '{path}' cannot be read ({meta.relative_to(path)})") from None
        for key, spec in entries.items() if isinstance(entries, dict) else ():
            if not (isinstance(spec, dict) and "shape" in spec and "dtype" in spec):
                continue
            dtype = getattr(torch, str(spec["dtype"]).removeprefix("torch."), None)
            if not isinstance(dtype, torch.dtype):
                raise HrlfdError(f"checkpoint '{path}' cannot be read ({meta.relative_to(path)}: {key})")
            need = math.prod(int(n) for n in spec["shape"]) * dtype.itemsize
            if need == 0:
                continue
            file = meta.parent / f"{key}.memmap"
            rel = file.relative_to(path)
            if not file.is_file():
                raise _incomplete(path, f"{rel} is missing")
            if (have := file.stat().st_size) < need:
                raise _incomplete(path, f"{rel} holds {have} of its {need} bytes")


def _incomplete(path: Path, what: str) -> HrlfdError:
    return HrlfdError(
        f"checkpoint '{path}' is incomplete ({what}): the run cannot resume from it; its metrics.csv is kept, "
        "start a new run to train again"
    )


def load_checkpoint(
    run_dir: Path, buffers: dict[str, ReplayBuffer] | None = None, map_location="cpu"
) -> dict[str, Any] | None:
    """Load the latest complete checkpoint of ``run_dir`` into ``buffers``; returns its state (None if none).

    ``checkpoint.old/`` is used only when ``checkpoint/`` has no ``state.pt`` (a write that died between the
    two renames). A ``checkpoint/`` that is refused (not plain: see :func:`load_state`, :func:`_check_buffer_dir`)
    or unreadable raises and does not fall back: a run must not go on silently from an older state, and a
    refused file is a run directory that should not be trusted at all.
    """
    path = checkpoint_path(run_dir)
    if path is None:
        return None
    state = load_state(path / STATE_FILE, map_location=map_location)
    for name in buffers or {}:
        if state["buffers"].get(name):
            _check_buffer_dir(path, name)  # all of them before any is loaded
    for name, rb in (buffers or {}).items():
        if state["buffers"].get(name):
            rb.loads(path / name)
    return state
