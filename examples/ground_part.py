"""Ground the cleaver's blade on a scene-kit observation without any model: classical reconstruction from the
depth, ICP registration, 8 rendered views, the CPU geometric part segmenter, back-projection and fusion."""

import numpy as np

from services.common.camera import invert
from services.common.geometry import point_map
from services.grounder.fusion import fuse
from services.grounder.registration import register
from services.grounder.views import render_views
from services.reconstructor.backends.classical import ClassicalReconstructor
from services.segmenter.geometric import segment_parts
from services.simulator.scene import sample_scene

scene = sample_scene("cut", 3)
obs = scene.render()
pm = point_map(obs.depth[0], scene.intrinsics)  # (H, W, 3) camera frame, NaN = missing
knife = next(o for o in scene.objects if o.name == "cleaver")  # the scene's cutting tool
mask = obs.instance[0] == knife.instance_id  # any segmenter's object mask
mesh = ClassicalReconstructor().reconstruct(obs.rgb[0], pm, mask, scene.intrinsics)
reg = register(mesh.vertices, mesh.faces, pm[mask], scene.intrinsics)  # reg.ok / reg.reason
v = mesh.vertices @ reg.T[:3, :3].T + reg.T[:3, 3] if reg.ok else mesh.vertices
up = invert(scene.T_world_camera)[:3, :3] @ [0, 0, 1]  # world up in the camera frame
views = render_views(v, mesh.faces, up)  # 8 views, each: depth, triangle ids, rgb
blade = segment_parts(v, mesh.faces, ["handle", "blade"], up).face_mask("blade")  # (F,) faces
tri = views.result.triangle  # (8, H, W) face id per pixel, -1 = background
masks = (tri >= 0) & blade[np.clip(tri, 0, None)]  # (8, H, W) part masks (a segmenter's, per view)
region = fuse(views.renderer, views.result, masks).with_world(scene.T_world_camera)
print(
    len(region.points),
    "points,",
    round(region.area * 1e4, 1),
    "cm²; centroid (base frame)",
    region.points_world.mean(0).round(3),
)
