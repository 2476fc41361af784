"""Mesh downloads: PLY keeps the frame's axes, GLB is turned to glTF's y-up so viewers show it upright."""

import io

import numpy as np
import trimesh

from services.grounder.export import mesh_files


def _load(data: bytes, kind: str) -> np.ndarray:
    m = trimesh.load(io.BytesIO(data), file_type=kind, force="mesh", process=False)
    return np.asarray(m.vertices)


def test_base_frame_glb_is_y_up_and_ply_keeps_z_up():
    box = trimesh.creation.box((0.2, 0.1, 0.05))
    v = np.asarray(box.vertices) + [0.5, 0.0, 0.025]  # on the table: z from 0 to 5 cm
    files = mesh_files(v, box.faces, frame="base")
    ply, glb = _load(files["ply"], "ply"), _load(files["glb"], "glb")
    np.testing.assert_allclose(np.sort(ply, axis=0), np.sort(v, axis=0), atol=1e-6)
    np.testing.assert_allclose([glb[:, 1].min(), glb[:, 1].max()], [0.0, 0.05], atol=1e-6)  # up is +y
    np.testing.assert_allclose([glb[:, 2].min(), glb[:, 2].max()], [-0.05, 0.05], atol=1e-6)  # −y_base


def test_camera_frame_glb_turns_image_up_to_y():
    v = np.array([[0.0, -0.1, 1.0], [0.1, 0.0, 1.0], [0.0, 0.0, 1.2]])  # a point above the centre: y < 0
    glb = _load(mesh_files(v, np.array([[0, 1, 2]]))["glb"], "glb")
    np.testing.assert_allclose(glb[:, 1].max(), 0.1, atol=1e-6)  # above the centre in the image: +y
    np.testing.assert_allclose(glb[:, 2].min(), -1.2, atol=1e-6)  # forward becomes −z, as glTF cameras look
