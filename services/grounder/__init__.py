"""3D affordance grounding: point maps, registration, multi-view rendering, back-projection, fusion."""
