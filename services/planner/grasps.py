"""Antipodal grasp sampling for the Franka Panda gripper inside the tool's grasp region.

Gripper geometry comes from the Panda URDF (``assets/panda``): the ``panda_hand`` frame has its z axis
along the approach (towards the fingertips) and the fingers slide along ±y; each finger opens 0–0.04 m
(max opening 0.08 m); the finger links sit 0.0584 m along z and the grasp point (``panda_grasptarget``,
between the fingertip pads) is 0.105 m along z. Grasps are returned as ranked ``T_world_ee`` poses of
``panda_hand`` (what mplib plans for), with the opening width.

Sampling: points of the grasp region with their outward normals n₁; a ray from each into the tool
(along −n₁) finds the opposite surface point p₂ (normal n₂) where it leaves the tool — and, when it
crosses a cavity (a walled bottle: one wall, its inside, the far wall), also where it leaves the far
wall, so a walled vessel is held across its outside, not only pinched across one wall (those pairs come
after all the others). A pair is antipodal when both normals lie within the friction cone of the contact
line and the width fits. Approach directions are sampled about
the contact line; each candidate is checked for collisions of the hand and open fingers with the tool and
the rest of the scene (FCL), and scored by antipodality, approach from above and closeness to the region
centre.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import open3d as o3d
import trimesh
from scipy.spatial import cKDTree
from trimesh.collision import mesh_to_BVH, mesh_to_convex

from services.common.errors import InvalidInputError
from services.common.robot import FINGER_Z, MAX_OPENING, PANDA_DIR, TCP_Z
from services.planner.config import GraspSettings

ASSETS = PANDA_DIR


def finger_opening(width: float, clearance: float) -> float:
    """Per-finger joint position (m) that leaves ``clearance`` m beside each side of a part ``width`` m wide
    (at most the Panda's 0.04)."""
    return float(min(MAX_OPENING / 2, width / 2 + clearance))


@dataclass
class Grasp:
    """``T_world_ee`` (4, 4) of panda_hand; ``width`` m between the contacts; contact points (2, 3); score."""

    T_world_ee: np.ndarray
    width: float
    contacts: np.ndarray
    score: float
    details: dict = field(default_factory=dict)

    @property
    def opening(self) -> float:
        """Per-finger joint position (m) to command before closing: half the width plus the clearance."""
        return finger_opening(self.width, self.details.get("clearance", 0.004))

    @property
    def tcp(self) -> np.ndarray:
        """The contact line's centre (3,), world frame: ``details['depth']`` m along the hand's z."""
        depth = self.details.get("depth", TCP_Z)
        return self.T_world_ee[:3, :3] @ [0.0, 0.0, depth] + self.T_world_ee[:3, 3]


def grasps_to_arrays(grasps: list[Grasp]) -> dict[str, np.ndarray]:
    """Ranked grasps as arrays for the artifact store: ``T_world_ee`` (N, 4, 4), ``width`` (N,), ``contacts``
    (N, 2, 3), ``score`` (N,) and one (N,) array per float detail (``detail_<name>``)."""
    keys = sorted({k for g in grasps for k in g.details})
    return {
        "T_world_ee": np.array([g.T_world_ee for g in grasps]).reshape(-1, 4, 4),
        "width": np.array([g.width for g in grasps], dtype=np.float64),
        "contacts": np.array([g.contacts for g in grasps]).reshape(-1, 2, 3),
        "score": np.array([g.score for g in grasps], dtype=np.float64),
        **{f"detail_{k}": np.array([g.details.get(k, np.nan) for g in grasps]) for k in keys},
    }


def grasps_from_arrays(a: dict[str, np.ndarray]) -> list[Grasp]:
    """The inverse of :func:`grasps_to_arrays` (same order, same values)."""
    keys = [k for k in a if k.startswith("detail_")]
    return [
        Grasp(
            np.asarray(a["T_world_ee"][i]),
            float(a["width"][i]),
            np.asarray(a["contacts"][i]),
            float(a["score"][i]),
            {k[7:]: float(a[k][i]) for k in keys if np.isfinite(a[k][i])},
        )
        for i in range(len(a["width"]))
    ]


class GraspSampler(Protocol):
    """``sample(tool_mesh (world), grasp_points (N, 3), grasp_normals (N, 3), obstacles, table_height,
    cloud, demote, seen) → ranked grasps``; ``cloud`` (M, 3): observed points of the other objects (world),
    or None; ``demote``: grasps the task would rather not use (ranked after the others), or None; ``seen``
    (K, 3): the tool's own observed points (world), or None."""

    def sample(
        self,
        tool: trimesh.Trimesh,
        points: np.ndarray,
        normals: np.ndarray,
        obstacles: list[trimesh.Trimesh],
        table_height: float | None = 0.0,
        cloud: np.ndarray | None = None,
        demote: Callable[[Grasp], bool] | None = None,
        seen: np.ndarray | None = None,
    ) -> list[Grasp]: ...


def fcl_geometry(mesh: trimesh.Trimesh):
    """The FCL geometry trimesh's ``CollisionManager`` would build: a ``Convex`` for a convex mesh, else a
    BVH."""
    return mesh_to_convex(mesh) if mesh.is_convex else mesh_to_BVH(mesh)


class _World:
    """Static meshes (the tool where it lies, the obstacles) in one FCL broad-phase manager; ``hits(bvh, T)``
    says whether a BVH at pose ``T`` (4, 4) touches any of them (what trimesh's ``in_collision_single``
    answers, without rebuilding the query mesh's BVH each time)."""

    def __init__(self, meshes: list[trimesh.Trimesh]) -> None:
        import fcl

        self._fcl = fcl
        self.objects = [fcl.CollisionObject(fcl_geometry(m), fcl.Transform()) for m in meshes]
        self.manager = fcl.DynamicAABBTreeCollisionManager()
        self.manager.registerObjects(self.objects)
        self.manager.setup()

    def hits(self, bvh, T: np.ndarray) -> bool:
        fcl = self._fcl
        query = fcl.CollisionObject(bvh, fcl.Transform(T[:3, :3], T[:3, 3]))
        data = fcl.CollisionData()
        self.manager.collide(query, data, fcl.defaultCollisionCallback)
        return bool(data.result.is_collision)


class GripperModel:
    """The Panda hand and fingers as collision meshes, posed for a given hand pose and opening."""

    def __init__(self) -> None:
        self.hand = trimesh.load(ASSETS / "meshes" / "hand.stl", force="mesh")
        self.finger = trimesh.load(ASSETS / "meshes" / "finger.stl", force="mesh")
        self._bvh: dict[int, object] = {}
        self._fill: dict[int, np.ndarray] = {}

    def bvh(self, mesh: trimesh.Trimesh):
        """The FCL BVH of one of the gripper's meshes, built once (a query per grasp candidate reuses it)."""
        if id(mesh) not in self._bvh:
            self._bvh[id(mesh)] = fcl_geometry(mesh)
        return self._bvh[id(mesh)]

    def fill_points(self, mesh: trimesh.Trimesh, pitch: float = 0.008) -> np.ndarray:
        """(P, 3) points filling one of the gripper's meshes (its frame, m): the centres of a ``pitch`` voxel
        grid inside it and samples on its surface, so that every point of the solid lies within about
        ``pitch`` of one; built once."""
        if id(mesh) not in self._fill:
            inner = mesh.voxelized(pitch).fill().points
            surf = trimesh.sample.sample_surface(mesh, 1500, seed=0)[0]
            self._fill[id(mesh)] = np.concatenate([inner, surf])
        return self._fill[id(mesh)]

    def lowest(self, T_world_ee: np.ndarray, opening: float) -> float:
        """World z (m) of the lowest vertex of hand and fingers at ``T_world_ee`` with per-finger ``opening``."""
        return min(
            float((m.vertices @ T[:3, :3].T + T[:3, 3])[:, 2].min())
            for m, T in self.parts(T_world_ee, opening)
        )

    def parts(self, T_world_ee: np.ndarray, opening: float) -> list[tuple[trimesh.Trimesh, np.ndarray]]:
        """(mesh, transform) of hand, left and right finger for a per-finger ``opening`` (0–0.04 m)."""
        q = float(np.clip(opening, 0.0, MAX_OPENING / 2))
        left = np.eye(4)
        left[:3, 3] = [0.0, q, FINGER_Z]
        right = np.eye(4)
        right[:3, :3] = np.diag([-1.0, -1.0, 1.0])  # rpy (0, 0, π)
        right[:3, 3] = [0.0, -q, FINGER_Z]
        return [(self.hand, T_world_ee), (self.finger, T_world_ee @ left), (self.finger, T_world_ee @ right)]


def hand_pose(
    center: np.ndarray, closing: np.ndarray, approach: np.ndarray, depth: float = TCP_Z
) -> np.ndarray:
    """T_world_ee of panda_hand whose point ``depth`` m along its z (default the grasp point between the
    pads) is ``center``, with fingers along ``closing`` (y) and the approach along ``approach`` (z, made
    orthogonal to y)."""
    y = closing / np.linalg.norm(closing)
    z = approach - (approach @ y) * y
    z /= np.linalg.norm(z)
    x = np.cross(y, z)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2] = x, y, z
    T[:3, 3] = center - depth * z
    return T


class AntipodalSampler:
    """The default, geometric grasp sampler (see module docstring)."""

    def __init__(self, cfg: GraspSettings | None = None) -> None:
        self.cfg = cfg or GraspSettings()
        self.gripper = GripperModel()

    def sample(
        self,
        tool: trimesh.Trimesh,
        points: np.ndarray,
        normals: np.ndarray,
        obstacles: list[trimesh.Trimesh],
        table_height: float | None = 0.0,
        cloud: np.ndarray | None = None,
        demote: Callable[[Grasp], bool] | None = None,
        seen: np.ndarray | None = None,
    ) -> list[Grasp]:
        """Ranked grasps (best first, at most ``max_candidates``). ``seen`` (K, 3), world frame: the tool's
        own observed points; a grasp with a contact further than ``unseen_contact`` from all of them
        closes on surface the reconstruction guessed (a bottle's hidden back, 2 cm short of the real one:
        the far finger came down on it) and is ranked after those whose contacts were both seen. ``cloud`` (M, 3), world frame: observed
        points of the other objects, which the motion planner sees as occupied voxels; a grasp whose hand
        or fingers come within ``cloud_clearance`` of one of them is ranked after every grasp clear of
        them (kept: the planner's voxels, not this test, have the last word). ``demote``: a grasp it
        holds for is ranked after every grasp it does not (before the cut to ``max_candidates``), and that
        comes before the cloud's order: the task's reason (a hand over a vessel's mouth) is known to fail."""
        cfg = self.cfg
        points = np.asarray(points, dtype=np.float64)
        normals = np.asarray(normals, dtype=np.float64)
        if len(points) == 0:
            raise InvalidInputError("grasp_region", "is empty")
        if len(tool.faces) == 0:
            raise InvalidInputError("tool.faces", "tool mesh has no faces")
        rng = np.random.default_rng(cfg.seed)
        idx = rng.choice(len(points), size=min(cfg.n_points, len(points)), replace=False)
        p1, n1 = points[idx], normals[idx] / np.linalg.norm(normals[idx], axis=1, keepdims=True)
        scene = o3d.t.geometry.RaycastingScene()
        scene.add_triangles(
            o3d.core.Tensor(np.asarray(tool.vertices, np.float32)),
            o3d.core.Tensor(np.asarray(tool.faces, np.uint32)),
        )
        # Closing directions: the inward normal, and its horizontal projection when that stays inside the
        # friction cone (faceted round handles have no exactly horizontal antipodal pair).
        cos_f = np.cos(np.radians(cfg.friction_deg))
        dirs = [-n1]
        flat = -n1 * [1.0, 1.0, 0.0]
        norm = np.linalg.norm(flat, axis=1, keepdims=True)
        flat = np.where(norm > 1e-6, flat / np.maximum(norm, 1e-12), -n1)
        dirs.append(flat)
        fn = np.asarray(tool.face_normals)
        # Interpolated vertex normals (Phong) as well: a faceted round handle is round, and its facets'
        # normals miss the horizontal pair by half a facet angle.
        vn = np.asarray(tool.vertex_normals)
        faces = np.asarray(tool.faces)

        def smooth(fid: np.ndarray, uv: np.ndarray) -> np.ndarray:
            w = np.stack([1.0 - uv[:, 0] - uv[:, 1], uv[:, 0], uv[:, 1]], axis=1)
            n = np.einsum("nk,nkd->nd", w, vn[faces[fid]])
            return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)

        near = scene.compute_closest_points(o3d.core.Tensor(p1.astype(np.float32)))
        sn1 = smooth(near["primitive_ids"].numpy(), near["primitive_uvs"].numpy())
        region_width = float(
            np.ptp(points @ np.linalg.svd(points - points.mean(0), full_matrices=False)[2][2])
        )
        candidates, across = [], []  # across one wall or solid part; across a cavity (after them all)
        for d in dirs:
            for out, (t, fid, uv) in zip((candidates, across), self._exits(scene, p1, d), strict=True):
                ok = np.isfinite(t)
                sn2 = np.zeros_like(p1)
                sn2[ok] = smooth(fid[ok], uv[ok])
                self._pairs(out, p1, n1, sn1, sn2, d, t, fid, ok, fn, cos_f)
        if not candidates and not across:
            raise InvalidInputError(
                "grasp_region",
                f"no antipodal pair fits the gripper (max opening {MAX_OPENING} m; region thickness "
                f"{region_width:.3f} m)",
            )
        manager = _World([tool, *obstacles])
        centre = points.mean(axis=0)
        scale = max(float(np.linalg.norm(points.max(0) - points.min(0))), 1e-3)
        # The facet pairs keep the order they always had; the fallback pairs come after them.
        primary = [c for c in candidates if not c[4]]
        candidates = primary + [c for c in candidates if c[4]] + across
        order = np.concatenate(
            [rng.permutation(len(primary)), np.arange(len(primary), len(candidates))]
        ).astype(int)
        # First the facet-antipodal pairs held at the pads' centre; only when none of them gives a grasp,
        # the fallbacks: pairs antipodal by interpolated normals, contact lines nearer the fingertips.
        grasps = self._collect(candidates, order, manager, table_height, centre, scale, False)
        if not grasps:
            grasps = self._collect(candidates, order, manager, table_height, centre, scale, True)
        grasps.sort(key=lambda g: -g.score)
        if seen is not None and len(seen):
            guessed = self._unseen(np.asarray(seen, dtype=np.float64), grasps)
            grasps = [grasps[i] for i in np.argsort(guessed, kind="stable")]  # both contacts seen first
        if cloud is not None and len(cloud):
            near = self._near_cloud(np.asarray(cloud, dtype=np.float64), grasps)
            grasps = [grasps[i] for i in np.argsort(near, kind="stable")]  # clear first, order kept
        if demote is not None:
            low = [bool(demote(g)) for g in grasps]
            grasps = [grasps[i] for i in np.argsort(low, kind="stable")]
        return grasps[: cfg.max_candidates]

    @staticmethod
    def _exits(scene, p1: np.ndarray, d: np.ndarray) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Where rays from ``p1`` (n, 3) along ``d`` (n, 3) leave the tool: (t (n,) metres, inf for none; face
        ids (n,); barycentric uvs (n, 2)), first for the first exit (across a solid part, or across one wall
        of a hollow one), then for the far wall's outer face when the ray crosses a cavity: a hand closes on
        a bottle's outside, not on one of its walls."""

        def cast(origins: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            hit = scene.cast_rays(o3d.core.Tensor(np.concatenate([origins, d], axis=1).astype(np.float32)))
            return hit["t_hit"].numpy(), hit["primitive_ids"].numpy(), hit["primitive_uvs"].numpy()

        t1, f1, uv1 = cast(p1 + 1e-4 * d)
        out = [(t1 + 1e-4, f1, uv1)]
        start = p1 + (np.where(np.isfinite(t1), t1, 0.0) + 2e-4)[:, None] * d
        t2, _, _ = cast(start)  # into the far wall
        start2 = start + (np.where(np.isfinite(t2), t2, 0.0) + 1e-4)[:, None] * d
        t3, f3, uv3 = cast(start2)  # out of it
        t = t1 + t2 + t3 + 3e-4
        out.append((np.where(np.isfinite(t), t, np.inf), f3, uv3))
        return out

    def _pairs(self, candidates, p1, n1, sn1, sn2, d, t, fid, ok, fn, cos_f) -> None:
        """Append the antipodal pairs (p₁, p₂, width, antipodality, needs the smooth normals) of rays that
        leave the tool at ``t`` (see :meth:`_exits`) to ``candidates``."""
        cfg = self.cfg
        for i in np.flatnonzero(ok):
            w = float(t[i])
            if not (cfg.min_width <= w <= MAX_OPENING - 2 * cfg.clearance):
                continue
            axis = d[i]  # from p1 into the object, towards p2
            n2 = fn[fid[i]]
            a1, a2 = float(n1[i] @ -axis), float(n2 @ axis)
            fallback = a1 < cos_f or a2 < cos_f
            if fallback:
                a1, a2 = float(sn1[i] @ -axis), float(sn2[i] @ axis)
                if a1 < cos_f or a2 < cos_f:
                    continue
            candidates.append((p1[i], p1[i] + w * axis, w, min(a1, a2), fallback))

    def _unseen(self, seen: np.ndarray, grasps: list[Grasp]) -> list[bool]:
        """Per grasp: is one of its contacts further than ``unseen_contact`` from every observed point? The
        distance is recorded as ``details['unseen']`` (m, the farther contact's)."""
        seen = seen[np.isfinite(seen).all(axis=1)]
        if not len(grasps) or not len(seen):
            return [False] * len(grasps)
        d, _ = cKDTree(seen).query(np.concatenate([g.contacts for g in grasps]))
        far = d.reshape(len(grasps), 2).max(axis=1)
        for g, f in zip(grasps, far, strict=True):
            g.details["unseen"] = float(f)
        return [bool(f > self.cfg.unseen_contact) for f in far]

    def _near_cloud(self, cloud: np.ndarray, grasps: list[Grasp]) -> list[bool]:
        """Per grasp: does a cloud point lie within ``cloud_clearance`` of the hand or the open fingers?"""
        cloud = cloud[np.isfinite(cloud).all(axis=1)]
        if not len(grasps) or not len(cloud):
            return [False] * len(grasps)
        tree = cKDTree(cloud)
        r = self.cfg.cloud_clearance

        def near(g: Grasp) -> bool:
            return any(
                np.isfinite(
                    tree.query(self.gripper.fill_points(m) @ T[:3, :3].T + T[:3, 3], distance_upper_bound=r)[
                        0
                    ]
                ).any()
                for m, T in self.gripper.parts(g.T_world_ee, g.opening)
            )

        return [near(g) for g in grasps]

    def _collect(
        self, candidates, order, manager, table_height, centre, scale, fallback: bool
    ) -> list[Grasp]:
        cfg = self.cfg
        depths = cfg.contact_depths if fallback else (TCP_Z,)
        clearances = (
            (cfg.wide_clearance, cfg.clearance) if cfg.wide_clearance > cfg.clearance else (cfg.clearance,)
        )
        grasps: list[Grasp] = []
        for j in order:
            a, b, w, anti, needs_fallback = candidates[j]
            if needs_fallback and not fallback:
                continue
            c = (a + b) / 2
            closing = (b - a) / np.linalg.norm(b - a)
            helper = np.array([0.0, 0.0, -1.0])
            base = helper - (helper @ closing) * closing
            if np.linalg.norm(base) < 1e-6:
                base = np.cross(closing, [1.0, 0.0, 0.0])
            base /= np.linalg.norm(base)
            other = np.cross(closing, base)
            for ang in np.linspace(0, 2 * np.pi, cfg.approach_samples, endpoint=False):
                approach = np.cos(ang) * base + np.sin(ang) * other
                if approach[2] > 0.0:  # approach level or downwards: the pre-grasp stays above the grasp
                    continue
                # The contact line at the pads' centre first, then nearer the fingertips: a part lying
                # flat on the table is held by the tips, which must stay above the table.
                for depth in depths:
                    T = hand_pose(c, closing, approach, depth)
                    clear = next(
                        (
                            k
                            for k in clearances
                            if (table_height is None or not self._below_table(T, w, table_height, k))
                            and not self._collides(manager, T, w, k)
                        ),
                        None,
                    )
                    if clear is None:
                        continue
                    down = float(-approach[2])
                    central = 1.0 - min(1.0, float(np.linalg.norm(c - centre)) / scale)
                    # Off the pads' centre costs a little: grasps at the centre keep their old order.
                    score = 0.5 * anti + 0.3 * down + 0.2 * central - 5.0 * abs(depth - TCP_Z)
                    grasps.append(
                        Grasp(
                            T,
                            w,
                            np.stack([a, b]),
                            score,
                            {"antipodality": anti, "approach_down": down, "depth": depth, "clearance": clear},
                        )
                    )
                    break
            if len(grasps) >= 4 * cfg.max_candidates:
                break
        return grasps

    def _collides(self, manager: _World, T: np.ndarray, width: float, clearance: float) -> bool:
        for mesh, pose in self.gripper.parts(T, finger_opening(width, clearance)):
            if manager.hits(self.gripper.bvh(mesh), pose):
                return True
        return False

    def _below_table(self, T: np.ndarray, width: float, z: float, clearance: float) -> bool:
        return self.gripper.lowest(T, finger_opening(width, clearance)) < z + 0.0005
