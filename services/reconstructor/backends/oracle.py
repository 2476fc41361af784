"""Oracle reconstruction: the scene kit's true mesh and pose, optionally perturbed.

Measures the rest of the pipeline in isolation. Every result carries ``metadata["oracle"] = True``.
The object is the scene instance that overlaps the query mask most.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from services.common.camera import Intrinsics, invert, transform_points
from services.common.errors import InvalidInputError
from services.reconstructor.backends.base import Reconstruction


def random_perturbation(
    rng: np.random.Generator, max_rot_deg: float, max_trans: float, center: np.ndarray
) -> np.ndarray:
    """(4, 4) rigid transform: rotation ≤ ``max_rot_deg`` about a random axis through ``center`` and a
    translation ≤ ``max_trans`` (m) in a random direction (both magnitudes uniform)."""
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    R = Rotation.from_rotvec(axis * np.radians(rng.uniform(0, max_rot_deg))).as_matrix()
    t_dir = rng.normal(size=3)
    t = t_dir / np.linalg.norm(t_dir) * rng.uniform(0, max_trans)
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = center - R @ center + t
    return T


class OracleReconstructor:
    """True meshes of a scene, in the camera frame. ``objects`` maps instance id → (vertices in the object
    frame, faces, face_part, part_names, T_world_object); ``instance`` is the scene's instance image."""

    name = "oracle"

    def __init__(
        self,
        objects: dict[int, tuple],
        instance: np.ndarray,
        T_world_camera: np.ndarray,
        max_rot_deg: float = 0.0,
        max_trans: float = 0.0,
    ) -> None:
        self.objects, self.instance = objects, np.asarray(instance)
        self.T_camera_world = invert(np.asarray(T_world_camera, dtype=np.float64))
        self.max_rot_deg, self.max_trans = max_rot_deg, max_trans

    @classmethod
    def from_scene(cls, scene, **kw) -> OracleReconstructor:
        """Build from a sampled :class:`~services.simulator.scene.Scene` (renders its instance image)."""
        objs = {
            o.instance_id: (
                o.mesh.vertices,
                o.mesh.faces,
                o.mesh.face_part,
                o.mesh.part_names,
                o.T_world_object,
            )
            for o in scene.objects
        }
        return cls(objs, scene.render().instance[0], scene.T_world_camera, **kw)

    def reconstruct(
        self, rgb: np.ndarray, point_map: np.ndarray, mask: np.ndarray, intrinsics: Intrinsics, seed: int = 0
    ) -> Reconstruction:
        m = np.asarray(mask, bool)
        if m.shape != self.instance.shape:
            raise InvalidInputError("mask", f"shape {m.shape} does not match the scene {self.instance.shape}")
        ids = self.instance[m]
        ids = ids[ids > 0]
        if len(ids) == 0:
            raise InvalidInputError("mask", "covers no scene object")
        inst = int(np.bincount(ids).argmax())
        verts, faces, face_part, names, T_wo = self.objects[inst]
        v = transform_points(self.T_camera_world @ T_wo, verts)
        meta = {"oracle": True, "instance_id": inst, "perturbation": None}
        if self.max_rot_deg > 0 or self.max_trans > 0:
            P = random_perturbation(
                np.random.default_rng(seed), self.max_rot_deg, self.max_trans, v.mean(axis=0)
            )
            v = transform_points(P, v)
            meta["perturbation"] = P.tolist()
        return Reconstruction(v, faces, self.name, meta, np.asarray(face_part), list(names))


class OracleBackend:
    """The ``oracle`` reconstructor backend: an :class:`OracleReconstructor` over a scene-kit scene's true
    meshes (stored in the camera frame, so its world is the camera: T_world_camera = I), perturbed by at most
    ``max_rot_deg`` / ``max_trans`` (settings). Uploaded images have no truth (``serves_images = False``)."""

    name = "oracle"
    serves_images = False

    def __init__(self, max_rot_deg: float = 0.0, max_trans: float = 0.0) -> None:
        self.max_rot_deg, self.max_trans = max_rot_deg, max_trans

    @classmethod
    def from_settings(cls, cfg) -> OracleBackend:
        return cls(cfg.oracle_max_rot_deg, cfg.oracle_max_trans)

    def for_observation(self, obs) -> OracleReconstructor:
        t = obs.truth
        if t is None:
            raise InvalidInputError(
                "options.reconstructor", "the oracle reconstructor needs a scene-kit scene"
            )
        inst = t.labels["instance"]
        objects = {}
        for k, o in enumerate(t.objects):
            v, f, p = t.mesh(k)
            objects[o.instance_id] = (v, f, p, o.parts, np.eye(4))
        return OracleReconstructor(objects, inst, np.eye(4), self.max_rot_deg, self.max_trans)
