"""Artifact retention: age and total-size limits, oldest first, reuse refreshes an artifact."""

from __future__ import annotations

import os
import time

from services.common.artifacts import ArtifactStore


def test_sweep_removes_old_then_oldest_beyond_the_size_limit(tmp_path):
    s = ArtifactStore(tmp_path)
    now = time.time()
    ids = [s.put(bytes([i]) * 1000, "application/octet-stream") for i in range(5)]
    for k, aid in enumerate(ids):  # ages 50, 40, 30, 20, 10 s
        os.utime(s.path(aid), (now - 50 + 10 * k, now - 50 + 10 * k))
    assert s.sweep(max_age=35, max_bytes=10**9, now=now) == {"removed": 2, "kept": 3, "bytes": 3000}
    assert not s.exists(ids[0]) and not s.exists(ids[1]) and s.exists(ids[2])
    assert s.sweep(max_age=1e9, max_bytes=2000, now=now) == {"removed": 1, "kept": 2, "bytes": 2000}
    assert not s.exists(ids[2]) and s.exists(ids[4])
    s.put(bytes([3]) * 1000)  # the same content again: reused, so young again
    assert s.sweep(max_age=1e9, max_bytes=1000, now=time.time()) == {"removed": 1, "kept": 1, "bytes": 1000}
    assert s.exists(ids[3]) and not s.exists(ids[4])
