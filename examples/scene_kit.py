"""Sample a scene-kit scene (deterministic in its seed), render it and write its folder."""

from services.simulator.io import write_scene
from services.simulator.scene import sample_scene

scene = sample_scene("pour", seed=7, occlusion=0.3)
obs = scene.render()  # RenderResult: obs.rgb[0], obs.depth[0], obs.instance[0], obs.part[0]
write_scene(scene, "out/pour-7", overwrite=True)
print(scene.instruction, "->", [o.name for o in scene.objects])
