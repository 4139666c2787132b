"""Tune callbacks of ``hrlfd sweep`` (extending :class:`ray.tune.Callback`); imported only once Ray is needed."""

from __future__ import annotations

import contextlib
import importlib
import threading

from ray import tune


class PreloadReport(tune.Callback):
    """Loads the closing table's ``rliable`` (≈ 3 s of imports) in a thread at the sweep's first trial result, while
    the trials run, instead of after the last one; earlier, it would compete with the trials' start-up."""

    def __init__(self) -> None:
        self.started = False

    def on_trial_result(self, iteration, trials, trial, result, **info) -> None:
        if not self.started:
            self.started = True
            threading.Thread(target=_import_quietly, args=("rliable.library",), daemon=True).start()


def _import_quietly(module: str) -> None:
    with contextlib.suppress(ImportError):
        importlib.import_module(module)


__all__ = ["PreloadReport"]
