"""The job store's interface and the rules both stores share: keys, events, the stall rule (see the package
docstring)."""

from __future__ import annotations

import json
import re
import time
from collections.abc import Iterable
from typing import Any, Protocol

from services.common.vocab import FINAL, STATUSES  # noqa: F401  (STATUSES re-exported)

_ARTIFACT_ID = re.compile(r"\b[0-9a-f]{64}\b")


def artifact_ids(obj: Any) -> set[str]:
    """Every artifact id (64 hex digits) mentioned anywhere in a JSON-safe object."""
    return artifact_ids_in(json.dumps(obj)) if obj is not None else set()


def artifact_ids_in(text: str) -> set[str]:
    """Every artifact id mentioned in a JSON text (one already serialised need not be dumped again)."""
    return set(_ARTIFACT_ID.findall(text))


class RawJSON(str):
    """A stored JSON document passed on as its text (a finished job's result read with ``raw_result``): the
    gateway writes it into the response as it is instead of parsing and re-encoding ~100 KB per read."""


def result_json(result: dict) -> str:
    """A job's result as the text stores keep; a NaN or infinity is a ValueError (strict JSON only)."""
    return json.dumps(result, allow_nan=False, separators=(",", ":"))


def _now() -> float:
    return time.time()


class JobStore(Protocol):
    """See the module docstring; times are Unix seconds."""

    def create(self, job_id: str, request: dict, meta: dict | None = None) -> None: ...
    def get(self, job_id: str, raw_result: bool = False) -> dict | None:
        """The job's record (``request`` left out), the stall rule applied; with ``raw_result`` a finished
        job's result may come as :class:`RawJSON` (its stored text) instead of a dict."""
        ...

    def request(self, job_id: str) -> dict: ...
    def outputs(self, job_id: str) -> dict[str, Any]: ...
    def stage_start(self, job_id: str, stage: str, item: str | None) -> bool: ...
    def stage_end(self, job_id: str, stage: str, item: str | None, output: Any, seconds: float) -> bool: ...
    def finish(
        self, job_id: str, status: str, result: dict | None = None, error: str | None = None
    ) -> bool: ...
    def events(self, job_id: str, after: int = 0) -> list[dict]: ...
    async def await_final(self, job_id: str, timeout: float) -> None:
        """Return as soon as the job may have ended, or after ``timeout`` s (no polling)."""
        ...

    def active_count(self) -> int: ...
    def create_batch(
        self, batch_id: str, job_ids: list[str], errors: dict[int, str], key: str | None = None
    ) -> None: ...
    def own_artifacts(self, key: str, ids: Iterable[str]) -> None: ...
    def owns_artifact(self, key: str, artifact_id: str) -> bool: ...
    def reference_artifacts(self, ids, until: float) -> None: ...
    def expired_artifacts(self, now: float, limit: int = 1000) -> list[str]: ...
    def forget_artifacts(self, ids) -> None: ...
    def get_batch(self, batch_id: str) -> dict | None: ...
    def heartbeat(self, queue: str, worker: str, info: dict, ttl: float) -> None: ...
    def workers(self) -> dict[str, list[dict]]: ...
    def hit_rate_limit(self, key: str, limit: int, n: int = 1) -> float | None: ...
    def metrics(self) -> dict: ...
    def ping(self) -> bool: ...


def _key(stage: str, item: str | None) -> str:
    return stage if item is None else f"{stage}/{item}"


def stall_error(stall_after: float) -> str:
    return f"no progress for {stall_after:.0f} s (a lost worker?)"


class _StallRule:
    """A job that has not progressed for ``stall_after`` seconds is failed by whichever read sees it first
    (``get`` and ``active_count``, so the job view, the batch view, SSE and admission all agree)."""

    stall_after: float | None = None

    def _stalled(self, job: dict) -> bool:
        return (
            self.stall_after is not None
            and job["status"] not in FINAL
            and _now() - float(job["updated"]) > self.stall_after
        )

    def _fail_stalled(self, job_id: str) -> None:
        self.finish(job_id, "failed", error=stall_error(self.stall_after or 0.0))  # type: ignore[attr-defined]


def _event(kind: str, **fields: Any) -> dict:
    return {"type": kind, "time": _now(), **{k: v for k, v in fields.items() if v is not None}}
