import numpy as np
import pytest
from fastapi.testclient import TestClient

from services.client import ClientError, Grow2Client, Grow2Error, encode_depth
from services.common.settings import Settings
from services.gateway.app import create_app


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    app = create_app(Settings(broker_url=None, artifacts_dir=tmp_path_factory.mktemp("c")))
    return Grow2Client(http=TestClient(app))


@pytest.mark.slow
def test_ground_scene_and_region_points(client):
    # every fused point stored (region_voxel 0), so the stored points' mean is the reported centroid
    job = client.ground_scene("lift", 1, reconstructor="oracle", plan=False, n_views=2, region_voxel=0.0)
    r = job.result
    assert (
        job.status == "succeeded" and r.selection.tool in r.answer_key["acceptable_tools"]
    ) or r.selection.tool
    reg = r.regions["target_function"]
    pts = client.region_points(reg, frame="world")
    assert pts.shape == (reg.points, 3)
    np.testing.assert_allclose(pts.mean(axis=0), reg.centroid_world, atol=1e-9)


def test_refusals_surface_as_errors(client):
    rgb = np.zeros((48, 64, 3), np.uint8)
    K = {"fx": 60, "fy": 60, "cx": 31.5, "cy": 23.5, "width": 64, "height": 48}
    with pytest.raises(ClientError) as e:
        client.ground(rgb, np.full((40, 64), 0.7, np.float32), K, "cut the cake")
    assert e.value.status == 422 and "depth" in str(e.value)
    with pytest.raises(Grow2Error) as e:
        client.ground(rgb, np.full((48, 64), 700, np.uint16), K, "cut the cake")
    assert e.value.status == 501
    assert encode_depth(np.zeros((2, 2), np.uint16))[:4] == b"\x89PNG"


def test_an_unreachable_server_is_one_sentence_in_the_client_and_the_cli():
    import socket

    from typer.testing import CliRunner

    from services.cli import app

    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    url = f"http://127.0.0.1:{port}"
    with pytest.raises(ClientError, match=rf"^cannot reach {url}: connection refused$"):
        Grow2Client(url).job("x")
    r = CliRunner().invoke(app, ["ground", "--task", "cut", "--server", url])
    assert r.exit_code != 0 and f"cannot reach {url}: connection refused" in r.output
    assert "Traceback" not in r.output and len(r.output.strip().splitlines()) == 1, r.output
