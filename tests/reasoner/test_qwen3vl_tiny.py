"""Qwen3-VL through the production loader on a tiny random model (the answers are noise; the path is real)."""

import io

import numpy as np
import pytest
from PIL import Image

torch = pytest.importorskip("torch")
pytest.importorskip("torchvision")
from services.common.chat.qwen3vl import Qwen3VL  # noqa: E402
from services.reasoner.parsing import AnswerError  # noqa: E402
from services.reasoner.questions import ReasonerError, select_tool  # noqa: E402
from tests.tiny_models import build_tiny_qwen3vl  # noqa: E402


@pytest.fixture(scope="module")
def vlm(tmp_path_factory):
    return Qwen3VL(build_tiny_qwen3vl(tmp_path_factory.mktemp("qwen")), max_new_tokens=6)


def _png(h=64, w=96):
    buf = io.BytesIO()
    Image.fromarray((np.random.default_rng(0).random((h, w, 3)) * 255).astype(np.uint8)).save(
        buf, format="PNG"
    )
    return buf.getvalue()


def test_chat_with_an_image_generates_bounded_text(vlm, monkeypatch):
    # Count the tokens generate() really adds (re-tokenising decoded noise is not a bound: random byte
    # tokens decode to replacement characters that tokenise into more tokens).
    real, seen = vlm.model.generate, {}

    def spy(**kw):
        out = real(**kw)
        seen["new"] = out.shape[1] - kw["input_ids"].shape[1]
        return out

    monkeypatch.setattr(vlm.model, "generate", spy)
    out = vlm.chat("You are a vision assistant.", "List the objects.", [_png()])
    assert isinstance(out, str)
    assert 1 <= seen["new"] <= 6  # max_new_tokens


def test_an_unusable_answer_is_rejected_not_passed_on(vlm):
    with pytest.raises(AnswerError):
        vlm.ask_boxes(np.zeros((40, 60, 3), np.uint8), "handle")
    with pytest.raises(ReasonerError, match="no valid answer"):
        select_tool(vlm, _png(), "cut the cake", {"cake": ["frosting"], "plate": ["rim"]}, max_reasks=1)


def test_sampling_is_seeded_so_a_trial_repeats_and_trials_differ(tmp_path_factory, monkeypatch):
    """Temperature above 0: generate() samples; one seed gives one answer, other seeds other answers."""
    hot = Qwen3VL(build_tiny_qwen3vl(tmp_path_factory.mktemp("qwen-hot")), max_new_tokens=6, temperature=1.0)
    real, kwargs = hot.model.generate, {}

    def spy(**kw):
        kwargs.update(kw)
        return real(**kw)

    monkeypatch.setattr(hot.model, "generate", spy)
    png = _png()
    first = hot.chat("sys", "List the objects.", [png], seed=3)
    assert kwargs["do_sample"] is True and kwargs["temperature"] == 1.0
    assert hot.chat("sys", "List the objects.", [png], seed=3) == first
    answers = {hot.chat("sys", "List the objects.", [png], seed=s) for s in range(6)}
    assert len(answers) > 1
