"""While the job store (Redis) is down every route answers 503 with Retry-After — never 500 — and the
gateway itself stays alive."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from services.common.settings import Settings
from services.gateway.app import create_app
from tests.redis_server import free_port, start_redis

pytestmark = pytest.mark.integration
SCENE = {"scene": {"task": "pound", "seed": 2}, "options": {"plan": False, "n_views": 1}}


def test_every_route_says_503_while_redis_is_down(tmp_path):
    port = free_port()
    server = start_redis(port, tmp_path)
    try:
        s = Settings(broker_url=f"redis://127.0.0.1:{port}/0", artifacts_dir=tmp_path / "art")
        c = TestClient(create_app(s), raise_server_exceptions=False)
        jid = c.post("/v1/jobs", json=SCENE).json()["id"]  # queued: no worker here
        bid = c.post("/v1/batches", json={"requests": [SCENE]}).json()["id"]
        server.terminate()
        server.wait(10)
        calls = [
            ("get", f"/v1/jobs/{jid}", None),
            ("get", f"/v1/jobs/{jid}/events", None),
            ("delete", f"/v1/jobs/{jid}", None),
            ("get", f"/v1/batches/{bid}", None),
            ("post", "/v1/jobs", SCENE),
            ("post", "/v1/ground?wait=1", SCENE),
            ("post", "/v1/batches", {"requests": [SCENE]}),
        ]
        for method, url, body in calls:
            r = getattr(c, method)(url, **({"json": body} if body is not None else {}))
            assert r.status_code == 503, (method, url, r.status_code, r.text)
            assert r.headers.get("retry-after") and "unavailable" in r.json()["detail"], (url, r.text)
        assert c.get("/healthz").status_code == 200
        assert c.get("/readyz").status_code == 503
        assert c.get("/metrics").status_code == 200
    finally:
        if server.poll() is None:
            server.terminate()
