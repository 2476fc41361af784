"""Job records, progress events, stage outputs, batches, worker heartbeats and metrics.

Two stores with one interface (``JobStore``): ``RedisJobStore`` (shared by the gateway and every worker;
each transition that must happen once is one Lua script) and ``MemoryJobStore`` (embedded mode, one
process). A job's state is its request plus the outputs of the stages that have finished, each stored once
under ``stage`` or ``stage/item`` (first writer wins), so a redelivered task finds its output and does not
redo or duplicate it. The final status is also written once: succeeded, failed or cancelled. A job without
progress for ``stall_after`` s is failed by the first read that sees it (``base._StallRule``).
"""

from __future__ import annotations

from services.common.jobs.base import FINAL, STATUSES, JobStore, RawJSON, stall_error
from services.common.jobs.memory import MemoryJobStore
from services.common.jobs.redis_store import RedisJobStore

__all__ = ["FINAL", "STATUSES", "JobStore", "MemoryJobStore", "RawJSON", "RedisJobStore", "stall_error"]
