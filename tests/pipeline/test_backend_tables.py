"""Every backend table entry resolves to a class that the settings can build and that has the service
Protocol's methods; oracle backends refuse an uploaded image with a clear error."""

from __future__ import annotations

import importlib

import numpy as np
import pytest

from services.common.errors import InvalidInputError
from services.common.observation import Observation
from services.common.stage_io import ObservationRecord


def _cls(path: str) -> type:
    mod, _, name = path.partition(":")
    return getattr(importlib.import_module(mod), name)


@pytest.mark.parametrize(
    ("table", "methods"),
    [
        (
            "services.reasoner.backends",
            ("from_settings", "enumerate_objects", "list_parts", "select", "warm"),
        ),
        ("services.segmenter.backends", ("from_settings", "for_observation", "for_views")),
        ("services.reconstructor.backends", ("from_settings", "for_observation")),
        ("services.common.chat", ("chat",)),
    ],
)
def test_backend_tables_resolve_to_protocol_implementations(table, methods):
    backends = importlib.import_module(table).BACKENDS
    assert backends
    for name, path in backends.items():
        cls = _cls(path)
        missing = [m for m in methods if not callable(getattr(cls, m, None))]
        assert not missing, (name, missing)


def test_oracle_backends_refuse_uploaded_images(tmp_path):
    from services.common.artifacts import ArtifactStore
    from services.reasoner.backends.knowledge import KnowledgeReasoner
    from services.reconstructor.backends.oracle import OracleBackend as OracleReconstruction
    from services.segmenter.backends.oracle import OracleBackend as OracleSegmentation

    store = ArtifactStore(tmp_path)
    rec = ObservationRecord(
        arrays=store.put_arrays(rgb=np.zeros((4, 4, 3), np.uint8), depth=np.ones((4, 4), np.float32)),
        rgb_png="0" * 64,
        intrinsics={"fx": 4.0, "fy": 4.0, "cx": 1.5, "cy": 1.5, "width": 4, "height": 4},
    )
    obs = Observation(rec, store)  # an uploaded image: no scene truth
    with pytest.raises(InvalidInputError, match="configure a VLM"):
        KnowledgeReasoner().enumerate_objects(obs)
    with pytest.raises(InvalidInputError, match="oracle segmenter needs a scene-kit scene"):
        OracleSegmentation().for_observation(obs)
    with pytest.raises(InvalidInputError, match="oracle reconstructor needs a scene-kit scene"):
        OracleReconstruction().for_observation(obs)
    assert not OracleSegmentation.serves_images and not OracleReconstruction.serves_images
