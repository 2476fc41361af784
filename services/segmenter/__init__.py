"""Segmentation: object masks in the observation and part masks in the rendered views."""
