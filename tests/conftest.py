import pytest

from services.simulator.io import write_scene
from services.simulator.scene import sample_scene


@pytest.fixture(scope="session")
def scene_dir(tmp_path_factory):
    """One occluded cut scene written to disk, shared by the read-only tests."""
    out = tmp_path_factory.mktemp("scenes") / "cut-3"
    write_scene(sample_scene("cut", 3, occlusion=0.4), out)
    return out
