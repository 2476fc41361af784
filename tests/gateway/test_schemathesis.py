"""Property-based requests from the committed OpenAPI document: no 5xx except the documented 501/503, and
every JSON error carries a ``detail``. Celery mode with no workers, so accepted jobs just wait in Redis."""

from __future__ import annotations

from pathlib import Path

import pytest
import redis
import schemathesis
from hypothesis import HealthCheck, settings

from services.common.settings import Settings
from services.gateway.app import create_app
from tests.redis_server import database

pytestmark = [pytest.mark.integration, pytest.mark.slow]
URL = database(14)  # the test session's own Redis, never the machine's
SPEC = Path(__file__).parents[2] / "openapi" / "openapi.json"

_tmp = Path("/tmp/grow2-schemathesis")
APP = create_app(
    Settings(broker_url=URL, artifacts_dir=_tmp, max_active_jobs=10_000, rate_limit_per_minute=10_000)
)
schema = schemathesis.openapi.from_path(SPEC)
schema.app = APP


@pytest.fixture(autouse=True, scope="module")
def _clean():
    redis.Redis.from_url(URL).flushdb()
    yield
    redis.Redis.from_url(URL).flushdb()


@schema.parametrize()
@settings(max_examples=25, deadline=None, suppress_health_check=list(HealthCheck))
def test_no_server_errors(case):
    response = case.call(app=APP)
    assert response.status_code < 500 or response.status_code in (501, 503), response.text
    ctype = response.headers.get("content-type") or [""]
    ctype = ctype[0] if isinstance(ctype, list) else ctype
    if ctype.startswith("application/json") and response.status_code >= 400:
        assert "detail" in response.json()
