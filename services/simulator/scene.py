"""Tabletop scene sampling: target, candidate tools and distractors placed on a table in front of a
Franka Panda, a camera looking at them, an instruction, optional controlled occlusion.

World frame (docs/architecture.md, "Conventions"): metres, z up. The robot base frame is the world frame
(``T_world_base`` = identity), mounted on the table top at z = 0; the table spans ``table_x`` ×
``table_y``. Objects are placed with their centres inside the Panda's comfortable reach: horizontal
distance from the base in ``reach`` and bearing within ±``max_bearing_deg`` of +x (the arm's
forward direction).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import trimesh
from trimesh.collision import CollisionManager

from services.common.camera import Intrinsics, look_at, rot_z, transform_points, translation
from services.common.errors import Grow2Error
from services.common.render import RaycastRenderer, RenderMesh, RenderResult
from services.simulator.config import SceneSettings
from services.simulator.objects import CATEGORIES, build_object
from services.simulator.shapes import PartMesh
from services.simulator.task_table import TOOL_CATEGORIES, TaskSpec, get_task


class SceneError(Grow2Error, ValueError):
    """A scene cannot be sampled with the given arguments."""


class UnknownTaskError(SceneError):
    pass


class PlacementError(SceneError):
    pass


# Tall objects that can hide another one from a camera looking down at 35–65°.
OCCLUDERS = (
    "bottle",
    "kettle",
    "box",
    "jar",
    "can",
    "mug",
    "cup",
    "bucket",
    "basket",
    "teapot",
    "pot",
    "funnel",
)


@dataclass
class SceneObject:
    """One object: ``T_world_object`` maps its mesh (object frame) into the world."""

    instance_id: int
    category: str
    role: str  # "target" | "candidate" | "distractor"
    seed: int
    mesh: PartMesh
    T_world_object: np.ndarray
    part_ids: list[int] = field(default_factory=list)  # global id (parts.png value) per local part
    visible_fraction: float = 1.0
    visible_pixels: int = 0

    @property
    def name(self) -> str:
        return self.category

    def world_vertices(self) -> np.ndarray:
        return transform_points(self.T_world_object, self.mesh.vertices)

    def render_mesh(self) -> RenderMesh:
        """The object in world frame for the renderer, with its instance id and global part ids."""
        return RenderMesh(
            self.world_vertices(),
            self.mesh.faces,
            self.instance_id,
            self.mesh.vertex_colors,
            np.asarray(self.part_ids)[self.mesh.face_part],
        )


@dataclass
class Scene:
    task: str
    seed: int
    instruction: str
    template_index: int
    held_out_paraphrase: bool
    objects: list[SceneObject]
    intrinsics: Intrinsics
    T_world_camera: np.ndarray
    occlusion: dict
    config: SceneSettings

    @property
    def target(self) -> SceneObject:
        return next(o for o in self.objects if o.role == "target")

    def acceptable_tools(self) -> list[dict]:
        """Every object in the scene the task table accepts as the tool, with its grasp/function part."""
        spec = get_task(self.task)
        out = []
        for o in self.objects:
            if o.role != "target" and o.category in spec.tools:
                use = spec.tools[o.category]
                out.append(
                    {
                        "object_id": o.instance_id,
                        "category": o.category,
                        "grasp_part": use.grasp_part,
                        "function_part": use.function_part,
                    }
                )
        return out

    def table_mesh(self) -> trimesh.Trimesh:
        c = self.config
        ext = (c.table_x[1] - c.table_x[0], c.table_y[1] - c.table_y[0], c.table_thickness)
        centre = (
            (c.table_x[0] + c.table_x[1]) / 2,
            (c.table_y[0] + c.table_y[1]) / 2,
            -c.table_thickness / 2,
        )
        return trimesh.creation.box(extents=ext, transform=translation(centre))

    def render_meshes(self, only: set[int] | None = None, with_table: bool = True) -> list[RenderMesh]:
        """Render inputs in world frame; the table has instance id 0 (background) and no parts."""
        meshes = []
        if with_table:
            t = self.table_mesh()
            meshes.append(
                RenderMesh(t.vertices, t.faces, 0, np.tile([0.80, 0.76, 0.70], (len(t.vertices), 1)))
            )
        meshes += [o.render_mesh() for o in self.objects if only is None or o.instance_id in only]
        return meshes

    def render(self) -> RenderResult:
        """The observation: one view from the scene camera."""
        return RaycastRenderer(self.render_meshes()).render(self.intrinsics, [self.T_world_camera])


def _pick(rng: np.random.Generator, pool: list[str], k: int) -> list[str]:
    if k > len(pool):
        raise PlacementError(f"asked for {k} objects but only {len(pool)} categories are eligible")
    return [pool[i] for i in rng.choice(len(pool), size=k, replace=False)] if k else []


class _Placer:
    """Rejection sampling of collision-free poses on the table (FCL mesh distance, not bounding spheres)."""

    def __init__(self, cfg: SceneSettings, rng: np.random.Generator) -> None:
        self.cfg, self.rng = cfg, rng
        self.manager = CollisionManager()
        self.names: list[str] = []

    def valid(self, mesh: trimesh.Trimesh, T: np.ndarray, in_reach: bool = True) -> bool:
        """On the table, clear of every placed object and (if ``in_reach``) with its centre in reach."""
        c = self.cfg
        x, y = T[0, 3], T[1, 3]
        r, bearing = math.hypot(x, y), math.degrees(math.atan2(y, x))
        if in_reach and not (c.reach[0] <= r <= c.reach[1] and abs(bearing) <= c.max_bearing_deg):
            return False
        v = transform_points(T, mesh.vertices)
        if v[:, 0].min() < c.table_x[0] or v[:, 0].max() > c.table_x[1]:
            return False
        if v[:, 1].min() < c.table_y[0] or v[:, 1].max() > c.table_y[1]:
            return False
        return not self.names or self.manager.min_distance_single(mesh, transform=T) >= c.clearance

    def random_pose(self) -> np.ndarray:
        c = self.cfg
        r = math.sqrt(self.rng.uniform(c.reach[0] ** 2, c.reach[1] ** 2))
        b = math.radians(self.rng.uniform(-c.max_bearing_deg, c.max_bearing_deg))
        return translation([r * math.cos(b), r * math.sin(b), 0.0]) @ rot_z(
            self.rng.uniform(-math.pi, math.pi)
        )

    def place(self, name: str, mesh: trimesh.Trimesh, T: np.ndarray | None = None) -> np.ndarray:
        for _ in range(1 if T is not None else self.cfg.placement_attempts):
            cand = T if T is not None else self.random_pose()
            if self.valid(mesh, cand):
                self.add(name, mesh, cand)
                return cand
        raise PlacementError(
            f"could not place {name} without collisions after {self.cfg.placement_attempts} attempts "
            f"({len(self.names)} objects already on the table): too many or too large objects for the workspace"
        )

    def add(self, name: str, mesh: trimesh.Trimesh, T: np.ndarray) -> None:
        self.manager.add_object(name, mesh, transform=T)
        self.names.append(name)

    def remove(self, name: str) -> None:
        self.manager.remove_object(name)
        self.names.remove(name)


def _instruction(rng: np.random.Generator, spec: TaskSpec, target: str) -> tuple[str, int]:
    idx = int(rng.integers(len(spec.templates)))
    names = (target, *CATEGORIES[target].synonyms)
    name = names[int(rng.integers(len(names)))] if rng.random() < 0.3 else target
    return spec.templates[idx].format(target=name), idx


def sample_scene(
    task: str,
    seed: int,
    occlusion: float = 0.0,
    n_candidates: int | None = None,
    n_distractors: int | None = None,
    config: SceneSettings | None = None,
    intrinsics: Intrinsics | None = None,
    n_acceptable: int | None = None,
) -> Scene:
    """Sample one scene for ``task``; the same arguments always give the same scene.

    ``occlusion`` in [0, 0.9] is the requested fraction of one key object (the target or an acceptable
    tool) hidden by a tall occluder from the camera; 0 adds no occluder. The measured fraction is in
    ``scene.occlusion``. ``n_candidates`` tools (default 3–5 by seed), ``n_acceptable`` of them suited to
    the task (default 1–2 by seed), ``n_distractors`` other objects (default 0–2 by seed).
    """
    try:
        spec = get_task(task)
    except KeyError as exc:
        raise UnknownTaskError(str(exc.args[0])) from None
    if not 0.0 <= occlusion <= 0.9:
        raise SceneError(f"occlusion must be in [0, 0.9], got {occlusion}")
    cfg = config or SceneSettings()
    rng = np.random.default_rng([int(seed), sum(map(ord, task))])

    target_cat = _pick(rng, sorted(spec.targets), 1)[0]
    n_cand = int(rng.integers(3, 6)) if n_candidates is None else n_candidates
    if not 1 <= n_cand <= 12:
        raise SceneError(f"n_candidates must be in [1, 12], got {n_cand}")
    n_dis = int(rng.integers(0, 3)) if n_distractors is None else n_distractors
    if n_dis < 0:
        raise SceneError(f"n_distractors must be >= 0, got {n_dis}")
    acceptable = sorted(c for c in spec.tools if c != target_cat)
    if n_acceptable is None:
        n_ok = int(rng.integers(1, min(2, n_cand, len(acceptable)) + 1))
    elif not 1 <= n_acceptable <= min(n_cand, len(acceptable)):
        raise SceneError(
            f"n_acceptable must be in [1, {min(n_cand, len(acceptable))}] for {n_cand} candidates of task "
            f"{task!r}, got {n_acceptable}"
        )
    else:
        n_ok = n_acceptable
    good = _pick(rng, acceptable, n_ok)
    others = sorted(c for c in TOOL_CATEGORIES if c not in spec.tools and c != target_cat)
    cands = good + _pick(rng, others, n_cand - n_ok)
    used = {target_cat, *cands}
    dis_pool = sorted(c for c in CATEGORIES if c not in used and c not in spec.tools and c not in OCCLUDERS)
    distractors = _pick(rng, dis_pool, n_dis)

    plan = (
        [(target_cat, "target")]
        + [(c, "candidate") for c in cands]
        + [(c, "distractor") for c in distractors]
    )
    placer = _Placer(cfg, rng)
    objects: list[SceneObject] = []
    for i, (cat, role) in enumerate(plan, start=1):
        obj_seed = int(rng.integers(2**31))
        mesh = build_object(cat, obj_seed)
        T = placer.place(f"{i}", mesh.to_trimesh())
        objects.append(SceneObject(i, cat, role, obj_seed, mesh, T, _next_part_ids(objects, mesh)))

    intr = intrinsics or Intrinsics.from_fov(*cfg.image_size, rng.uniform(*cfg.fov_x_deg))
    scene = Scene(task, int(seed), "", 0, False, objects, intr, np.eye(4), {"requested": occlusion}, cfg)
    scene.T_world_camera = _sample_camera(scene, rng, low=occlusion > 0)
    if occlusion > 0:
        _add_occluder(scene, placer, rng, occlusion, spec, used | set(distractors))
    scene.instruction, scene.template_index = _instruction(rng, spec, target_cat)
    scene.held_out_paraphrase = scene.template_index in spec.held_out_templates
    _measure_visibility(scene)
    return scene


def _sample_camera(scene: Scene, rng: np.random.Generator, low: bool = False) -> np.ndarray:
    cfg = scene.config
    lo = np.min([o.world_vertices().min(0) for o in scene.objects], axis=0)
    hi = np.max([o.world_vertices().max(0) for o in scene.objects], axis=0)
    small = scene.intrinsics.downscaled(4)
    renderer = RaycastRenderer(scene.render_meshes())
    for attempt in range(cfg.camera_attempts):
        focus = np.array([*((lo[:2] + hi[:2]) / 2 + rng.normal(0, 0.02, 2)), 0.03])
        az = math.radians(rng.uniform(*cfg.cam_azimuth_deg))
        el = math.radians(rng.uniform(*(cfg.occluded_cam_elevation_deg if low else cfg.cam_elevation_deg)))
        spread = float(np.linalg.norm(hi[:2] - lo[:2]))
        # Step back a little more after each failed try, so wide scenes still fit in the view.
        dist = (rng.uniform(*cfg.cam_distance) + 0.35 * spread) * (1.0 + 0.6 * attempt / cfg.camera_attempts)
        eye = focus + dist * np.array(
            [math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)]
        )
        T = look_at(eye, focus)
        inst = renderer.render(small, [T]).instance[0]
        counts = np.bincount(inst.ravel(), minlength=len(scene.objects) + 1)[1:] * 16
        border = np.concatenate([inst[0], inst[-1], inst[:, 0], inst[:, -1]])
        if counts.min() >= cfg.min_visible_pixels and not np.any(border > 0):
            return T
    raise PlacementError(
        f"no camera sees all {len(scene.objects)} objects after {cfg.camera_attempts} attempts; use fewer objects"
    )


def _add_occluder(
    scene: Scene, placer: _Placer, rng: np.random.Generator, level: float, spec: TaskSpec, used: set[str]
) -> None:
    """Put a tall object between the camera and one key object so that ~``level`` of it is hidden."""
    key_ids = [scene.target.instance_id] + [a["object_id"] for a in scene.acceptable_tools()]
    occluded = scene.objects[key_ids[0] - 1] if rng.random() < 0.5 else scene.objects[key_ids[1] - 1]
    pool = sorted(c for c in OCCLUDERS if c not in used and c not in spec.tools)
    small = scene.intrinsics.downscaled(4)
    solo = RaycastRenderer(scene.render_meshes(only={occluded.instance_id}))
    base = int((solo.render(small, [scene.T_world_camera]).instance == occluded.instance_id).sum())
    cam_xy = scene.T_world_camera[:2, 3]
    obj_xy = occluded.T_world_object[:2, 3]
    toward = (cam_xy - obj_xy) / np.linalg.norm(cam_xy - obj_xy)
    side = np.array([-toward[1], toward[0]])
    new_id = len(scene.objects) + 1
    best: tuple[float, np.ndarray, float, str, int, PartMesh] | None = None
    r_obj = float(np.linalg.norm(occluded.mesh.extents[:2])) / 2
    for cat in _pick(rng, pool, min(3, len(pool))):  # try up to three occluder categories
        obj_seed = int(rng.integers(2**31))
        mesh = build_object(cat, obj_seed)
        tm = mesh.to_trimesh()
        r_occ = float(np.linalg.norm(mesh.extents[:2])) / 2
        for _ in range(48):
            # Along the camera→object line (hides most), sideways to hide less.
            d = rng.uniform(0.3 * (r_obj + r_occ), r_obj + r_occ + 0.06)
            xy = obj_xy + d * toward + rng.uniform(-1.0, 1.0) * (r_occ + 0.3 * r_obj) * side
            T = translation([xy[0], xy[1], 0.0]) @ rot_z(rng.uniform(-math.pi, math.pi))
            if not placer.valid(tm, T, in_reach=False):  # an occluder need not be reachable
                continue
            probe = SceneObject(
                new_id, cat, "distractor", obj_seed, mesh, T, part_ids=[0] * len(mesh.part_names)
            )
            r = RaycastRenderer([*scene.render_meshes(only={occluded.instance_id}), probe.render_mesh()])
            seen = int((r.render(small, [scene.T_world_camera]).instance == occluded.instance_id).sum())
            frac = 1.0 - seen / max(base, 1)
            err = abs(frac - level)
            if seen >= 4 and (best is None or err < best[0]):
                best = (err, T, frac, cat, obj_seed, mesh)
            if err < 0.05:
                break
        if best is not None and best[0] < 0.1:
            break
    if best is None:
        scene.occlusion.update({"object_id": occluded.instance_id, "occluder_id": None, "estimate": 0.0})
        return
    _, T, frac, cat, obj_seed, mesh = best
    placer.add(f"{new_id}", mesh.to_trimesh(), T)
    scene.objects.append(
        SceneObject(new_id, cat, "distractor", obj_seed, mesh, T, _next_part_ids(scene.objects, mesh))
    )
    scene.occlusion.update({"object_id": occluded.instance_id, "occluder_id": new_id, "estimate": frac})


def _next_part_ids(objects: list[SceneObject], mesh: PartMesh) -> list[int]:
    """Global part ids (parts.png values, from 1) for a new object appended after ``objects``."""
    start = 1 + sum(len(o.part_ids) for o in objects)
    return list(range(start, start + len(mesh.part_names)))


def _measure_visibility(scene: Scene) -> None:
    """Visible fraction of each object: its pixels in the scene over its pixels rendered alone."""
    full = RaycastRenderer(scene.render_meshes()).render(scene.intrinsics, [scene.T_world_camera]).instance[0]
    counts = np.bincount(full.ravel(), minlength=len(scene.objects) + 1)
    for o in scene.objects:
        alone = RaycastRenderer(scene.render_meshes(only={o.instance_id}))
        n = int((alone.render(scene.intrinsics, [scene.T_world_camera]).instance[0] == o.instance_id).sum())
        o.visible_pixels = int(counts[o.instance_id])
        o.visible_fraction = float(o.visible_pixels / n) if n else 0.0
    if "object_id" in scene.occlusion:
        occ = scene.objects[scene.occlusion["object_id"] - 1]
        scene.occlusion["occluded_fraction"] = 1.0 - occ.visible_fraction
