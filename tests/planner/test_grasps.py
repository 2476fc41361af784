import numpy as np
import pytest
import trimesh

from services.common.errors import InvalidInputError
from services.planner.grasps import MAX_OPENING, AntipodalSampler, GripperModel
from services.simulator.objects import build_object


def _placed(name, seed=0, at=(0.5, 0.0)):
    m = build_object(name, seed)
    tm = trimesh.Trimesh(m.vertices + [at[0], at[1], 0.0], m.faces, process=False)
    return m, tm


def _part_points(m, tm, part, n=2000):
    faces = np.flatnonzero(m.face_part == m.part_names.index(part))
    sub = tm.submesh([faces], append=True)
    pts, fi = trimesh.sample.sample_surface(sub, n, seed=0)
    return pts, sub.face_normals[fi]


def test_hammer_handle_grasps_are_antipodal_and_collision_free():
    m, tm = _placed("hammer")
    pts, nrm = _part_points(m, tm, "handle")
    grasps = AntipodalSampler().sample(tm, pts, nrm, obstacles=[])
    assert grasps and all(g.width <= MAX_OPENING for g in grasps)
    scores = [g.score for g in grasps]
    assert scores == sorted(scores, reverse=True)
    gm = GripperModel()
    handle = tm.submesh([np.flatnonzero(m.face_part == 0)], append=True)
    for g in grasps[:5]:
        R = g.T_world_ee[:3, :3]
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-9)
        # Contacts lie on the handle, the closing axis is the hand's y, the grasp point is between them.
        _, d, _ = trimesh.proximity.closest_point(handle, g.contacts)
        assert d.max() < 1e-3
        y = (g.contacts[1] - g.contacts[0]) / np.linalg.norm(g.contacts[1] - g.contacts[0])
        assert abs(abs(y @ R[:, 1]) - 1) < 1e-9
        np.testing.assert_allclose(g.tcp, g.contacts.mean(0), atol=1e-9)
        # Independent check: hand and open fingers do not touch the tool, and stay above the table.
        cm = trimesh.collision.CollisionManager()
        cm.add_object("tool", tm)
        for mesh, pose in gm.parts(g.T_world_ee, g.opening):
            assert not cm.in_collision_single(mesh, transform=pose)
            assert (mesh.vertices @ pose[:3, :3].T + pose[:3, 3])[:, 2].min() > 0


def test_an_obstacle_next_to_the_handle_removes_grasps_from_that_side():
    m, tm = _placed("hammer")
    pts, nrm = _part_points(m, tm, "handle")
    free = AntipodalSampler().sample(tm, pts, nrm, obstacles=[])
    wall = trimesh.creation.box(
        (0.6, 0.6, 0.02), transform=trimesh.transformations.translation_matrix([0.5, 0, 0.09])
    )
    blocked = AntipodalSampler().sample(tm, pts, nrm, obstacles=[wall])
    assert len(blocked) <= len(free)
    for g in blocked:
        assert g.T_world_ee[2, 2] > -0.9  # nothing comes straight down through the slab above


def test_a_part_wider_than_the_gripper_fails_with_a_reason():
    big = trimesh.creation.box((0.3, 0.3, 0.3))
    big.apply_translation([0.5, 0, 0.15])
    p, fi = trimesh.sample.sample_surface(big, 500, seed=0)
    with pytest.raises(InvalidInputError, match="max opening"):
        AntipodalSampler().sample(big, p, big.face_normals[fi], obstacles=[])


def test_grasps_near_another_objects_observed_points_are_ranked_after_the_clear_ones():
    """A sheet of observed points 9 cm up over the handle (another object, seen only as depth points): every
    grasp stays, but those whose hand or fingers come near the points rank after those clear of them."""
    from services.planner.config import GraspSettings

    m, tm = _placed("hammer")
    pts, nrm = _part_points(m, tm, "handle")
    g = np.linspace(-0.05, 0.05, 21)
    lo = tm.bounds[0]
    sheet = np.array([(lo[0] + 0.03 + a, b, 0.09) for a in g for b in g])
    cfg = GraspSettings(max_candidates=500)
    free = AntipodalSampler(cfg).sample(tm, pts, nrm, obstacles=[])
    ranked = AntipodalSampler(cfg).sample(tm, pts, nrm, obstacles=[], cloud=sheet)
    key = sorted(tuple(np.round(x.T_world_ee, 9).ravel()) for x in free)
    assert sorted(tuple(np.round(x.T_world_ee, 9).ravel()) for x in ranked) == key  # nothing dropped
    gm = GripperModel()

    def clearance(grasp) -> float:
        d = []
        for mesh, pose in gm.parts(grasp.T_world_ee, grasp.opening):
            posed = mesh.copy().apply_transform(pose)
            d.append(trimesh.proximity.closest_point(posed, sheet)[1].min())
        return float(min(d))

    c = np.array([clearance(x) for x in ranked])
    clear, near = np.flatnonzero(c > 0.02), np.flatnonzero(c < 0.01)
    assert len(clear) and len(near)  # the sheet blocks some grasps and not others
    assert clear.max() < near.min()  # every clear grasp is offered before any blocked one


def test_a_walled_bottle_is_held_across_its_outside_not_pinched_across_one_wall():
    m, tm = _placed("bottle", 1)
    pts, nrm = _part_points(m, tm, "label")
    outer = pts[np.linalg.norm(pts[:, :2] - [0.5, 0.0], axis=1) > 0.5 * np.ptp(pts[:, 0]) - 0.0015]
    grasps = AntipodalSampler().sample(tm, pts, nrm, obstacles=[])
    assert grasps
    # The body is 2R wide (R: the label's outer radius); every grasp closes across it, none across a 2 mm wall.
    R = np.linalg.norm(outer[:, :2] - [0.5, 0.0], axis=1).max()
    for g in grasps:
        assert abs(g.width - 2 * R) < 0.004, (g.width, 2 * R)
        assert (np.linalg.norm(g.contacts[:, :2] - [0.5, 0.0], axis=1) > R - 0.001).all()


def test_the_fingers_open_wide_where_they_clear_the_scene_and_narrow_where_they_do_not():
    """A chopstick alone, planned as a reconstruction: every grasp opens 12 mm beyond each side of it (a
    tool that far off its modelled pose still gets closed on); planned as exact geometry, 4 mm. Low boxes 34 mm from both its sides (a finger is up to 26.5 mm thick): some grasps
    open the narrow 4 mm, each only where the wide opening would put a finger into a box, and every grasp's
    open fingers clear the boxes (checked independently)."""
    from services.planner.config import RECONSTRUCTED_GRASPS, GraspSettings

    m, tm = _placed("chopstick")
    pts, nrm = _part_points(m, tm, "chopstick")
    exact = AntipodalSampler(GraspSettings()).sample(tm, pts, nrm, obstacles=[])
    assert all(g.opening == pytest.approx(g.width / 2 + 0.004) for g in exact)  # exact geometry: 4 mm
    cfg = RECONSTRUCTED_GRASPS
    alone = AntipodalSampler(cfg).sample(tm, pts, nrm, obstacles=[])
    assert alone
    for g in alone:
        assert g.opening == pytest.approx(min(MAX_OPENING / 2, g.width / 2 + cfg.wide_clearance))
    lo, hi = tm.bounds
    width = hi - lo
    across = int(np.argmin(width[:2]))  # the stick's narrow horizontal axis
    boxes = []
    for side in (-1, 1):
        centre = (lo + hi) / 2
        centre[across] += side * (width[across] / 2 + 0.034 + 0.005)
        centre[2] = 0.015
        size = np.array([0.3, 0.3, 0.03])
        size[across] = 0.01
        boxes.append(trimesh.creation.box(size, transform=trimesh.transformations.translation_matrix(centre)))
    hemmed = AntipodalSampler(cfg).sample(tm, pts, nrm, obstacles=boxes)
    assert hemmed
    gm = GripperModel()
    cm = trimesh.collision.CollisionManager()
    for i, b in enumerate(boxes):
        cm.add_object(f"box{i}", b)

    def hits(g, opening: float) -> bool:
        return any(
            cm.in_collision_single(mesh, transform=pose) for mesh, pose in gm.parts(g.T_world_ee, opening)
        )

    narrow = [g for g in hemmed if g.opening == pytest.approx(g.width / 2 + cfg.clearance)]
    assert narrow
    for g in hemmed:
        assert not hits(g, g.opening)
    for g in narrow:  # narrow only where the wide opening would touch a box
        assert hits(g, g.width / 2 + cfg.wide_clearance)


def test_opening_cover_is_the_share_of_the_mouth_under_the_hand():
    from services.planner.skills import RegionGeometry
    from services.planner.skills.pour import opening_cover

    a = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    ring = np.c_[0.5 + 0.04 * np.cos(a), 0.04 * np.sin(a), np.full_like(a, 0.1)]
    mouth = RegionGeometry.from_points(ring, np.tile([0.0, 0.0, 1.0], (len(a), 1)))
    g = np.arange(-0.1, 0.1001, 0.002)
    xx, yy = np.meshgrid(g, g, indexing="ij")
    half = np.c_[0.5 + xx.ravel(), yy.ravel(), np.full(xx.size, 0.12)]
    half = half[half[:, 0] < 0.5]  # a slab over the -x half of the mouth, 2 cm above it
    assert abs(opening_cover(half, mouth, 0.15) - 0.5) < 0.08
    assert opening_cover(half + [0.0, 0.0, 0.2], mouth, 0.15) == 0.0  # beyond the height
    assert opening_cover(half - [0.2, 0.0, 0.0], mouth, 0.15) == 0.0  # beside the mouth


def test_a_pour_grasp_leaves_the_mugs_mouth_clear():
    """A top-down grasp of a mug's handle, next to its rim, puts the palm over the mouth (tipped, the content
    pours onto it); the sampler ranks such grasps after those that leave the mouth clear."""
    from services.planner.config import KeyPoseSettings
    from services.planner.skills import RegionGeometry
    from services.planner.tool_use import grasp_demotion, hand_cover

    m, tm = _placed("mug")
    pts, nrm = _part_points(m, tm, "handle")
    rim = RegionGeometry.from_points(*_part_points(m, tm, "rim"))
    S = KeyPoseSettings()

    def cover(g):
        return hand_cover(g, rim, S)

    plain = AntipodalSampler().sample(tm, pts, nrm, obstacles=[])
    assert cover(plain[0]) > S.pour_max_cover  # the best-scored grasp comes from above, over the mouth
    ranked = AntipodalSampler().sample(tm, pts, nrm, obstacles=[], demote=grasp_demotion("pour", rim, S))
    covers = [cover(g) > S.pour_max_cover for g in ranked]
    assert not covers[0] and covers == sorted(covers)  # clear grasps first, then the rest
    assert grasp_demotion("cut", rim, S) is None


def test_grasps_whose_contacts_were_both_seen_come_before_those_on_guessed_surface():
    """A bottle seen from -x: its +x half is what a reconstruction guesses. A grasp closing along x puts a
    finger on that half (2-5 cm from every seen point); ranked with ``seen``, the grasps closing across
    the silhouette (both contacts seen) come first, and every grasp records how far its contacts are."""
    m, tm = _placed("bottle", 1)
    pts, nrm = _part_points(m, tm, "label")
    surf = trimesh.sample.sample_surface(tm, 6000, seed=1)[0]
    seen = surf[surf[:, 0] < 0.5 + 0.002]  # the half facing the camera at -x
    plain = AntipodalSampler().sample(tm, pts, nrm, obstacles=[])
    ranked = AntipodalSampler().sample(tm, pts, nrm, obstacles=[], seen=seen)
    cut = AntipodalSampler().cfg.unseen_contact

    def along_x(g):
        d = g.contacts[1] - g.contacts[0]
        return abs(d[0]) / np.linalg.norm(d)

    assert any(along_x(g) > 0.7 for g in plain[:5])  # unranked, some close along the view
    both = [g for g in ranked if g.details["unseen"] <= cut]
    assert both and ranked[: len(both)] == both  # the seen grasps first, in score order among themselves
    assert all(along_x(g) < 0.5 for g in both)
    assert all(g.details["unseen"] > cut for g in ranked[len(both) :])
