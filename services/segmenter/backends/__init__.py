"""Segmenter backends, picked by ``SEGMENTER_BACKEND`` from ``BACKENDS`` (name → ``"module:Class"``; a module
is imported only when picked): ``oracle`` (scene-kit labels, the embedded default) and ``sam3``
(transformers SAM3 from a local folder)."""

from __future__ import annotations

BACKENDS: dict[str, str] = {
    "oracle": "services.segmenter.backends.oracle:OracleBackend",
    "sam3": "services.segmenter.backends.sam3:Sam3Segmenter",
}
