"""Cut.

Description: bring the tool's sharp function part down through the target (a cake, bread, dough…).

Randomisation: the scene kit's.

Model: rigid bodies cannot be cut, so the tool and the target do not collide (both are in one collision
group that ignores itself) and the check measures the blade's path against the target's box: every step 800
surface points of the tool's function part are expressed in the target's frame; a point inside its
object-frame bounding box has entered it. The handle is held to what it touches: 800 points of the grasp part
are tested against the target's solid (``SolidVolume``: inside its closed surfaces), not its box — a loaf is
an ellipsoid, a cake a cylinder, and a handle passing over a box corner beside them touched nothing.

Success: the function part went at least ``cut_min_depth`` below the target's top, its entered vertices
spanned at least ``cut_min_width_fraction`` of the shorter of the target's extent and the blade's along the
blade's long axis (a short blade cuts a wide cake as far as it reaches) — the horizontal principal axis of
the function part, in the target's frame, at the first step it enters the box (not as the tool lay on the
table: a plan may turn the blade about the vertical before it cuts) — and the grasp part (the handle)
never entered the target's solid.
"""

from __future__ import annotations

import contextlib

import numpy as np
import trimesh
from scipy.spatial import ConvexHull, QhullError

from services.common.geometry import sample_surface
from services.simulator.physics.tasks import task
from services.simulator.physics.tasks.base import TaskCheck, TaskContext, TaskResult
from services.simulator.physics.world import PhysicsWorld

NO_SELF = 1 << 29  # collision group 2 bit: shapes that share it never collide


def _samples(mesh, part: int, n: int = 800) -> np.ndarray:
    """(n, 3) area-uniform surface points of one part (object frame); none when the part does not exist."""
    faces = mesh.faces[mesh.face_part == part]
    if len(faces) == 0:
        return np.zeros((0, 3))
    return sample_surface(mesh.vertices, faces, n, seed=0)[0]


class SolidVolume:
    """Point membership in a mesh's solid (object frame): the union of its connected components, each a
    closed surface tested by ray parity (open3d, Embree) — or, for a component that is not closed, its
    convex hull (none for a flat one). Overlapping components (a cake's torus of cream on its top) count
    once."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray) -> None:
        import open3d as o3d

        self.scenes, self.planes = [], []
        tm = trimesh.Trimesh(np.asarray(vertices, dtype=np.float64), np.asarray(faces), process=True)
        for comp in tm.split(only_watertight=False):
            if comp.is_watertight and comp.volume > 0:
                sc = o3d.t.geometry.RaycastingScene()
                sc.add_triangles(
                    o3d.core.Tensor(np.asarray(comp.vertices, dtype=np.float32)),
                    o3d.core.Tensor(np.asarray(comp.faces, dtype=np.uint32)),
                )
                self.scenes.append(sc)
            elif len(comp.vertices) >= 4:
                with contextlib.suppress(QhullError):  # flat (a sheet): it has no inside
                    self.planes.append(ConvexHull(comp.vertices).equations)

    def contains(self, p: np.ndarray) -> np.ndarray:
        """(n,) bool: whether each point of p (n, 3) m lies inside the solid."""
        import open3d as o3d

        p = np.asarray(p, dtype=np.float64).reshape(-1, 3)
        out = np.zeros(len(p), bool)
        if not len(p):
            return out
        q = o3d.core.Tensor(p.astype(np.float32))
        for sc in self.scenes:
            out |= sc.compute_occupancy(q, nsamples=3).numpy() > 0.5
        for eq in self.planes:
            out |= ((p @ eq[:, :3].T + eq[:, 3]) <= 1e-6).all(axis=1)
        return out


def _ignore_each_other(*bodies) -> None:
    for b in bodies:
        for sh in b.component.get_collision_shapes():
            g = list(sh.get_collision_groups())
            g[2] |= NO_SELF
            sh.set_collision_groups(g)


@task("cut")
class Cut(TaskCheck):
    def setup(self, world: PhysicsWorld, ctx: TaskContext) -> None:
        super().setup(world, ctx)
        _ignore_each_other(ctx.tool, ctx.target)
        m = ctx.target.mesh
        self.lo, self.hi = m.vertices.min(axis=0), m.vertices.max(axis=0)
        self.volume = SolidVolume(m.vertices, m.faces)
        tm = ctx.tool.mesh
        self.fn_local = _samples(tm, ctx.tool_function)
        self.grasp_local = _samples(tm, ctx.tool_grasp)
        self.depth = 0.0
        self.handle_in = False
        self.entered: list[np.ndarray] = []
        self.axis = None

    def _in_target(
        self, local_tool: np.ndarray, solid: bool = False, T: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """(points in the target's frame (n, 3), whether each is in its box — or, with ``solid``, its
        solid). ``T``: T_target_tool (4, 4) when the caller has it (else read from the bodies)."""
        if T is None:
            T = np.linalg.inv(self.ctx.target.pose) @ self.ctx.tool.pose
        p = local_tool @ T[:3, :3].T + T[:3, 3]
        inside = ((p >= self.lo) & (p <= self.hi)).all(axis=1)  # the box first: cheap, most steps nothing
        if solid and inside.any():
            inside[inside] = self.volume.contains(p[inside])
        return p, inside

    def on_step(self, world: PhysicsWorld, segment: str) -> None:
        T = np.linalg.inv(self.ctx.target.pose) @ self.ctx.tool.pose  # once per step, for both parts
        p, inside = self._in_target(self.fn_local, T=T)
        if self.axis is None and inside.any() and len(p) > 2:  # the blade's long axis as it enters
            c = p[:, :2] - p[:, :2].mean(axis=0)
            self.axis = np.linalg.svd(c, full_matrices=False)[2][0]
            self.blade_length = float(np.ptp(p[:, :2] @ self.axis))
        if inside.any():
            self.depth = max(self.depth, float(self.hi[2] - p[inside, 2].min()))
            self.entered.append(p[inside, :2])
        if not self.handle_in and len(self.grasp_local):
            _, g_in = self._in_target(self.grasp_local, solid=True, T=T)
            self.handle_in = bool(g_in.any())

    def evaluate(self, world: PhysicsWorld, execution) -> TaskResult:
        th = self.th
        width_frac = 0.0
        if self.entered and self.axis is not None:
            pts = np.concatenate(self.entered)
            a = self.axis
            ext = np.abs(a[0]) * (self.hi[0] - self.lo[0]) + np.abs(a[1]) * (self.hi[1] - self.lo[1])
            ext = min(ext, self.blade_length)
            proj = pts @ a
            width_frac = float(np.ptp(proj) / ext) if ext > 0 else 0.0
        flags = {
            "deep_enough": self.depth >= th.cut_min_depth,
            "wide_enough": width_frac >= th.cut_min_width_fraction,
            "handle_stayed_out": not self.handle_in,
        }
        return TaskResult(all(flags.values()), flags, {"depth_m": self.depth, "width_fraction": width_frac})
