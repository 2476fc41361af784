import json
import math

import numpy as np
import pytest
from trimesh.collision import CollisionManager

from services.common.camera import depth_to_points, transform_points
from services.simulator.io import load_images, load_record, read_part_mesh, write_scene
from services.simulator.scene import (
    PlacementError,
    SceneError,
    SceneSettings,
    UnknownTaskError,
    sample_scene,
)
from services.simulator.task_table import CORE_TASKS, TASKS


def _files(folder):
    return {
        p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()
    }


def test_same_seed_gives_identical_files(tmp_path):
    a = write_scene(sample_scene("pour", 11, occlusion=0.3), tmp_path / "a")
    b = write_scene(sample_scene("pour", 11, occlusion=0.3), tmp_path / "b")
    fa, fb = _files(a), _files(b)
    assert fa.keys() == fb.keys() and len(fa) >= 10
    for k in fa:
        assert fa[k] == fb[k], k
    c = write_scene(sample_scene("pour", 12), tmp_path / "c")
    assert _files(c)["scene.json"] != fa["scene.json"]


@pytest.mark.parametrize("task", CORE_TASKS)
def test_scene_composition_and_placement(task):
    for seed in range(3):
        s = sample_scene(task, seed)
        roles = [o.role for o in s.objects]
        assert roles.count("target") == 1 and 3 <= roles.count("candidate") <= 5
        assert s.target.category in TASKS[task].targets
        assert len(s.acceptable_tools()) >= 1
        cats = [o.category for o in s.objects]
        assert len(set(cats)) == len(cats), "categories are unique so the instruction is unambiguous"
        cfg = s.config
        # Independent collision check: a fresh FCL manager over all placed meshes.
        cm = CollisionManager()
        for o in s.objects:
            cm.add_object(str(o.instance_id), o.mesh.to_trimesh(), transform=o.T_world_object)
            x, y = o.T_world_object[:2, 3]
            assert cfg.reach[0] - 1e-9 <= math.hypot(x, y) <= cfg.reach[1] + 1e-9
            assert abs(math.degrees(math.atan2(y, x))) <= cfg.max_bearing_deg + 1e-9
            assert abs(o.world_vertices()[:, 2].min()) < 1e-9, "resting on the table top"
        assert not cm.in_collision_internal()
        assert cm.min_distance_internal() >= cfg.clearance - 1e-6
        assert all(o.visible_pixels >= cfg.min_visible_pixels for o in s.objects)
        # The instruction names the target (or one of its synonyms).
        from services.simulator.objects import CATEGORIES

        names = (s.target.category, *CATEGORIES[s.target.category].synonyms)
        assert any(n in s.instruction for n in names)


def test_occlusion_level_is_honoured_and_measured():
    fracs = []
    for seed in range(6):
        s = sample_scene("cut", 100 + seed, occlusion=0.5)
        assert s.occlusion["requested"] == 0.5
        fracs.append(s.occlusion.get("occluded_fraction", 0.0))
        if s.occlusion.get("occluder_id"):
            occ = s.objects[s.occlusion["object_id"] - 1]
            assert occ.role == "target" or occ.instance_id in {a["object_id"] for a in s.acceptable_tools()}
    assert sum(f > 0.25 for f in fracs) >= 4, fracs
    clear = sample_scene("cut", 100, occlusion=0.0)
    assert "occluder_id" not in clear.occlusion


def test_images_agree_with_the_scene_file(scene_dir):
    rec, K = load_record(scene_dir)
    img = load_images(scene_dir)
    H, W = img["rgb"].shape[:2]
    assert (K.width, K.height) == (W, H)
    part_owner = {p["part_id"]: o["instance_id"] for o in rec["objects"] for p in o["parts"]}
    ids = {o["instance_id"] for o in rec["objects"]}
    assert set(np.unique(img["instance"])) - {0} == ids
    for pid in set(np.unique(img["parts"])) - {0}:
        assert (img["instance"][img["parts"] == pid] == part_owner[pid]).all()
    assert ((img["parts"] > 0) == (img["instance"] > 0)).all()
    for o in rec["objects"]:
        assert (img["instance"] == o["instance_id"]).sum() == o["visible_pixels"]
    assert rec["target"]["function_part"] in {p["name"] for p in rec["objects"][0]["parts"]}
    assert (scene_dir / "instruction.txt").read_text().strip() == rec["instruction"]
    pose = json.loads((scene_dir / "camera_pose.json").read_text())["T_world_camera"]
    np.testing.assert_allclose(pose, rec["camera"]["T_world_camera"])


def test_depth_png_backprojects_onto_the_meshes(scene_dir):
    import trimesh

    rec, K = load_record(scene_dir)
    img = load_images(scene_dir)
    T_wc = np.array(rec["camera"]["T_world_camera"])
    pts = transform_points(T_wc, depth_to_points(img["depth"], K))
    for o in rec["objects"]:
        mesh = read_part_mesh(scene_dir / o["mesh"])
        tm = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
        tm.apply_transform(np.array(o["T_world_object"]))
        sel = pts[img["instance"] == o["instance_id"]]
        sel = sel[np.isfinite(sel).all(1)][::5]
        _, dist, _ = trimesh.proximity.closest_point(tm, sel)
        # depth.png is in whole millimetres: ≤ 0.5 mm along the ray, plus float32 mesh storage.
        assert dist.max() < 1e-3, (o["name"], dist.max())


def test_mesh_files_keep_part_labels(scene_dir):
    rec, _ = load_record(scene_dir)
    for o in rec["objects"]:
        m = read_part_mesh(scene_dir / o["mesh"])
        assert m.part_names == [p["name"] for p in o["parts"]]
        counts = np.bincount(m.face_part, minlength=len(m.part_names))
        assert counts.tolist() == [p["faces"] for p in o["parts"]]


def test_bad_arguments_raise_clear_errors():
    with pytest.raises(UnknownTaskError, match="known tasks"):
        sample_scene("juggle", 0)
    with pytest.raises(PlacementError, match=r"too many|only"):
        sample_scene("cut", 0, n_distractors=40)
    with pytest.raises(PlacementError, match="could not place"):
        sample_scene("cut", 0, n_candidates=8, n_distractors=6, config=SceneSettings(reach=(0.4, 0.5)))
    with pytest.raises(SceneError, match="occlusion"):
        sample_scene("cut", 0, occlusion=1.5)
