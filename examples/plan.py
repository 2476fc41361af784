"""Key poses, grasps and a collision-free Panda trajectory for "pound the peg with the hammer", from the
three regions in the world frame (here the scene kit's true part faces; in the service, fused regions)."""

import numpy as np
import trimesh

from services.planner.skills import RegionGeometry
from services.planner.tool_use import plan_tool_use
from services.simulator.objects import build_object
from services.simulator.scene import rot_z, translation


def placed(category: str, x: float, y: float, yaw: float = 0.0):
    """A scene-kit object lying on the table (world frame: base at the origin, z up, table at z = 0)."""
    obj = build_object(category, 0)
    T = translation([x, y, 0.0]) @ rot_z(yaw)
    return obj, trimesh.Trimesh(obj.vertices @ T[:3, :3].T + T[:3, 3], obj.faces, process=False)


def region(obj, mesh, part: str) -> RegionGeometry:
    return RegionGeometry.from_faces(
        np.asarray(mesh.vertices), obj.faces[obj.face_part == obj.part_names.index(part)]
    )


hammer, tool = placed("hammer", 0.45, 0.25, 0.3)
peg, target = placed("peg", 0.55, -0.1)
out = plan_tool_use(
    "pound",
    tool,
    target,
    region(hammer, tool, "handle"),  # where to grasp
    region(hammer, tool, "head"),  # the tool's function part
    region(peg, target, "head"),  # the target's function part
    start_q=np.array([0.0, -0.6, 0.0, -2.3, 0.0, 1.7, 0.785]),  # the arm's joints now (rad)
    table_z=0.0,  # the table top's height in the base frame (m)
)
plan = out.to_dict()
print(out.success, out.failure, len(plan["trajectory"]["positions"]), [s["type"] for s in plan["steps"]])
