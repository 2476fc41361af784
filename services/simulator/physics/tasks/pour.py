"""Pour.

Description: pour the tool's content into the target container.

Randomisation: the scene kit's; the content is ``pour_max_spheres`` spheres of ``pour_sphere_radius`` (fewer
when the tool's cavity is small), placed in the lower half of the tool's cavity when the tool reaches the
pre-pour pose. The content stands for a liquid: the spheres are small (3 mm: 5 mm ones arch and jam in a
bottle's 20–26 mm neck) and frictionless (``pour_sphere_friction``; with 0.3 they stay put on a mug's wall
tipped 20° past vertical).

The cavity: grid points (spacing 2.2 radii) in the tool's object frame (upright) that lie inside the tool's
convex hull, at least a radius + 1.5 mm from its surface, enclosed by the tool (rays straight down and in 8
horizontal directions all meet it: not beside or under it) and not inside its material (inside none of the
closed primitives it is built from).
A closed solid (the scene kit's kettle and teapot, lidded) therefore has no cavity: the check cannot judge a
pour with it (``cannot_judge``), and the physics benchmark admits no scene where it is acceptable. The
target's inner volume: its convex hull in its own frame, below its rim.

Success: at least ``pour_min_fraction`` of the spheres are inside the target's inner volume after the hold.
"""

from __future__ import annotations

import numpy as np
import trimesh

from services.simulator.physics.tasks import task
from services.simulator.physics.tasks.base import TaskCheck, TaskContext, TaskResult
from services.simulator.physics.world import PhysicsWorld, to_pose


def _in_material(mesh, points: np.ndarray) -> np.ndarray:
    """(n,) bool: each point (object frame) lies inside one of the closed primitives the object is built
    from (``PartMesh.pieces``; the whole mesh when it records none)."""
    sources = mesh.pieces or [(0, mesh.vertices, mesh.faces)]
    inside = np.zeros(len(points), bool)
    for _, v, f in sources:
        tm = trimesh.Trimesh(v, f, process=True)
        if tm.is_watertight and tm.volume > 0:
            inside |= tm.contains(points)
    return inside


def _enclosed(mesh, tm: trimesh.Trimesh, points: np.ndarray) -> np.ndarray:
    """(n,) bool: each point (object frame) is enclosed by the mesh below and on every side, and is not in
    its material (see the module docstring)."""
    ok = ~_in_material(mesh, points)
    for a in np.linspace(0.0, 2 * np.pi, 8, endpoint=False):
        ok &= tm.ray.intersects_any(points, np.tile([np.cos(a), np.sin(a), 0.0], (len(points), 1)))
    ok &= tm.ray.intersects_any(points, np.tile([0.0, 0.0, -1.0], (len(points), 1)))
    return ok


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
    grid = grid[_enclosed(mesh, tm, grid)]
    if len(grid) == 0:
        return grid
    z0 = grid[:, 2].min()
    depth = hi[2] - z0
    grid = grid[grid[:, 2] <= z0 + 0.5 * depth]
    return grid[np.argsort(grid[:, 2], kind="stable")][:limit]


@task("pour")
class Pour(TaskCheck):
    def cannot_judge(self, tool_mesh) -> str | None:
        if len(cavity_points(tool_mesh, self.th.pour_sphere_radius, 1)) == 0:
            return (
                f"a {tool_mesh.category} has no open cavity to hold the content (a closed body pours by its "
                "spout, which the simulated content does not pass)"
            )
        return None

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
        mat = sp.physx.PhysxMaterial(th.pour_sphere_friction, th.pour_sphere_friction, 0.0)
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
