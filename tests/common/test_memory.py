import ctypes.util
import platform

import numpy as np
import pytest

from services.benchmarks.sim_report import rss_mb
from services.common.memory import trim_heap

glibc = platform.libc_ver()[0] == "glibc" and ctypes.util.find_library("c") is not None


@pytest.mark.skipif(not glibc, reason="malloc_trim is glibc's")
def test_trim_gives_freed_heap_pages_back():
    """Interleave 64 KB chunks (below glibc's mmap threshold, so they live in the heap), free every other
    one: ~190 MB of holes that malloc keeps. Trimming returns them, so the resident set drops."""
    chunks = [np.ones(8192) for _ in range(6000)]  # 6000 × 64 KB ≈ 390 MB, touched
    del chunks[::2]
    before = rss_mb()
    assert trim_heap() is True
    after = rss_mb()
    assert before - after > 100, (before, after)
    del chunks
    trim_heap()


@pytest.mark.skipif(not glibc, reason="malloc_trim is glibc's")
def test_a_trim_within_the_interval_of_the_last_is_skipped():
    assert trim_heap() is True
    assert trim_heap(min_interval=3600.0) is False  # the one just made is within the hour
    assert trim_heap(min_interval=0.0) is True
