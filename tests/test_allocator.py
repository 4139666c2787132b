"""``keep_freed_memory``: glibc takes every setting (in a child interpreter, since they cannot be undone), and
the call is a no-op that says so where no C library with ``mallopt`` is found. Its effect on the correction's
page faults and time is measured by ``benchmarks/correction_allocator.py``, not asserted here: where glibc puts
one synthetic block depends on its arenas' state."""

from __future__ import annotations

import ctypes.util
import platform
import subprocess
import sys

import pytest

from hrlfd.run import allocator


@pytest.mark.skipif(platform.libc_ver()[0] != "glibc", reason="the settings are glibc's")
def test_glibc_takes_every_setting():
    code = "from hrlfd.run.allocator import keep_freed_memory; print(keep_freed_memory())"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "True"


def test_without_a_c_library_it_changes_nothing_and_says_so(monkeypatch):
    monkeypatch.setattr(ctypes.util, "find_library", lambda _name: None)
    assert allocator.keep_freed_memory() is False
