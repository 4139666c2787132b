"""Allocator settings for the training process: keep freed memory for reuse instead of returning it to the OS.

glibc's ``malloc`` serves blocks above ``M_MMAP_THRESHOLD`` (128 kB at first, adapting upwards to at most 32 MB)
with fresh ``mmap`` pages and unmaps them on ``free``, and trims the heap's top above ``M_TRIM_THRESHOLD``. An
update that builds tens of megabytes of temporaries (HIRO's off-policy correction: 15,360 rows through the
controller's 300-unit layers) then takes a page fault for every 4 kB page of them, every call. Raising both
thresholds to their maximum keeps those blocks in the heap, reused from call to call; the process's resident
memory grows by about the largest working set of temporaries. ``hrlfd train`` applies this at start
(``docs/results/micro_benchmarks.md`` for the measured effect); it is a no-op where the C library is not glibc.
"""

from __future__ import annotations

import ctypes
import ctypes.util

M_TRIM_THRESHOLD, M_TOP_PAD, M_MMAP_THRESHOLD, M_MMAP_MAX = -1, -2, -3, -4
MMAP_THRESHOLD_MAX = 32 * 2**20  # glibc's ceiling on 64-bit (DEFAULT_MMAP_THRESHOLD_MAX)


def keep_freed_memory(threshold: int = MMAP_THRESHOLD_MAX, mmap_max: int | None = 0) -> bool:
    """Serve every block from the heap (``M_MMAP_MAX`` = ``mmap_max``, 0: never mmap; ``M_MMAP_THRESHOLD`` =
    ``threshold``), never trim it below 1 GB, and grow it 64 MB at a time; True when glibc took every setting."""
    name = ctypes.util.find_library("c")
    if name is None:
        return False
    try:
        libc = ctypes.CDLL(name)
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    settings = [(M_MMAP_THRESHOLD, threshold), (M_TRIM_THRESHOLD, 2**30), (M_TOP_PAD, 64 * 2**20)]
    if mmap_max is not None:
        settings.append((M_MMAP_MAX, mmap_max))
    return all(bool(mallopt(opt, value)) for opt, value in settings)


__all__ = ["keep_freed_memory"]
