"""Stop on SIGINT/SIGTERM at the next batch boundary, after a checkpoint (extends Python's :mod:`signal`)."""

from __future__ import annotations

import signal
import threading
from types import TracebackType


class RunInterrupted(KeyboardInterrupt):
    """SIGINT/SIGTERM: the run stopped at a batch boundary after writing a checkpoint."""


class StopOnSignal:
    """While entered, SIGINT and SIGTERM only set :attr:`requested` (the signal's name); the training loop
    reads it at its next batch boundary, checkpoints and raises :class:`RunInterrupted`. Outside the main thread
    (where Python cannot install handlers) it does nothing."""

    def __init__(self) -> None:
        self.requested: str | None = None
        self._old: dict[int, object] = {}

    def _handler(self, signum: int, _frame) -> None:
        self.requested = signal.Signals(signum).name

    def __enter__(self) -> StopOnSignal:
        if threading.current_thread() is threading.main_thread():
            self._old = {s: signal.signal(s, self._handler) for s in (signal.SIGINT, signal.SIGTERM)}
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        for s, h in self._old.items():
            signal.signal(s, h)
        self._old = {}
