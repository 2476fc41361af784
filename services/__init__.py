"""GROW² service: open-world affordance grounding for robot tool use."""

__version__ = "0.1.0"
