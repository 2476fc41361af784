import pytest

from services.simulator.io import write_scene
from services.simulator.scene import sample_scene


def _retry_hypothesis_lambda_parsing() -> None:
    """Hypothesis describes each lambda of a strategy by ``ast.parse``-ing its source file. On Python 3.11
    that parse can raise a spurious ``SystemError: AST constructor recursion depth mismatch`` when other
    threads run (CPython gh-106905; it failed ``tests/gateway/test_schemathesis.py`` once in CI, and the
    replay then differed: ``FlakyFailure``). A parse is pure, so it is retried; after three such errors the
    lambda gets Hypothesis's own 'unknown body' description, which only affects how it is printed."""
    try:
        from hypothesis.internal import lambda_sources
    except ImportError:  # pragma: no cover - hypothesis comes with the dev extra
        return
    original = lambda_sources._lambda_description
    if getattr(original, "_grow2_retry", False):
        return

    def described(f, *args, **kwargs):
        for _ in range(3):
            try:
                return original(f, *args, **kwargs)
            except SystemError:
                continue
        return "lambda: <unknown>"

    described._grow2_retry = True
    lambda_sources._lambda_description = described


_retry_hypothesis_lambda_parsing()


@pytest.fixture(scope="session")
def scene_dir(tmp_path_factory):
    """One occluded cut scene written to disk, shared by the read-only tests."""
    out = tmp_path_factory.mktemp("scenes") / "cut-3"
    write_scene(sample_scene("cut", 3, occlusion=0.4), out)
    return out


@pytest.fixture(autouse=True)
def _close_gateways(monkeypatch):
    """Every gateway a test builds is closed when it ends — a ``TestClient`` not used as a context manager
    never runs the app's shutdown, and a Celery-mode gateway's reaper thread would go on polling a Redis
    server the test has already stopped (a "reaper round failed" traceback after the run)."""
    from services.gateway.runtime import Gateway

    made: list = []
    init = Gateway.__init__

    def tracked(self, *args, **kwargs) -> None:
        init(self, *args, **kwargs)
        made.append(self)

    monkeypatch.setattr(Gateway, "__init__", tracked)
    yield
    for gw in made:
        gw.close()
