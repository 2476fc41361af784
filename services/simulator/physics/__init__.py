"""The SAPIEN evaluation worker's physics: scene-kit scenes as rigid bodies with convex collision pieces, the
Franka Panda from the planner's own URDF under PD control, a planned trajectory executed as returned, and a
task check per task type. Pure logic (sapien, numpy): no Celery, no FastAPI.

SAPIEN 3.0.3 runs on the CPU (``PhysxCpuSystem``); nothing here creates a render device.
"""
