"""Pour.

Description: pour the tool's content into the target container.

Randomisation: the scene kit's; the content is ``pour_max_spheres`` spheres of ``pour_sphere_radius`` (fewer
when the tool's cavity is small), placed in the lower half of the tool's cavity when the tool reaches the
pre-pour pose.

The cavity: grid points (spacing 2.2 radii) in the tool's object frame (upright) that lie inside the tool's
convex hull, at least a radius + 1.5 mm from its surface, and open upwards (a vertical ray meets no part of
the tool). The target's inner volume: its convex hull in its own frame, below its rim.

Success: at least ``pour_min_fraction`` of the spheres are inside the target's inner volume after the hold.
"""

from __future__ import annotations

import numpy as np
import trimesh

from services.simulator.physics.tasks import task
from services.simulator.physics.tasks.base import TaskCheck, TaskContext, TaskResult
from services.simulator.physics.world import PhysicsWorld, to_pose


def cavity_points(mesh, radius: float, limit: int) -> np.ndarray:
    """Up to ``limit`` sphere centres (n, 3) in the mesh's object frame filling its cavity from the bottom."""
    tm = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    lo, hi = tm.bounds
    step = 2.2 * radius
    axes = [np.arange(lo[i] + radius, hi[i] - radius + 1e-9, step) for i in range(3)]
    if any(len(a) == 0 for a in axes):
        return np.zeros((0, 3))
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    grid = grid[tm.convex_hull.contains(grid)]
    if len(grid) == 0:
        return grid
    _, dist, _ = trimesh.proximity.closest_point(tm, grid)
    grid = grid[dist > radius + 0.0015]
    if len(grid) == 0:
        return grid
    hits = tm.ray.intersects_any(grid, np.tile([0.0, 0.0, 1.0], (len(grid), 1)))
    grid = grid[~hits]
    if len(grid) == 0:
        return grid
    z0 = grid[:, 2].min()
    depth = hi[2] - z0
    grid = grid[grid[:, 2] <= z0 + 0.5 * depth]
    return grid[np.argsort(grid[:, 2], kind="stable")][:limit]


@task("pour")
class Pour(TaskCheck):
    def setup(self, world: PhysicsWorld, ctx: TaskContext) -> None:
        super().setup(world, ctx)
        th = self.th
        self.local = cavity_points(ctx.tool.mesh, th.pour_sphere_radius, th.pour_max_spheres)
        self.spheres: list = []
        self.spawned = False
        tgt = trimesh.Trimesh(ctx.target.mesh.vertices, ctx.target.mesh.faces, process=False)
        self.target_hull = tgt.convex_hull
        self.target_top = float(tgt.bounds[1][2])

    def _spawn(self, world: PhysicsWorld) -> None:
        th, sp = self.th, world.sapien
        T = self.ctx.tool.pose
        mat = sp.physx.PhysxMaterial(0.3, 0.3, 0.0)
        for k, p in enumerate(self.local @ T[:3, :3].T + T[:3, 3]):
            shape = sp.physx.PhysxCollisionShapeSphere(th.pour_sphere_radius, mat)
            shape.set_density(th.pour_sphere_density)
            comp = sp.physx.PhysxRigidDynamicComponent()
            comp.attach(shape)
            e = sp.Entity()
            e.set_name(f"sphere{k}")
            e.add_component(comp)
            M = np.eye(4)
            M[:3, 3] = p
            e.set_pose(to_pose(M))
            world.scene.add_entity(e)
            self.spheres.append(e)
        self.spawned = True

    def on_step(self, world: PhysicsWorld, segment: str) -> None:
        if not self.spawned and segment == "post-pour":  # the tool has just reached the pre-pour pose
            self._spawn(world)

    def inside_target(self) -> int:
        if not self.spheres:
            return 0
        T = np.linalg.inv(self.ctx.target.pose)
        P = np.array([np.asarray(e.get_pose().p, dtype=np.float64) for e in self.spheres])
        local = P @ T[:3, :3].T + T[:3, 3]
        ok = self.target_hull.contains(local) & (local[:, 2] <= self.target_top)
        return int(ok.sum())

    def evaluate(self, world: PhysicsWorld, execution) -> TaskResult:
        n = len(self.spheres)
        inside = self.inside_target()
        frac = inside / n if n else 0.0
        flags = {"content_placed": n > 0, "poured_in": n > 0 and frac >= self.th.pour_min_fraction}
        return TaskResult(all(flags.values()), flags, {"spheres": n, "inside": inside, "fraction": frac})
