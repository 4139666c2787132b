"""``<run_dir>/run.lock``: one live run per directory (a stale lock of a killed run is taken over)."""

from __future__ import annotations

import os
import time
from pathlib import Path

from hrlfd.errors import HrlfdError

LOCK_FILE = "run.lock"


def _pid_alive(pid: int) -> bool:
    """True if ``pid`` is a live (non-zombie) process on this machine."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return True


def _age_s(path: Path) -> float:
    try:
        return time.time() - path.stat().st_mtime
    except OSError:
        return float("inf")


class RunLock:
    """``<run_dir>/run.lock`` holding the owner's pid: a directory in use by a live run is refused, a stale
    lock left by a dead pid (a killed run) is taken over. Taking over renames the stale file away first, so
    of two processes racing for one stale lock only one wins."""

    def __init__(self, run_dir: Path) -> None:
        self.path = Path(run_dir) / LOCK_FILE
        self.held = False

    def owner(self) -> int | None:
        try:
            return int(self.path.read_text().split()[0])
        except (OSError, ValueError, IndexError):
            return None

    def acquire(self) -> RunLock:
        for _ in range(200):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                pid = self.owner()
                if pid is None and _age_s(self.path) < 2.0:  # another process is writing its pid right now
                    time.sleep(0.05)
                    continue
                if pid is not None and pid != os.getpid() and _pid_alive(pid):
                    raise HrlfdError(
                        f"run_dir '{self.path.parent}' is in use by a live run (pid {pid}); "
                        "wait for it or stop it first"
                    ) from None
                try:  # stale (dead owner, or an unreadable half-written lock): move it away, then retry
                    os.replace(self.path, self.path.with_name(f"{LOCK_FILE}.stale.{os.getpid()}"))
                    os.unlink(self.path.with_name(f"{LOCK_FILE}.stale.{os.getpid()}"))
                except FileNotFoundError:
                    pass
                continue
            with os.fdopen(fd, "w") as f:
                f.write(f"{os.getpid()}\n")
            self.held = True
            return self
        raise HrlfdError(f"could not lock run_dir '{self.path.parent}'")

    def release(self) -> None:
        if self.held and self.owner() == os.getpid():
            self.path.unlink(missing_ok=True)
        self.held = False

    def __enter__(self) -> RunLock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()
