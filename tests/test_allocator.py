"""``keep_freed_memory``: glibc takes the settings, and a large temporary freed and allocated again no longer
faults its pages in anew. Each case runs in its own interpreter, since the settings cannot be undone."""

from __future__ import annotations

import json
import platform
import subprocess
import sys

import pytest

CHILD = """
import json, resource, sys
import torch
from hrlfd.run.allocator import keep_freed_memory
applied = keep_freed_memory() if sys.argv[1] == "keep" else None
def work():
    x = torch.empty(10 * 2**20)  # 40 MB, above glibc's largest mmap threshold
    x.fill_(1.0)
    return float(x[-1])
for _ in range(3):  # the heap settles into its steady layout
    work()
f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(5):
    work()
print(json.dumps({"applied": applied, "faults": (resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0) / 5}))
"""

pytestmark = pytest.mark.skipif(platform.libc_ver()[0] != "glibc", reason="the settings are glibc's")


def run_child(mode: str) -> dict:
    out = subprocess.run([sys.executable, "-c", CHILD, mode], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_freed_blocks_are_reused_without_page_faults():
    default, keep = run_child("default"), run_child("keep")
    assert keep["applied"] is True
    pages = 10 * 2**20 * 4 / 4096
    assert default["faults"] > 0.9 * pages  # each call maps and faults in 10,240 fresh pages
    assert keep["faults"] < 0.05 * pages
