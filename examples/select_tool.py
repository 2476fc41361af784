"""Tool and part selection with the offline knowledge reasoner, on a scene-kit scene's observed points."""

from services.common.geometry import point_map, point_normals
from services.reasoner.knowledge import Candidate, list_parts, select
from services.simulator.scene import sample_scene

scene = sample_scene("cut", 3)  # a scene-kit tabletop: a cake, candidate tools, distractors
obs = scene.render()
pm = point_map(obs.depth[0], scene.intrinsics)  # (H, W, 3) camera frame, NaN = missing
nrm = point_normals(pm)
cands = []
for o in scene.objects:  # any detector's names and masks would do
    m = (obs.instance[0] == o.instance_id) & (pm == pm).all(axis=-1)
    cands.append(Candidate(o.name, list_parts(o.name), pm[m], nrm[m]))
sel = select(scene.instruction, cands)  # Selection(target, target_part, tool, grasp_part, function_part, …)
print(
    scene.instruction,
    ":",
    sel.tool,
    sel.grasp_part,
    sel.function_part,
    "->",
    sel.target,
    sel.target_part,
    sel.task_type,
)
