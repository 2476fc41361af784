"""A finished job as a Rerun recording (``.rrd``, ``rerun-sdk``: the ``rerun`` extra), for the viewer many
robotics labs already use: ``rerun job.rrd``.

Entities (base frame = ``world``, z up, metres):
- ``world/camera``: its pose, pinhole intrinsics, the RGB and depth images, the object masks;
- ``world/tool``, ``world/target``: the registered meshes (the tool follows the hand after the grasp);
- ``world/tool/regions/<key>``, ``world/regions/target_function``: the regions' points (the tool's move
  with it);
- ``world/poses/<name>``: grasp and key poses as axes;
- ``world/robot/<link>``: the Panda's links, posed per waypoint on the ``plan_time`` timeline;
- ``plan/joints/<joint>``: joint positions (rad); ``summary``: the selection and the plan's outcome.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from services.common.observation import rle_decode
from services.common.robot import ARM_JOINTS
from services.pipeline.report import plan_verdict
from services.pipeline.viewer import MESH_COLORS, REGION_COLORS, kinematics, robot_link_poses

# The registered meshes' base-frame GLBs are turned to glTF's y-up (grounder/export.GLTF_FROM_BASE); this turns
# them back (y → z) in the recording.
_BASE_FROM_GLTF = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])
_CAMERA_FROM_GLTF = np.diag([1.0, -1.0, -1.0])


def available() -> bool:
    """Whether ``rerun-sdk`` is installed (``pip install 'grow2[rerun]'``)."""
    try:
        import rerun  # noqa: F401
    except ImportError:
        return False
    return True


def _axes(rr, rec, path: str, T: np.ndarray, length: float = 0.05) -> None:
    R, t = T[:3, :3], T[:3, 3]
    rec.log(
        path,
        rr.Arrows3D(
            origins=[t, t, t],
            vectors=(R * length).T,
            colors=[(230, 40, 40), (40, 200, 40), (40, 80, 230)],
            radii=0.002,
        ),
        static=True,
    )


def write_rrd(result: dict, get_bytes, get_arrays, path: Path) -> Path:
    """Write ``result`` (a succeeded job's) and its artifacts (``get_bytes(id) -> bytes``, ``get_arrays(id)
    -> dict``) to the ``.rrd`` file ``path``."""
    import rerun as rr

    obs = result["observation"]
    sel = result["selection"]
    plan = result.get("plan") or {}
    rec = rr.RecordingStream("grow2", recording_id=None)
    rec.save(str(path))
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    rec.log(
        "summary",
        rr.TextDocument(
            f"# {result['instruction']}\n\ntool **{sel['tool']}** (grasp {sel['grasp_part']}, act "
            f"{sel['function_part']}) → target **{sel['target']}** ({sel['target_part']}), task "
            f"{sel['task_type']}\n\nplan: {plan_verdict(result.get('plan'), requested=False)}",
            media_type=rr.MediaType.MARKDOWN,
        ),
        static=True,
    )
    T = np.asarray(obs["T_world_camera"]) if obs.get("T_world_camera") is not None else np.eye(4)
    K = obs["intrinsics"]
    rec.log("world/camera", rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]), static=True)
    rec.log(
        "world/camera",
        rr.Pinhole(
            image_from_camera=[[K["fx"], 0, K["cx"]], [0, K["fy"], K["cy"]], [0, 0, 1]],
            resolution=[K["width"], K["height"]],
            camera_xyz=rr.ViewCoordinates.RDF,
        ),
        static=True,
    )
    images = get_arrays(obs["arrays"])
    rec.log("world/camera/rgb", rr.Image(images["rgb"]), static=True)
    rec.log("world/camera/depth", rr.DepthImage(images["depth"], meter=1.0), static=True)
    names = [n for n, o in result.get("objects", {}).items() if o.get("rle")]
    if names:
        labels = np.zeros(images["depth"].shape, np.uint16)
        for i, n in enumerate(names, 1):
            labels[rle_decode(result["objects"][n]["rle"])] = i
        rec.log(
            "world/camera",
            rr.AnnotationContext([(i, n) for i, n in enumerate(names, 1)]),
            static=True,
        )
        rec.log("world/camera/masks", rr.SegmentationImage(labels, opacity=0.5), static=True)
    for role, m in result.get("meshes", {}).items():
        # The base-frame GLB, or without a camera pose the camera-frame one (then world = camera frame).
        glb, undo = (m["glb_world"], _BASE_FROM_GLTF) if m.get("glb_world") else (m["glb"], _CAMERA_FROM_GLTF)
        rec.log(f"world/{role}", rr.Transform3D(translation=[0.0, 0.0, 0.0]), static=True)
        rec.log(f"world/{role}/mesh", rr.Transform3D(mat3x3=undo), static=True)
        rec.log(
            f"world/{role}/mesh",
            rr.Asset3D(
                contents=get_bytes(glb), media_type="model/gltf-binary", albedo_factor=MESH_COLORS.get(role)
            ),
            static=True,
        )
    for key, r in result.get("regions", {}).items():
        a = get_arrays(r["artifacts"]["data"])
        if "points_world" in a:
            # The tool's regions hang under world/tool, so they move with it once grasped.
            parent = "world/tool/regions" if key.startswith("tool_") else "world/regions"
            rec.log(
                f"{parent}/{key}",
                rr.Points3D(a["points_world"], colors=REGION_COLORS.get(key), radii=0.0015),
                static=True,
            )
    if plan.get("grasp"):
        _axes(rr, rec, "world/poses/grasp", np.asarray(plan["grasp"]["T_world_ee"]))
    for e in plan.get("ee_poses", []):
        _axes(rr, rec, f"world/poses/{e['name']}", np.asarray(e["T_world_ee"]))
    frames = robot_link_poses(plan)
    if frames is not None:
        links, poses, times, attach, hand = frames
        for name, (stl, origin) in kinematics().meshes.items():
            rec.log(
                f"world/robot/{name}/mesh",
                rr.Transform3D(translation=origin[:3, 3], mat3x3=origin[:3, :3]),
                static=True,
            )
            rec.log(f"world/robot/{name}/mesh", rr.Asset3D(path=stl), static=True)
        q = np.asarray(plan["trajectory"]["positions"])
        tool_from_hand = None
        if attach is not None and attach > 0:
            tool_from_hand = np.linalg.inv(poses[attach - 1, hand])
        for i, t in enumerate(times):
            rec.set_time("plan_time", duration=float(t))
            for k, name in enumerate(links):
                P = poses[i, k]
                rec.log(f"world/robot/{name}", rr.Transform3D(translation=P[:3, 3], mat3x3=P[:3, :3]))
            if tool_from_hand is not None and i >= attach:
                M = poses[i, hand] @ tool_from_hand
                rec.log("world/tool", rr.Transform3D(translation=M[:3, 3], mat3x3=M[:3, :3]))
            for j, name in enumerate(ARM_JOINTS):
                rec.log(f"plan/joints/{name}", rr.Scalars(float(q[i, j])))
    rec.flush()
    rec.disconnect()
    return Path(path)


def rrd_bytes(result: dict, get_bytes, get_arrays) -> bytes:
    """The recording as bytes (written through a temporary file)."""
    with tempfile.TemporaryDirectory() as d:
        return write_rrd(result, get_bytes, get_arrays, Path(d) / "job.rrd").read_bytes()
