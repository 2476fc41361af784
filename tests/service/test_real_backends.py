"""Real model backends in real worker processes: tiny random Qwen3-VL and SAM3 saved to folders and
loaded by the production loaders (the weights are noise, so the answers are too). Readiness reports the
loaded models, and a job on an image fails at its first model stage with a reason, because the noise is
validated and refused rather than passed on."""

from __future__ import annotations

import base64
import io
import time

import numpy as np
import pytest
from PIL import Image

from tests.service.conftest import gateway_for

pytest.importorskip("torch")
pytest.importorskip("torchvision")
pytestmark = [pytest.mark.integration, pytest.mark.slow]

ALL = "reasoner,segmenter,reconstructor,grounder,planner,simulator"


@pytest.fixture(scope="module")
def model_env(tmp_path_factory):
    from tests.tiny_models import build_tiny_qwen3vl, build_tiny_sam3

    return {
        "REASONER_BACKEND": "qwen3vl",
        "REASONER_MODEL_DIR": str(build_tiny_qwen3vl(tmp_path_factory.mktemp("qwen"))),
        "REASONER_MAX_NEW_TOKENS": "8",
        "REASONER_MAX_REASKS": "1",
        "SEGMENTER_BACKEND": "sam3",
        "SEGMENTER_MODEL_DIR": str(build_tiny_sam3(tmp_path_factory.mktemp("sam3"))),
        "SEGMENTER_VLM_BACKEND": "none",
    }


def _b64_png(a: np.ndarray) -> str:
    buf = io.BytesIO()
    Image.fromarray(a).save(buf, format="PNG")
    return base64.b64encode(buf.getvalue()).decode()


def test_tiny_models_load_in_workers_and_their_noise_fails_the_job_with_a_reason(
    service_env, workers, model_env
):
    from services.simulator.scene import sample_scene

    workers.start(ALL, "models", extra_env=model_env)
    workers.wait_ready(ALL.split(","), timeout=240)
    # The gateway's own environment has no model settings: it accepts the image because the workers'
    # heartbeats report a VLM and SAM3.
    client = gateway_for(service_env)
    ready = client.get("/readyz").json()
    assert ready["ready"], ready
    assert "qwen3vl" in ready["models"]["reasoner"] and "sam3" in ready["models"]["segmenter"]
    s = sample_scene("cut", 0)
    obs = s.render()
    body = {
        "observation": {
            "rgb": _b64_png(obs.rgb[0]),
            "depth": _b64_png(np.round(obs.depth[0] * 1000).astype(np.uint16)),
            "intrinsics": s.intrinsics.model_dump(),
        },
        "instruction": "cut the cake",
        "options": {"plan": False, "n_views": 2},
    }
    r = client.post("/v1/jobs", json=body)
    assert r.status_code == 202, r.text
    job_id = r.json()["id"]
    deadline = time.time() + 240
    while (job := client.get(f"/v1/jobs/{job_id}").json())["status"] not in ("succeeded", "failed"):
        assert time.time() < deadline, job
        time.sleep(0.3)
    assert job["status"] == "failed"
    assert job["error"].startswith("enumerate: ") and "valid answer" in job["error"], job["error"]
    evs = client.get(f"/v1/jobs/{job_id}/events").text
    assert evs.count('"status":"failed"') == 1
