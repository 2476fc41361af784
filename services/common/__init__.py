"""Shared pieces of every service: errors, cameras and SE(3), the CPU ray-cast renderer. No torch."""
