"""Segmenter backends: ``oracle`` (scene-kit labels) here; SAM3 (transformers) arrives with its issue."""
