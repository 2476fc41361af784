import numpy as np
import pytest

from services.common.chat.boxes import parse_boxes
from services.common.errors import AnswerError, InvalidInputError
from services.segmenter.backends.base import Instance
from services.segmenter.backends.oracle import OracleSegmenter
from services.segmenter.fallback import FallbackStats, segment_with_fallback
from services.simulator.io import load_images, load_record


def test_oracle_masks_match_the_scene_labels(scene_dir):
    rec, _ = load_record(scene_dir)
    img = load_images(scene_dir)
    objects, parts = OracleSegmenter.for_scene(rec, img["instance"], img["parts"])
    assert objects.oracle and objects.name == "oracle"
    o = rec["objects"][1]
    (inst,) = objects.segment([img["rgb"]], o["name"])[0]
    np.testing.assert_array_equal(inst.mask, img["instance"] == o["instance_id"])
    x0, y0, x1, y1 = inst.box
    ys, xs = np.nonzero(inst.mask)
    assert (x0, y0, x1, y1) == (xs.min(), ys.min(), xs.max() + 1, ys.max() + 1)
    p = o["parts"][0]
    got = parts.segment([img["rgb"]], f"{o['name']} {p['name']}")[0]
    if (img["parts"] == p["part_id"]).any():
        np.testing.assert_array_equal(got[0].mask, img["parts"] == p["part_id"])
    assert objects.segment([img["rgb"]], "unicorn") == [[]]
    with pytest.raises(InvalidInputError, match="images"):
        objects.segment([img["rgb"], img["rgb"]], "x")


class _TextBlindSegmenter:
    """A test double: text prompts score low, box prompts return the box region."""

    name = "double"

    def segment(self, images, text=None, boxes=None):
        out = []
        for k, im in enumerate(images):
            h, w = im.shape[:2]
            if boxes is None:
                m = np.zeros((h, w), bool)
                m[:2, :2] = True
                out.append([Instance.from_mask(m, 0.1, text)])
            else:
                res = []
                for x0, y0, x1, y1 in boxes[k]:
                    m = np.zeros((h, w), bool)
                    m[int(y0) : int(y1), int(x0) : int(x1)] = True
                    res.append(Instance.from_mask(m, 0.9, text))
                out.append(res)
        return out


def test_vlm_box_fallback_fires_and_is_counted():
    images = [np.zeros((40, 60, 3), np.uint8) for _ in range(3)]
    asked = []

    def ask(image, text):
        asked.append(text)
        return parse_boxes('[{"bbox_2d": [100, 250, 500, 750], "label": "handle"}]', 60, 40)

    stats = FallbackStats()
    res = segment_with_fallback(_TextBlindSegmenter(), images, "handle", ask, threshold=0.5, stats=stats)
    assert stats.fired == 3 and stats.recovered == 3 and len(asked) == 3
    assert all(r[0].box == (6.0, 10.0, 30.0, 30.0) for r in res)


def test_qwen_boxes_are_scaled_clipped_and_validated():
    assert parse_boxes('```json\n[{"bbox_2d": [0, 0, 1000, 1000]}]\n```', 640, 480) == [
        (0.0, 0.0, 640.0, 480.0)
    ]
    assert parse_boxes('[{"bbox_2d": [900, 900, 1200, -5]}]', 100, 100) == [(90.0, 0.0, 100.0, 90.0)]
    with pytest.raises(AnswerError):
        parse_boxes('[{"bbox_2d": [10, 10, 10, 10]}]', 100, 100)
    with pytest.raises(AnswerError):
        parse_boxes("no boxes", 100, 100)
