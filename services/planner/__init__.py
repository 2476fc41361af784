"""Low-level skills (paper appendix): key poses per task from affordance regions, grasps, motion."""
