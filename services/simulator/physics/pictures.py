"""Pictures of an episode: its key frames (after the grasp, at each key pose, at the end) rendered from the
simulated poses with the project's CPU ray caster (``common.render``) — the scene's objects with their
colours and the Panda's links (its collision meshes) — as a labelled PNG strip and an animated GIF.

The view is a fixed overview of the workcell (from the robot's front right, above the table), 480 × 360.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np

from services.common.camera import Intrinsics, look_at
from services.common.render import RaycastRenderer, RenderMesh
from services.common.robot import PANDA_DIR
from services.simulator.scene import Scene

VIEW = Intrinsics.from_fov(480, 360, 55.0)
EYE, LOOK = np.array([1.35, -0.95, 0.85]), np.array([0.45, 0.0, 0.12])
_LINK_MESH = {f"panda_link{i}": f"link{i}.stl" for i in range(8)} | {
    "panda_hand": "hand.stl",
    "panda_leftfinger": "finger.stl",
    "panda_rightfinger": "finger.stl",
}


@lru_cache(maxsize=16)
def _link_mesh(link: str) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    m = trimesh.load(PANDA_DIR / "meshes" / _LINK_MESH[link], force="mesh")
    v = np.asarray(m.vertices, dtype=np.float64)
    if link == "panda_rightfinger":  # the URDF turns the right finger's mesh by π about z
        v = v * np.array([-1.0, -1.0, 1.0])
    return v, np.asarray(m.faces, dtype=np.int64)


def render_frame(scene: Scene, poses: dict[str, list]) -> np.ndarray:
    """(360, 480, 3) uint8: the objects and the robot at ``poses`` (body name or ``panda:<link>`` → T)."""
    meshes = []
    for k, o in enumerate(scene.objects, start=1):
        T = np.asarray(poses.get(o.category, o.T_world_object), dtype=np.float64)
        meshes.append(
            RenderMesh(o.mesh.vertices @ T[:3, :3].T + T[:3, 3], o.mesh.faces, k, o.mesh.vertex_colors)
        )
    for i, (name, T) in enumerate(p for p in poses.items() if p[0].startswith("panda:")):
        link = name.split(":", 1)[1]
        if link not in _LINK_MESH:
            continue
        v, f = _link_mesh(link)
        T = np.asarray(T, dtype=np.float64)
        grey = np.full((len(v), 3), 0.93 if "finger" not in link else 0.35)
        meshes.append(RenderMesh(v @ T[:3, :3].T + T[:3, 3], f, 100 + i, grey))
    table = np.array([[-0.3, -0.7, -0.001], [1.1, -0.7, -0.001], [1.1, 0.7, -0.001], [-0.3, 0.7, -0.001]])
    meshes.append(RenderMesh(table, np.array([[0, 1, 2], [0, 2, 3]]), 99, np.full((4, 3), 0.62)))
    return RaycastRenderer(meshes).render(VIEW, [look_at(EYE, LOOK)]).rgb[0]


def episode_pictures(
    scene: Scene, key_frames: list, out_stem: Path, max_frames: int = 6
) -> tuple[Path, Path]:
    """Write ``out_stem``.png (a labelled strip) and ``out_stem``.gif; returns both paths."""
    from PIL import Image, ImageDraw

    frames = list(key_frames)
    if len(frames) > max_frames:  # keep the first, the last and evenly spaced ones between
        idx = np.unique(np.linspace(0, len(frames) - 1, max_frames).round().astype(int))
        frames = [frames[i] for i in idx]
    images = []
    for name, poses in frames:
        im = Image.fromarray(render_frame(scene, poses))
        ImageDraw.Draw(im).text((8, 6), name, fill=(20, 20, 20))
        images.append(im)
    out_stem = Path(out_stem)
    out_stem.parent.mkdir(parents=True, exist_ok=True)
    strip = Image.new("RGB", (sum(i.width for i in images), images[0].height), (255, 255, 255))
    x = 0
    for im in images:
        strip.paste(im, (x, 0))
        x += im.width
    png, gif = out_stem.with_suffix(".png"), out_stem.with_suffix(".gif")
    strip.save(png)
    images[0].save(gif, save_all=True, append_images=images[1:], duration=700, loop=0)
    return png, gif
