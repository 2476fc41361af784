"""Give freed heap memory back to the operating system between jobs.

glibc's allocator keeps freed chunks inside its heap arenas for reuse; a long-lived worker whose episodes
allocate and free hundreds of MB in small pieces (meshes, point clouds, planner worlds) therefore shows a
resident set that creeps up although nothing is live. Measured on the pipeline benchmark in one process:
``malloc_trim`` after an episode gave back 180–260 MB of 1.5–1.6 GB, and the trimmed RSS levelled off
(1288 → 1362 MB over 10 episodes, +3 MB over the last four) where the untrimmed one kept climbing.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import gc
import time
from functools import lru_cache

_last = [float("-inf")]  # when the heap was last trimmed (time.monotonic(), s)


@lru_cache(maxsize=1)
def _libc():
    name = ctypes.util.find_library("c")
    if not name:
        return None
    try:
        lib = ctypes.CDLL(name)
        lib.malloc_trim.argtypes = [ctypes.c_size_t]
        return lib
    except (OSError, AttributeError):  # not glibc (musl, macOS): nothing to trim
        return None


def trim_heap(min_interval: float = 0.0) -> bool:
    """Collect garbage, then return free heap pages to the OS (glibc ``malloc_trim(0)``); False where the
    C library has no ``malloc_trim``, or when the last trim was less than ``min_interval`` s ago (a full
    ``gc.collect`` of a warm worker's heap costs about 0.25 s: a worker that trimmed after each of an
    episode's dozen stage tasks spent 7 % of its time there)."""
    now = time.monotonic()
    if now - _last[0] < min_interval:
        return False
    _last[0] = now
    gc.collect()
    lib = _libc()
    if lib is None:
        return False
    lib.malloc_trim(0)
    return True
