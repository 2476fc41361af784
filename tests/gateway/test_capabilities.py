"""The gateway decides whether it can serve an uploaded image from what the live workers report in their
heartbeats (Celery mode), not from its own copy of the services' settings."""

from __future__ import annotations

import pytest
import redis
from fastapi.testclient import TestClient

from services.common.jobs import RedisJobStore
from services.common.settings import Settings
from services.gateway.app import create_app
from tests.gateway.test_app import _obs
from tests.redis_server import database

pytestmark = pytest.mark.integration


@pytest.fixture
def celery_gateway(tmp_path, monkeypatch):
    url = database(15)
    redis.Redis.from_url(url).flushdb()
    # The gateway's own environment says "VLM and SAM3 configured": it must not matter.
    monkeypatch.setenv("REASONER_BACKEND", "qwen3vl")
    monkeypatch.setenv("SEGMENTER_BACKEND", "sam3")
    yield TestClient(create_app(Settings(broker_url=url, artifacts_dir=tmp_path / "art"))), RedisJobStore(url)
    redis.Redis.from_url(url).flushdb()


def test_images_need_live_workers_that_report_the_capabilities(celery_gateway):
    client, store = celery_gateway
    r = client.post("/v1/jobs", json=_obs())
    assert r.status_code == 501, r.text
    assert "no live worker reports" in r.text and "a VLM" in r.text and "SAM3" in r.text
    # A knowledge reasoner and an oracle segmenter report that they cannot.
    store.heartbeat("reasoner", "w1", {"capabilities": {"name_objects": False}}, ttl=30)
    store.heartbeat("segmenter", "w2", {"capabilities": {"segment_images": False}}, ttl=30)
    assert client.post("/v1/jobs", json=_obs()).status_code == 501
    # A VLM worker joins: still no segmenter for images, and the message says only that.
    store.heartbeat("reasoner", "w3", {"capabilities": {"name_objects": True}}, ttl=30)
    r = client.post("/v1/jobs", json=_obs())
    assert r.status_code == 501 and "a VLM" not in r.text and "SAM3" in r.text
    store.heartbeat("segmenter", "w4", {"capabilities": {"segment_images": True}}, ttl=30)
    r = client.post("/v1/jobs", json=_obs())
    assert r.status_code == 202, r.text  # accepted; it waits in the queue (no real worker here)
    assert client.get(f"/v1/jobs/{r.json()['id']}").json()["status"] == "queued"


def test_a_worker_heartbeat_reports_its_capabilities(tmp_path, monkeypatch):
    from services.pipeline.capabilities import capabilities

    monkeypatch.setenv("REASONER_BACKEND", "knowledge")
    monkeypatch.setenv("SEGMENTER_BACKEND", "oracle")
    monkeypatch.setenv("RECONSTRUCTOR_BACKEND", "classical")
    assert capabilities(["reasoner", "segmenter", "reconstructor", "grounder"]) == {
        "name_objects": False,
        "segment_images": False,
        "reconstruct_images": True,
        "reconstructor_classical": True,
        "reconstructor_oracle": True,
        "reconstructor_sam3d": False,  # no checkpoints configured
    }
    import importlib.util

    assert capabilities(["simulator"]) == {"physics": importlib.util.find_spec("sapien") is not None}
    monkeypatch.setenv("REASONER_BACKEND", "openai")
    monkeypatch.setenv("SEGMENTER_BACKEND", "sam3")
    assert capabilities(["reasoner", "segmenter"]) == {"name_objects": True, "segment_images": True}
