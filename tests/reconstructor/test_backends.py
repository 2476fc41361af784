import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from services.common.errors import InvalidInputError
from services.common.geometry import point_map
from services.reconstructor.backends.base import Reconstruction, Reconstructor
from services.reconstructor.backends.classical import ClassicalReconstructor
from services.reconstructor.backends.oracle import OracleReconstructor
from services.reconstructor.backends.sam3d import (
    GLB_Y_UP_FROM_Z_UP,
    local_to_opencv_camera,
    pose_matrix,
    to_pytorch3d_pointmap,
)
from services.simulator.scene import sample_scene


@pytest.fixture(scope="module")
def observed():
    s = sample_scene("cut", 3)
    obs = s.render()
    return s, obs, point_map(obs.depth[0], s.intrinsics)


def test_pytorch3d_pointmap_flips_x_and_y_and_marks_missing_nan():
    pm = np.array([[[0.1, -0.2, 0.5], [np.nan, np.nan, np.nan]], [[0.0, 0.0, 0.0], [1.0, 2.0, 3.0]]])
    out = to_pytorch3d_pointmap(pm)
    np.testing.assert_allclose(out[0, 0], [-0.1, 0.2, 0.5], rtol=1e-6)
    np.testing.assert_allclose(out[1, 1], [-1.0, -2.0, 3.0])
    assert np.isnan(out[0, 1]).all() and np.isnan(out[1, 0]).all()  # NaN and z = 0 are missing
    with pytest.raises(InvalidInputError, match="point_map"):
        to_pytorch3d_pointmap(np.zeros((4, 4)))


def test_pose_application_matches_a_hand_built_similarity():
    rng = np.random.default_rng(0)
    R = Rotation.from_rotvec([0.3, -0.5, 0.2])
    x, y, z, w = R.as_quat()
    v = rng.normal(size=(50, 3))
    t, s = np.array([0.1, -0.05, 0.7]), 0.25
    cam = local_to_opencv_camera(v, [w, x, y, z], t, s)
    expected = (s * v @ R.as_matrix().T + t) * [-1, -1, 1]
    np.testing.assert_allclose(cam, expected, atol=1e-12)
    # The GLB variant undoes the z-up → y-up export rotation first.
    glb = v @ GLB_Y_UP_FROM_Z_UP.T
    np.testing.assert_allclose(
        local_to_opencv_camera(glb, [w, x, y, z], t, s, from_glb=True), expected, atol=1e-12
    )
    np.testing.assert_allclose(GLB_Y_UP_FROM_Z_UP @ [0, 0, 1], [0, 1, 0])  # z-up becomes y-up


def test_pose_rejects_bad_model_outputs():
    with pytest.raises(InvalidInputError, match="scale"):
        pose_matrix([1, 0, 0, 0], [0, 0, 0], [1.0, 2.0, 1.0])
    with pytest.raises(InvalidInputError, match="rotation"):
        pose_matrix([0, 0, 0, 0], [0, 0, 0], 1.0)
    with pytest.raises(InvalidInputError, match="translation"):
        pose_matrix([1, 0, 0, 0], [0, np.nan, 0], 1.0)


def test_oracle_returns_the_true_mesh_in_the_camera_frame_and_says_so(observed):
    s, obs, pm = observed
    orc = OracleReconstructor.from_scene(s)
    assert isinstance(orc, Reconstructor)
    o = s.objects[1]
    rec = orc.reconstruct(obs.rgb[0], pm, obs.instance[0] == o.instance_id, s.intrinsics)
    assert rec.metadata["oracle"] is True and rec.metadata["instance_id"] == o.instance_id
    # The observed points lie on the returned mesh.
    pts = pm[obs.instance[0] == o.instance_id]
    _, d, _ = trimesh.proximity.closest_point(
        trimesh.Trimesh(rec.vertices, rec.faces, process=False), pts[::9]
    )
    assert d.max() < 1e-3
    pert = OracleReconstructor.from_scene(s, max_rot_deg=10, max_trans=0.02).reconstruct(
        obs.rgb[0], pm, obs.instance[0] == o.instance_id, s.intrinsics, seed=4
    )
    assert pert.metadata["perturbation"] is not None and not np.allclose(pert.vertices, rec.vertices)
    with pytest.raises(InvalidInputError, match="mask"):
        orc.reconstruct(obs.rgb[0], pm, np.zeros_like(obs.instance[0], bool), s.intrinsics)


def test_classical_mesh_covers_the_observed_surface_and_reaches_the_table(observed):
    s, obs, pm = observed
    o = s.objects[0]
    mask = obs.instance[0] == o.instance_id
    rec = ClassicalReconstructor().reconstruct(obs.rgb[0], pm, mask, s.intrinsics)
    assert isinstance(rec, Reconstruction) and rec.metadata["oracle"] is False
    assert rec.metadata["support_plane"] is not None
    pts = pm[mask]
    pts = pts[np.isfinite(pts).all(1)]
    _, d, _ = trimesh.proximity.closest_point(
        trimesh.Trimesh(rec.vertices, rec.faces, process=False), pts[::7]
    )
    assert np.median(d) < 0.003
    n, dd = np.array(rec.metadata["support_plane"][:3]), rec.metadata["support_plane"][3]
    assert (rec.vertices @ n + dd).min() < 0.006  # extruded down to the table plane
    mesh = trimesh.Trimesh(rec.vertices, rec.faces, process=False)
    assert mesh.is_winding_consistent and mesh.volume > 0  # every normal downstream reads them outward
    with pytest.raises(InvalidInputError, match="mask"):
        ClassicalReconstructor().reconstruct(obs.rgb[0], pm, np.zeros_like(mask), s.intrinsics)


def test_reconstruction_rejects_a_mesh_without_faces():
    with pytest.raises(InvalidInputError, match="faces"):
        Reconstruction(np.zeros((3, 3)), np.zeros((0, 3), int), "x")


def _bridge_view(elevation_deg: float):
    """A bar 20 cm long, 2 cm square, on two 2 cm posts, its underside 6 cm over a table at z = 0, seen
    from the side at ``elevation_deg``; returns (point map, bridge mask, intrinsics, T_world_camera)."""
    from services.common.camera import Intrinsics, look_at
    from services.common.render import RaycastRenderer, RenderMesh

    table = trimesh.creation.box((1.0, 1.0, 0.02))
    table.apply_translation([0, 0, -0.01])
    parts = [
        trimesh.creation.box((0.2, 0.02, 0.02)),
        *(trimesh.creation.box((0.02, 0.02, 0.06)) for _ in "ab"),
    ]
    parts[0].apply_translation([0, 0, 0.07])
    parts[1].apply_translation([-0.09, 0, 0.03])
    parts[2].apply_translation([0.09, 0, 0.03])
    bridge = trimesh.util.concatenate(parts)
    el = np.radians(elevation_deg)
    T = look_at(np.array([0.0, -0.6 * np.cos(el), 0.6 * np.sin(el)]), np.array([0.0, 0.0, 0.04]))
    K = Intrinsics(fx=500, fy=500, cx=160, cy=120, width=320, height=240)
    r = RaycastRenderer(
        [RenderMesh(table.vertices, table.faces, 0), RenderMesh(bridge.vertices, bridge.faces, 1)]
    )
    obs = r.render(K, [T])
    return point_map(obs.depth[0], K), obs.instance[0] == 1, K, T


def test_classical_carves_the_space_the_camera_sees_under_a_bridge():
    pm, mask, K, T = _bridge_view(40.0)

    def under_bar(rec):  # vertices in the empty box under the bar that the camera sees past the bar
        w = rec.vertices @ T[:3, :3].T + T[:3, 3]
        inside = (np.abs(w[:, 0]) < 0.06) & (np.abs(w[:, 1]) < 0.01) & (w[:, 2] > 0.01) & (w[:, 2] < 0.035)
        return int(inside.sum())

    filled = ClassicalReconstructor(carve_margin=np.inf).reconstruct(pm, pm, mask, K)
    carved = ClassicalReconstructor().reconstruct(pm, pm, mask, K)
    assert under_bar(filled) > 20  # extrusion alone fills the opening down to the table
    assert under_bar(carved) == 0 and carved.metadata["carved_points"] > 0
    # What the camera saw stays: every observed bridge point is on the carved mesh.
    pts = pm[mask]
    _, d, _ = trimesh.proximity.closest_point(
        trimesh.Trimesh(carved.vertices, carved.faces, process=False), pts[::5]
    )
    assert np.median(d) < 0.003 and np.percentile(d, 95) < 0.006
