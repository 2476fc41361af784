"""SAM3 through the production loader on a tiny random model (outputs are meaningless; the path is real)."""

import numpy as np
import pytest

from services.common.errors import InvalidInputError

torch = pytest.importorskip("torch")
pytest.importorskip("torchvision")
from services.segmenter.backends.sam3 import Sam3Segmenter  # noqa: E402
from tests.tiny_models import build_tiny_sam3  # noqa: E402


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory):
    return build_tiny_sam3(tmp_path_factory.mktemp("sam3"))


def _images():
    rng = np.random.default_rng(0)
    return [
        (rng.random((64, 80, 3)) * 255).astype(np.uint8),
        (rng.random((48, 50, 3)) * 255).astype(np.uint8),
    ]


def test_text_prompts_are_batched_and_masks_keep_each_input_size(model_dir):
    seg = Sam3Segmenter(model_dir, score_threshold=0.0)
    res = seg.segment(_images(), "handle")
    assert len(res) == 2 and len(res[0]) == 5  # all 5 queries pass a zero threshold
    assert res[0][0].mask.shape == (64, 80) and res[1][0].mask.shape == (48, 50)
    assert all(0.0 <= i.score <= 1.0 and i.label == "handle" for r in res for i in r)
    assert Sam3Segmenter(model_dir, score_threshold=1.01).segment(_images(), "handle") == [[], []]


def test_box_and_text_plus_box_prompts(model_dir):
    seg = Sam3Segmenter(model_dir, score_threshold=0.0)
    boxes = [[(10, 8, 50, 40)], [(5, 5, 30, 30), (0, 0, 10, 10)]]
    assert len(seg.segment(_images(), None, boxes)) == 2
    res = seg.segment(_images(), ["blade", "rim"], boxes)
    assert res[1][0].label == "rim"
    with pytest.raises(InvalidInputError, match="boxes"):
        seg.segment(_images(), "x", [[(1, 1, 5, 5)], []])


def test_bad_inputs(model_dir, tmp_path):
    seg = Sam3Segmenter(model_dir)
    with pytest.raises(InvalidInputError, match="images"):
        seg.segment([np.zeros((4, 4), np.uint8)], "x")
    with pytest.raises(InvalidInputError, match="text"):
        seg.segment(_images(), None)
    with pytest.raises(InvalidInputError, match="model_dir"):
        Sam3Segmenter(tmp_path)
