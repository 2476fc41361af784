"""ASGI middleware and per-process request counters of the gateway."""

from __future__ import annotations

from collections import defaultdict
from threading import Lock
from typing import Any

from fastapi.responses import JSONResponse


class RequestCounters:
    """Per-process request counters by method, route template and status (Prometheus)."""

    def __init__(self) -> None:
        self.lock = Lock()
        self.n: dict[tuple[str, str, int], int] = defaultdict(int)

    def add(self, method: str, route: str, status: int) -> None:
        with self.lock:
            self.n[(method, route, status)] += 1

    def snapshot(self) -> list[tuple[tuple[str, str, int], int]]:
        with self.lock:
            return sorted(self.n.items())


class BodyLimit:
    """ASGI middleware: 413 for bodies over ``limit`` bytes (declared or streamed)."""

    def __init__(self, app: Any, limit: int) -> None:
        self.app, self.limit = app, limit

    async def __call__(self, scope: dict, receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        headers = dict(scope.get("headers") or [])
        declared = headers.get(b"content-length")
        too_big = JSONResponse({"detail": f"request body exceeds {self.limit} bytes"}, status_code=413)
        if declared is not None and declared.isdigit() and int(declared) > self.limit:
            return await too_big(scope, receive, send)
        seen, over = 0, False

        async def limited() -> dict:
            nonlocal seen, over
            msg = await receive()
            if msg["type"] == "http.request":
                seen += len(msg.get("body", b""))
                if seen > self.limit:
                    over = True
                    raise _TooBigError
            return msg

        try:
            await self.app(scope, limited, send)
        except Exception:  # also the ExceptionGroup that other middleware wraps it in
            if not over:
                raise
            await too_big(scope, receive, send)


class _TooBigError(Exception):
    pass
