import numpy as np
import pytest
import trimesh

from services.common.errors import InvalidInputError
from services.planner.config import KeyPoseSettings
from services.planner.skills import RegionGeometry, key_poses
from services.planner.skills.cut import PITCH_BLOCK, cutting_vector, span_depth
from services.planner.skills.lift import insertion_vector, socket_vector

S = KeyPoseSettings()
DEG = 1.0  # tolerance on alignments, degrees
MM = 1e-3


def _angle(a, b):
    a, b = np.asarray(a) / np.linalg.norm(a), np.asarray(b) / np.linalg.norm(b)
    return np.degrees(np.arccos(np.clip(a @ b, -1, 1)))


def _rigid(M):
    R = M[:3, :3]
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-9) and np.linalg.det(R) > 0


@pytest.mark.parametrize("variant", [0, 1, 5])
def test_pound(region, variant):
    tool = region("hammer", "head", at=(0.45, 0.2), yaw=0.4)
    grasp = region("hammer", "handle", at=(0.45, 0.2), yaw=0.4)
    target = region("peg", "head", at=(0.55, -0.1))
    plan = key_poses("pound", grasp, tool, target, S, variant)
    nB = target.normal()
    assert _angle(nB, [0, 0, 1]) < 5  # the peg's head faces up
    top = (target.points @ nB).max()
    for kp, gap in zip(plan.poses, (S.pound_offset, -S.pound_depth), strict=True):
        _rigid(kp.M)
        face = np.array(kp.constraint["tool_face_normal"])
        assert _angle(kp.M[:3, :3] @ face, -nB) < DEG
        moved = tool.transformed(kp.M)
        assert abs((moved.points @ nB).min() - top - gap) < MM


def test_a_tilted_striking_face_follows_through_over_the_target():
    """A 10 cm bar tilted 30° about y, its centre over a 1 cm peg head: the part over the head lies 0 m
    (± 5 mm × tan 30°) from the bar's centre line; its far end, 2.5 cm lower, lands beside the head."""
    from services.planner.skills.pound import striking_low

    t = np.linspace(-0.05, 0.05, 201)
    a = np.radians(30.0)
    bar = np.stack([t * np.cos(a), np.zeros_like(t), -t * np.sin(a)], axis=1)
    ang = np.linspace(0, 2 * np.pi, 32, endpoint=False)
    head = np.stack([0.005 * np.cos(ang), 0.005 * np.sin(ang), np.zeros_like(ang)], axis=1)
    up = np.array([0.0, 0.0, 1.0])
    low = striking_low(bar, head, up)
    assert abs(low) <= 0.01 * np.tan(a) + 1e-9  # within the head's 5 mm and the 5 mm margin
    assert (bar @ up).min() == pytest.approx(-0.05 * np.sin(a))  # what the whole bar's lowest point gives
    far = head + [0.5, 0.0, 0.0]  # nothing of the bar over it: the whole bar's lowest point
    assert striking_low(bar, far - far.mean(axis=0) + [0.5, 0, 0], up) == pytest.approx(-0.05 * np.sin(a))


def test_cut_regions_are_apart_before_and_intersect_after(region):
    tool = region("knife", "blade", at=(0.4, 0.25), yaw=-0.3)
    grasp = region("knife", "handle", at=(0.4, 0.25), yaw=-0.3)
    target = region("cake", "frosting", at=(0.6, 0.0))
    plan = key_poses("cut", grasp, tool, target, S)
    _o, v = cutting_vector(tool)
    assert abs(v @ tool.obb.rotation[:, 2]) < 1e-9  # perpendicular to the shortest OBB edge
    nB = target.normal()
    top = (target.points @ nB).max()
    pre, post = (tool.transformed(k.M) for k in plan.poses)
    for k in plan.poses:
        assert _angle(k.M[:3, :3] @ v, -nB) < DEG
    assert abs((pre.points @ nB).min() - top - S.cut_offset) < MM  # apart by the offset
    depth = plan.poses[1].constraint["depth"]
    assert 0 < depth <= S.cut_depth
    assert abs((post.points @ nB).min() - (top - depth)) < MM  # blade inside the cake
    xy = target.points[:, :2]
    inside = (
        np.linalg.norm(post.points[:, :2] - xy.mean(0), axis=1)
        < np.linalg.norm(xy - xy.mean(0), axis=1).max()
    )
    assert inside.any() and (post.points[inside] @ nB < top).any()


def test_a_pitched_blade_cuts_until_it_spans_most_of_the_target():
    """A 16 cm blade edge pitched 20° enters tip first: inside a 20 cm target it spans d / tan 20° at
    depth d, so 70 % of its length needs d = 0.112 · tan 20°. Level, any depth spans it all; the cap
    holds."""
    up = np.array([0.0, 0.0, 1.0])
    t = np.linspace(0.0, 0.16, 161)
    edge = np.stack([t, np.zeros_like(t), t * np.tan(np.radians(20.0))], axis=1)
    cake = np.stack([np.linspace(-0.1, 0.1, 50), np.zeros(50), np.zeros(50)], axis=1)
    need = 0.7 * 0.16 * np.tan(np.radians(20.0))
    assert span_depth(edge, cake, up, 0.7, 0.03, 0.1) == pytest.approx(need, abs=0.001)
    assert span_depth(edge, cake, up, 0.7, 0.03, 0.035) == pytest.approx(0.035)  # capped
    assert span_depth(edge, cake, up, 0.7, 0.05, 0.1) == pytest.approx(0.05)  # already deep enough
    level = edge * [1.0, 1.0, 0.0]
    assert span_depth(level, cake, up, 0.7, 0.03, 0.1) == pytest.approx(0.03)


def test_a_pitched_cut_goes_deeper_and_stays_above_the_table(region):
    tool = region("knife", "blade", at=(0.4, 0.25), yaw=-0.3)
    grasp = region("knife", "handle", at=(0.4, 0.25), yaw=-0.3)
    target = region("cake", "frosting", at=(0.6, 0.0))
    level = key_poses("cut", grasp, tool, target, S, 0)
    pitched = key_poses("cut", grasp, tool, target, S, PITCH_BLOCK)
    assert level.poses[1].constraint["depth"] <= S.cut_depth
    post = tool.transformed(pitched.poses[1].M)
    top = target.points[:, 2].max()
    assert pitched.poses[1].constraint["depth"] > level.poses[1].constraint["depth"] + 0.005
    assert post.points[:, 2].min() >= S.table_z + 0.01 - MM  # the tip stays a centimetre off the table
    inside = post.points[post.points[:, 2] < top]
    long = np.linalg.svd(post.points[:, :2] - post.points[:, :2].mean(0))[2][0]
    span = np.ptp(inside[:, :2] @ long) / min(
        np.ptp(post.points[:, :2] @ long), np.ptp(target.points[:, :2] @ long)
    )
    assert span >= min(S.cut_span_fraction, 0.6) - 0.02


@pytest.mark.parametrize("category", ["bread", "cake"])
def test_sliding_the_hand_past_the_target_keeps_most_of_the_blade_in_it(region, category):
    # The blade slides along itself until the hand is beyond the target's far side; that slide stops where
    # less than cut_span_fraction of the shorter of blade and target (along the blade) would stay covered.
    tool = region("knife", "blade", at=(0.4, 0.25), yaw=-0.3)
    grasp = region("knife", "handle", at=(0.4, 0.25), yaw=-0.3)
    target = region(category, "crust" if category == "bread" else "frosting", at=(0.6, 0.0), yaw=0.9)
    for variant in (0, 1, 2, 3):
        plan = key_poses("cut", grasp, tool, target, S, variant)
        post = tool.transformed(plan.poses[1].M)
        long = np.linalg.svd(post.points[:, :2] - post.points[:, :2].mean(0))[2][0]
        b, t = post.points[:, :2] @ long, target.points[:, :2] @ long
        covered = min(b.max(), t.max()) - max(b.min(), t.min())
        assert covered >= S.cut_span_fraction * min(np.ptp(b), np.ptp(t)) - MM


def test_a_short_handle_over_a_long_target_keeps_the_blade_in_it():
    # A 10 cm blade with a 4 cm handle right behind it over a box 24 cm × 8 cm: the hand cannot get past
    # the far side without taking the blade out of it; the slide stops with 70 % of it covered. (Across
    # the box, the slide sized by the box's half-diagonal took the blade out of it altogether.)
    def box(extents, centre):
        m = trimesh.creation.box(extents)
        m.apply_translation(centre)
        return RegionGeometry.from_faces(m.vertices, m.faces, 2000)

    blade = box((0.10, 0.025, 0.002), (0.40, 0.30, 0.012))
    grasp = box((0.04, 0.015, 0.012), (0.47, 0.30, 0.012))
    target = box((0.24, 0.08, 0.05), (0.60, 0.00, 0.025))
    for variant in range(4):  # along the loaf and across it, either way round
        post = blade.transformed(key_poses("cut", grasp, blade, target, S, variant).poses[1].M)
        long = np.linalg.svd(post.points[:, :2] - post.points[:, :2].mean(0))[2][0]
        b, t = post.points[:, :2] @ long, target.points[:, :2] @ long
        covered = min(b.max(), t.max()) - max(b.min(), t.min())
        assert covered >= S.cut_span_fraction * min(np.ptp(b), np.ptp(t)) - MM


def test_lift_insertion_follows_the_socket(region):
    tool = region("stick", "stick", at=(0.35, 0.3), yaw=0.2)
    grasp = tool
    target = region("mug", "handle", at=(0.6, -0.05), yaw=1.0)
    plan = key_poses("lift", grasp, tool, target, S)
    tip, u = insertion_vector(tool, grasp)
    c, sv = socket_vector(target)
    assert abs(u @ tool.obb.rotation[:, 0]) > 1 - 1e-9 and abs(sv @ target.obb.rotation[:, 2]) > 1 - 1e-9
    pre, post, up = plan.poses
    for k in plan.poses:
        assert _angle(k.M[:3, :3] @ u, sv) < DEG
    tip_pre = pre.M[:3, :3] @ tip + pre.M[:3, 3]
    assert np.linalg.norm(tip_pre - (c - S.insert_offset * sv)) < MM
    tip_post = post.M[:3, :3] @ tip + post.M[:3, 3]
    assert np.linalg.norm(tip_post - tip_pre - S.insert_distance * sv) < MM
    np.testing.assert_allclose(up.M[:3, 3] - post.M[:3, 3], [0, 0, S.lift_height], atol=1e-9)


def test_a_socket_in_two_pieces_is_entered_at_one_of_them(region):
    # A pot has a handle on each side: the region's OBB centre lies inside the pot, between them.
    tool = region("stick", "stick", at=(0.35, 0.3), yaw=0.2)
    target = region("pot", "handle", at=(0.55, -0.1), yaw=0.4)
    pieces = target.pieces()
    assert len(pieces) == 2
    assert sum(len(q.points) for q in pieces) == len(target.points)
    near, far = (np.linalg.norm(q.centroid[:2]) for q in pieces)
    assert near < far  # nearest to the robot base first
    assert all(q.obb.extents[0] < 0.07 for q in pieces)  # one handle each, not the pot's width
    mug = region("mug", "handle", at=(0.6, -0.05))
    assert len(mug.pieces()) == 1
    for variant, piece in ((0, pieces[0]), (1, pieces[1])):
        plan = key_poses("lift", tool, tool, target, S, variant=variant)
        c = np.array(plan.vectors["socket_vector"]["origin"])
        np.testing.assert_allclose(c, piece.obb.center, atol=1e-9)
        sv = np.array(plan.vectors["socket_vector"]["direction"])
        assert abs(sv @ piece.obb.rotation[:, 2]) > 1 - 1e-9  # through that handle's loop


def test_sweep_pushes_along_the_direction(region):
    tool = region("broom", "bristles", at=(0.4, -0.3), yaw=np.pi / 2)
    grasp = region("broom", "handle", at=(0.4, -0.3), yaw=np.pi / 2)
    target = region("block", "block", at=(0.55, 0.0))
    d = np.array([0.0, 1.0, 0.0])
    plan = key_poses("sweep", grasp, tool, target, S, sweep_direction=d)
    ns = np.array(plan.poses[0].constraint["target_normal"])
    assert _angle(ns, -d) < 10  # the block's face looking against the sweep direction
    p = np.array(plan.vectors["target_point"])
    pre, _post = (tool.transformed(k.M) for k in plan.poses)
    face = np.array(plan.poses[0].constraint["tool_face_normal"])
    assert _angle(plan.poses[0].M[:3, :3] @ face, -ns) < DEG
    assert abs(((pre.points - p) @ ns).min() - S.sweep_offset) < MM
    # A block slides: the tool closes the gap, then pushes it the whole distance.
    travel = S.sweep_distance + S.sweep_offset / float(-(ns @ d))
    np.testing.assert_allclose(plan.poses[1].M[:3, 3] - plan.poses[0].M[:3, 3], travel * d, atol=1e-9)
    assert plan.vectors["target_rolls"] is False


def test_a_ball_rolls_and_a_block_or_a_sponge_does_not():
    from services.planner.skills.sweep import rolls

    ball = trimesh.creation.icosphere(3, radius=0.03)
    ball.apply_translation([0.5, 0.0, 0.03])
    block = trimesh.creation.box((0.05, 0.045, 0.045))
    block.apply_translation([0.5, 0.0, 0.0225])
    block.apply_transform(trimesh.transformations.rotation_matrix(0.4, [0, 0, 1], [0.5, 0.0, 0.0]))
    sponge = trimesh.creation.box((0.11, 0.07, 0.03))
    sponge.apply_translation([0.5, 0.0, 0.015])
    assert rolls(ball, S)
    assert not rolls(block, S) and not rolls(sponge, S) and not rolls(None, S)
    # A ball half buried in a slab (a reconstruction filled down to the table) is still round on top.
    slab = trimesh.creation.cylinder(0.03, 0.028, sections=48)
    slab.apply_translation([0.5, 0.0, 0.014])
    filled = trimesh.util.concatenate([ball, slab])
    assert rolls(filled, S)


def test_a_rolling_target_is_pushed_slowly_and_its_run_on_short(region):
    tool = region("broom", "bristles", at=(0.4, -0.3), yaw=np.pi / 2)
    grasp = region("broom", "handle", at=(0.4, -0.3), yaw=np.pi / 2)
    target = region("block", "block", at=(0.55, 0.0))
    ball = trimesh.creation.icosphere(3, radius=0.03)
    ball.apply_translation(np.r_[target.centroid[:2], 0.03])
    d = np.array([0.0, 1.0, 0.0])
    rolled = key_poses("sweep", grasp, tool, target, S, sweep_direction=d, target_mesh=ball)
    slid = key_poses("sweep", grasp, tool, target, S, sweep_direction=d)
    assert rolled.vectors["target_rolls"] is True and slid.vectors["target_rolls"] is False
    # The block's face looks straight at the push: the gap is the offset, for both.
    for p, short in ((rolled, S.roll_coast), (slid, 0.0)):
        push = p.poses[1].M[:3, 3] - p.poses[0].M[:3, 3]
        np.testing.assert_allclose(push, (S.sweep_distance + S.sweep_offset - short) * d, atol=1e-6)
    assert rolled.poses[1].constraint["max_speed"] == S.roll_push_speed
    assert "max_speed" not in slid.poses[1].constraint


def test_pour_tilts_over_the_rim(region):
    tool = region("kettle", "spout", at=(0.4, 0.3), yaw=0.5)
    grasp = region("kettle", "handle", at=(0.4, 0.3), yaw=0.5)
    target = region("bowl", "rim", at=(0.6, -0.1))
    plan = key_poses("pour", grasp, tool, target, S)
    rim = plan.vectors["rim"]
    pt = np.array(plan.vectors["pour_point"])
    out = np.array(plan.vectors["pour_direction"])
    for k, tilt in zip(plan.poses, (S.pre_pour_tilt_deg, S.post_pour_tilt_deg), strict=True):
        _rigid(k.M)
        p = k.M[:3, :3] @ pt + k.M[:3, 3]
        height = np.clip(S.pour_height_radii * rim["radius"], S.pour_min_height, S.pour_height)
        assert abs(p[2] - rim["centre"][2] - height) < MM
        lateral = np.linalg.norm(p[:2] - np.array(rim["centre"][:2]))
        assert abs(lateral - S.pour_lateral * rim["radius"]) < MM
        d = k.M[:3, :3] @ out
        elev = np.degrees(np.arcsin(out[2]))  # the pour direction above horizontal as the kettle stands
        # Tilted below horizontal; the opening (world up as it stood) turned within [pour_empty_tilt_deg,
        # pour_max_turn_deg] at the post-pour pose, at most pre_pour_max_turn_deg at the pre-pour pose.
        post = k.name == "post-pour"
        least, most = (S.pour_empty_tilt_deg, S.pour_max_turn_deg) if post else (0.0, S.pre_pour_max_turn_deg)
        turn = float(np.clip(elev + tilt, least, most))
        assert abs(np.degrees(np.arccos(np.clip((k.M[:3, :3] @ [0, 0, 1])[2], -1, 1))) - turn) < DEG
        if turn == elev + tilt:
            assert abs(np.degrees(np.arcsin(-d[2])) - tilt) < DEG
        if tilt < 89:
            to_centre = np.array(rim["centre"][:2]) - p[:2]
            assert d[:2] @ to_centre > 0  # tilted towards the target
    # The pour point is on the spout, away from the grasp.
    assert np.linalg.norm(pt - grasp.centroid) > np.linalg.norm(tool.centroid - grasp.centroid)


def test_variants_resample_ambiguities(region):
    tool = region("knife", "blade")
    a = cutting_vector(tool, 0)[1]
    b = cutting_vector(tool, 4)[1]
    np.testing.assert_allclose(a, -b)
    grasp = region("knife", "handle")
    target = region("cake", "frosting", at=(0.6, 0.0))
    p0 = key_poses("cut", grasp, tool, target, S, 0).poses[0].M
    p1 = key_poses("cut", grasp, tool, target, S, 1).poses[0].M
    assert not np.allclose(p0, p1)


def test_unknown_task_and_bad_regions():
    with pytest.raises(InvalidInputError, match="task"):
        key_poses("juggle", None, None, None)
    from services.planner.skills import RegionGeometry

    with pytest.raises(InvalidInputError, match=r"region\.points"):
        RegionGeometry.from_points(np.zeros((0, 3)), np.zeros((0, 3)))


def test_the_planner_task_list_is_the_skill_registry():
    from services.common.vocab import PLANNED_TASKS
    from services.planner.skills import skill, skills

    assert sorted(skills()) == sorted(PLANNED_TASKS)
    with pytest.raises(ValueError, match="registered twice"):
        skill("pound")(lambda inp: None)
    with pytest.raises(InvalidInputError, match="no key poses for task 'stir'"):
        key_poses("stir", *(None,) * 3)


def _broom(region):
    """A broom lying across the robot's front, sweeping towards +y: its bristles and handle regions, its
    whole mesh's world vertices (N, 3) and the sweep direction."""
    from services.simulator.objects import build_object
    from services.simulator.scene import rot_z, translation

    at, yaw = (0.4, -0.3), np.pi / 2
    T = translation([at[0], at[1], 0.0]) @ rot_z(yaw)
    whole = build_object("broom", 0).vertices @ T[:3, :3].T + T[:3, 3]
    bristles, handle = (region("broom", part, at=at, yaw=yaw) for part in ("bristles", "handle"))
    return bristles, handle, whole, np.array([0.0, 1.0, 0.0])


def test_a_sweep_variant_that_would_pass_over_the_target_gives_way_to_one_that_pushes_it(region):
    """Raised clear of the table, some spins of a broom carry its bristles over a ball; the skill then takes
    the next variant whose bristles reach the ball's lower three quarters, and keeps the variant when none does."""
    from services.planner.skills.sweep import _sweep_once, sweep

    tool, grasp, whole, d = _broom(region)
    ball = region("ball", "ball", at=(0.55, 0.0))
    z0, z1 = ball.points[:, 2].min(), ball.points[:, 2].max()
    limit = z1 - 0.25 * (z1 - z0)  # the ball's lower three quarters

    def lowest(plan) -> float:
        return float(tool.transformed(plan.poses[0].M).points[:, 2].min())

    raw = [lowest(_sweep_once(tool, ball, S, d, v, grasp, whole)) for v in range(12)]
    assert max(raw) > limit + 0.01  # the premise: some variants pass over the ball
    for v in range(12):
        plan = sweep(tool, ball, S, d, v, grasp, whole)
        assert lowest(plan) <= limit and plan.variant >= v
    flat = region("plate", "well", at=(0.55, 0.0))  # 6 mm high: no broom variant reaches below 4.5 mm
    plan = sweep(tool, flat, S, d, 1, grasp, whole)
    assert plan.variant == 1 and not plan.vectors["reaches_target"]


def test_the_clearance_lift_is_the_obstacle_height_under_the_swept_tool_plus_the_clearance():
    from services.planner.skills.sweep import clearance_lift

    tool = np.array([[0.0, 0.0, 0.005], [0.02, 0.0, 0.005], [0.0, 0.01, 0.02]])  # a blade 5 mm up
    d = np.array([0.0, 1.0, 0.0])
    bar = np.array([[x, 0.10, 0.018] for x in np.linspace(-0.05, 0.05, 21)])  # an 18 mm bar 10 cm ahead
    assert clearance_lift(tool, np.eye(4), d, 0.15, bar, 0.005) == pytest.approx(0.018 + 0.005 - 0.005)
    assert clearance_lift(tool, np.eye(4), d, 0.05, bar, 0.005) == 0.0  # the sweep stops short of it
    beside = bar + [0.2, 0.0, 0.0]
    assert clearance_lift(tool, np.eye(4), d, 0.15, beside, 0.005) == 0.0  # not under the path
    flat = bar * [1.0, 1.0, 0.0] + [0.0, 0.0, 0.002]
    assert clearance_lift(tool, np.eye(4), d, 0.15, flat, 0.005) == 0.0  # on the table: ignored


def test_a_sweep_passes_over_a_low_object_in_its_path_but_not_over_the_target(region):
    """A knife lying against the block's near side: the broom's poses rise to pass 5 mm over it while the
    bristles still push the block's lower three quarters; a box as tall as the block is not passed over."""
    from services.planner.skills.sweep import sweep

    tool, grasp, whole, d = _broom(region)
    block = region("block", "block", at=(0.55, 0.0))
    free = sweep(tool, block, S, d, 0, grasp, whole)
    y0 = block.points[:, 1].min()
    xs, ys = np.meshgrid(np.linspace(0.40, 0.70, 61), np.linspace(y0 - 0.09, y0 - 0.002, 40))
    knife = np.stack([xs.ravel(), ys.ravel(), np.full(xs.size, 0.012)], axis=1)  # 12 mm high, in the path
    over = sweep(tool, block, S, d, 0, grasp, whole, knife)

    def lowest(plan) -> float:
        M = plan.poses[0].M
        return float((whole @ M[:3, :3].T + M[:3, 3])[:, 2].min())

    assert over.vectors["over_obstacle"] and over.vectors["reaches_target"]
    assert lowest(free) < 0.012  # the premise: without the knife's points the broom would hit it
    assert lowest(over) == pytest.approx(0.012 + S.table_clearance, abs=1e-6)
    np.testing.assert_allclose(over.poses[0].M[:2], free.poses[0].M[:2])  # only raised
    tall = knife * [1.0, 1.0, 0.0] + [0.0, 0.0, float(block.points[:, 2].max())]
    blocked = sweep(tool, block, S, d, 0, grasp, whole, tall)
    assert not blocked.vectors["over_obstacle"]
    np.testing.assert_allclose(blocked.poses[0].M, free.poses[0].M)


@pytest.mark.parametrize("seed,yaw", [(0, 0.3), (1, -1.1), (2, 2.0)])
def test_a_rounded_blade_is_measured_along_its_symmetry_axis(region, seed, yaw):
    """A spatula's blade is a rounded trapezoid, symmetric about its object x axis: its long axis is that
    axis (rotated by the yaw), its width the horizontal perpendicular, its thin axis vertical, so a cut
    brings the blade's length level into the target."""
    from services.planner.skills.cut import blade_axes

    tool = region("spatula", "blade", seed=seed, yaw=yaw)
    long, middle, thin = blade_axes(tool)
    assert min(_angle(long, [np.cos(yaw), np.sin(yaw), 0]), _angle(-long, [np.cos(yaw), np.sin(yaw), 0])) < 2
    assert abs(middle[2]) < 0.02 and abs(thin[2]) > 0.999
    assert abs(cutting_vector(tool)[1] @ long) < 1e-9


def test_the_handle_is_slid_past_the_far_side_of_the_target():
    """A box target 10 cm wide and 5 cm tall; a handle 1 cm below its top reaching from its centre 10 cm
    along +x must move 5 cm (to the far side) + the 1 cm margin; a handle above top + margin, or beside
    the target across, needs nothing."""
    from services.planner.skills.cut import handle_clearance_shift

    g = np.stack(np.meshgrid(np.linspace(-0.05, 0.05, 21), np.linspace(-0.05, 0.05, 21), [0.0, 0.05]), -1)
    target = g.reshape(-1, 3)
    z, x = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])
    handle = np.stack([np.linspace(0.0, 0.1, 11), np.zeros(11), np.full(11, 0.04)], 1)
    assert handle_clearance_shift(handle, target, z, x, top=0.05) == pytest.approx(0.06)
    assert handle_clearance_shift(handle + [0, 0, 0.03], target, z, x, top=0.05) == 0.0
    assert handle_clearance_shift(handle + [0, 0.1, 0], target, z, x, top=0.05) == 0.0


@pytest.mark.parametrize(("seed", "yaw"), [(0, 0.3), (1, 0.3), (1, 1.7), (3, 1.7)])
def test_pour_turns_a_mug_mouth_down_even_from_a_smeared_rim(region, seed, yaw):
    """A reconstructed rim is a band that bleeds 2 cm down the wall; its spout arc's shortest OBB axis may then
    lie horizontal (measured on pipeline regions: 45–93° off on 10 of 15). The pour direction runs from the
    tool's centroid to the spout, so the mug still keeps its content at pre-pour and turns its mouth below
    horizontal, towards the target, at post-pour."""
    at = (0.4, 0.3)
    rim = region("mug", "rim", seed, at=at, yaw=yaw)
    handle = region("mug", "handle", seed, at=at, yaw=yaw)
    belly = region("mug", "belly", seed, at=at, yaw=yaw)
    target = region("bowl", "rim", at=(0.6, -0.1))
    rng = np.random.default_rng(seed)
    p = rim.points.copy()
    p[:, 2] -= rng.uniform(0.0, 0.02, len(p))
    p += rng.normal(0.0, 0.002, p.shape)
    smeared = RegionGeometry.from_points(p, rim.normals)
    whole = np.concatenate([handle.points, belly.points, rim.points])
    for tool_fn in (rim, smeared):
        plan = key_poses("pour", handle, tool_fn, target, S, 0, None, whole)
        pre, post = (k.M[:3, :3] @ np.array([0.0, 0.0, 1.0]) for k in plan.poses)  # the mug's axis
        assert pre[2] > 0.2, pre  # the mouth still faces up: nothing spills on the way
        assert post[2] < -0.3, post  # the mouth faces below horizontal: the content falls out
        centre = np.array(plan.vectors["rim"]["centre"][:2])
        mouth = plan.poses[1].M[:3, :3] @ rim.centroid + plan.poses[1].M[:3, 3]
        assert post[:2] @ (centre - mouth[:2]) > 0  # ... towards the target


def _object_mesh(category: str, at, yaw: float, seed: int = 0):
    """A whole scene-kit object (trimesh, world frame) placed like ``part_region`` places its parts."""
    import trimesh

    from services.simulator.objects import build_object
    from services.simulator.scene import rot_z, translation

    m = build_object(category, seed)
    T = translation([at[0], at[1], 0.0]) @ rot_z(yaw)
    return trimesh.Trimesh(m.vertices @ T[:3, :3].T + T[:3, 3], m.faces, process=False)


@pytest.mark.parametrize("yaw", [0.0, 1.0, 2.5])
def test_a_socket_axis_holds_when_the_region_takes_in_some_of_the_body(region, yaw):
    # A part segmentation that takes in some of the mug's belly beside the handle tilts the region's box
    # (its smallest edge no longer crosses the handle's loop); the handle's place beside the body does not.
    at = (0.6, -0.05)
    clean = region("mug", "handle", at=at, yaw=yaw)
    belly = region("mug", "belly", at=at, yaw=yaw)
    near = np.linalg.norm(belly.points - clean.centroid, axis=1) < 0.045
    dirty = RegionGeometry.from_points(
        np.concatenate([clean.points, belly.points[near]]),
        np.concatenate([clean.normals, belly.normals[near]]),
    )
    axis = clean.obb.rotation[:, 2]  # the loop's normal: the ground-truth socket axis
    assert abs(axis[2]) < 0.05
    s0 = dirty.obb.rotation[:, 2]
    assert min(_angle(s0, axis), _angle(-s0, axis)) > 20  # the premise: the box misleads
    c, sv = socket_vector(dirty, 0, _object_mesh("mug", at, yaw))
    assert min(_angle(sv, axis), _angle(-sv, axis)) < 5
    assert sv @ (c * [1, 1, 0]) > 0  # pushed away from the robot base
    _, sv_old = socket_vector(dirty)  # without the target's mesh: the box, as before
    np.testing.assert_allclose(np.abs(sv_old), np.abs(s0), atol=1e-9)


@pytest.mark.parametrize("category", ["basket", "bucket"])
def test_a_handle_over_the_top_is_entered_midway_up_its_opening_when_its_region_reaches_down(
    region, category
):
    # A reconstruction fills the space under a bail down to the table, and part segmentation labels
    # that fill as handle: the region's box centre drops towards the rim; the opening does not move.
    at, yaw = (0.5, -0.2), 0.4
    clean = region(category, "handle", at=at, yaw=yaw)
    mesh = _object_mesh(category, at, yaw)
    rng = np.random.default_rng(0)
    top = clean.points[clean.points[:, 2] > np.percentile(clean.points[:, 2], 60)]
    pick_ = top[rng.integers(len(top), size=1500)]
    sheet = pick_ * [1, 1, 0] + np.c_[np.zeros((1500, 2)), rng.uniform(0, 1, 1500) * pick_[:, 2]]
    dirty = RegionGeometry.from_points(
        np.concatenate([clean.points, sheet]),
        np.concatenate([clean.normals, np.tile(clean.normals[:1], (1500, 1))]),
    )
    c_clean, _ = socket_vector(clean, 0, mesh)
    c_box, _ = socket_vector(dirty)
    assert c_clean[2] - c_box[2] > 0.02  # the premise: the box centre is low
    c, sv = socket_vector(dirty, 0, mesh)
    assert abs(c[2] - c_clean[2]) < 0.01 and abs(sv[2]) < 0.02


@pytest.mark.parametrize(
    ("category", "part", "kind"),
    [
        ("ring", "ring", "vertical"),
        ("bucket", "handle", "level"),
        ("kettle", "handle", "level"),
        ("pot", "handle", "level"),
    ],
)
def test_a_socket_axis_agrees_with_the_loops_normal_on_clean_regions(region, category, part, kind):
    at, yaw = (0.55, 0.1), 0.7
    target = region(category, part, at=at, yaw=yaw).pieces()[0]
    axis = target.obb.rotation[:, 2]
    from services.planner.skills.lift import socket_axis

    ax, _ = socket_axis(target.points, _object_mesh(category, at, yaw).centroid)
    assert min(_angle(ax, axis), _angle(-ax, axis)) < 3
    c, sv = socket_vector(target, 0, _object_mesh(category, at, yaw))
    c0, sv0 = socket_vector(target)  # a clean region's box agrees: it is kept, exact
    np.testing.assert_allclose(c[:2], c0[:2], atol=1e-12)
    if kind == "vertical":
        np.testing.assert_allclose(sv, sv0, atol=1e-12)
    else:  # the box's axis, levelled: the loop stands upright
        np.testing.assert_allclose(sv, np.r_[sv0[:2], 0.0] / np.linalg.norm(sv0[:2]), atol=1e-12)
    if category in ("bucket", "kettle"):  # over the top: under the handle, over the body
        under = np.percentile(target.points[:, 2], 98) - target.obb.extents.min()
        assert under - 0.02 < c[2] < under
    else:
        assert c[2] == c0[2]
    if kind == "vertical":
        assert _angle(sv, [0, 0, -1]) < 1  # a ring lying flat is entered from above
    else:
        assert abs(sv[2]) < 0.02  # a handle is entered level


def test_the_sweep_pushes_through_the_middle_of_a_noisy_ball():
    """A ball (r 3 cm at (0.5, 0, 0.03)) whose normals carry 15° of noise, pushed along +y: the pushed point
    is on the line through its middle (within 5 mm, where the noisiest normal alone picked a point far off
    it) and the normal is -y, the sphere's there. Not centred, the push goes where the normal faces it best."""
    from services.planner.skills.sweep import sweep_normal

    rng = np.random.default_rng(3)
    sphere = trimesh.creation.icosphere(4, radius=0.03)
    c = np.array([0.5, 0.0, 0.03])
    pts, _ = trimesh.sample.sample_surface(sphere, 4000, seed=1)
    pts = np.asarray(pts)
    noisy = pts / 0.03 + rng.normal(0.0, np.radians(15) / np.sqrt(3), pts.shape)
    ball = RegionGeometry.from_points(pts + c, noisy)
    d = np.array([0.0, 1.0, 0.0])
    p, n = sweep_normal(ball, d, centred=True)
    assert np.hypot(p[0] - c[0], p[2] - c[2]) < 0.005
    np.testing.assert_allclose(n, -d)
    best = ball.points[np.argmax(ball.normals @ -d)]  # the single best normal alone
    assert np.hypot(best[0] - c[0], best[2] - c[2]) > 0.005


def _noisy_box(yaw_deg: float, noise_deg: float, seed: int = 0) -> tuple[RegionGeometry, np.ndarray]:
    """A 10 × 6 × 3 cm box on the table at (0.4, 0), turned ``yaw_deg`` about z, its surface normals carrying
    ``noise_deg`` of noise; with the outward normal of its face toward -y (turned with it)."""
    box = trimesh.creation.box([0.10, 0.06, 0.03])
    T = trimesh.transformations.rotation_matrix(np.radians(yaw_deg), [0, 0, 1])
    T[:3, 3] = [0.4, 0.0, 0.015]
    box.apply_transform(T)
    pts, fi = trimesh.sample.sample_surface(box, 6000, seed=seed)
    rng = np.random.default_rng(seed)
    n = box.face_normals[fi] + rng.normal(0.0, np.radians(noise_deg) / np.sqrt(3), (len(fi), 3))
    return RegionGeometry.from_points(np.asarray(pts), n), T[:3, :3] @ [0.0, -1.0, 0.0]


def test_a_sweep_pushes_a_noisy_box_at_the_middle_of_its_face_along_the_face_normal():
    """A box turned 14° whose normals carry 10° of noise (a reconstruction's), pushed along +y: the pushed
    point is the middle of its -y face (within 1 cm of the face centre) and the normal is the face's within
    2°, where the single best-facing noisy normal is off by more than 5° (it is biased toward -y)."""
    from services.planner.skills.sweep import sweep_normal

    g, face_n = _noisy_box(14.0, 10.0)
    d = np.array([0.0, 1.0, 0.0])
    p, n = sweep_normal(g, d)
    centre = np.array([0.4, 0.0, 0.015]) + 0.03 * face_n
    assert np.linalg.norm((p - centre)[:2]) < 0.01
    assert np.degrees(np.arccos(np.clip(n @ face_n, -1, 1))) < 2.0
    best = g.normals[np.argmax(g.normals @ -d)]
    assert np.degrees(np.arccos(np.clip(best @ face_n, -1, 1))) > 5.0


def test_a_sweep_of_a_turned_box_lines_the_tool_up_with_the_pushed_point_along_the_push(region):
    """A box turned 20°: the pre-sweep puts the tool's function centroid on the line through the pushed
    point along the sweep direction (within 2 mm across it), ``sweep_offset`` plus its reach behind the
    point, and the post-sweep moves it ``sweep_distance + sweep_offset`` along the direction."""
    from services.planner.skills.sweep import sweep

    g, _ = _noisy_box(20.0, 0.0)
    tool = region("spatula", "blade", at=(0.4, -0.25))
    d = np.array([0.0, 1.0, 0.0])
    plan = sweep(tool, g, S, d)
    p = np.array(plan.vectors["target_point"])
    pre, post = (k.M[:3, :3] @ tool.centroid + k.M[:3, 3] for k in plan.poses)
    off = (pre - p)[:2]
    assert abs(off[0]) < 0.002  # across the push (x): in line
    assert off[1] < -S.sweep_offset  # behind the point along the push
    np.testing.assert_allclose(post - pre, (S.sweep_distance + S.sweep_offset) * d, atol=1e-9)


def test_pour_turns_a_pan_past_its_wall(region):
    """A pan's pour direction (its centroid to its far rim) is nearly level: tilted only to straight down
    the pan would stand on its edge with its wall a shelf under the content. The post-pour turns its
    opening (up as it lay) at least pour_empty_tilt_deg."""
    tool = region("pan", "rim", at=(0.4, 0.3), yaw=0.3)
    grasp = region("pan", "handle", at=(0.4, 0.3), yaw=0.3)
    target = region("bowl", "rim", at=(0.6, -0.1))
    plan = key_poses("pour", grasp, tool, target, S)
    out = np.array(plan.vectors["pour_direction"])
    assert np.degrees(np.arcsin(out[2])) + S.post_pour_tilt_deg < S.pour_empty_tilt_deg - 1
    up = plan.poses[1].M[:3, :3] @ [0.0, 0.0, 1.0]
    assert abs(np.degrees(np.arccos(up[2])) - S.pour_empty_tilt_deg) < DEG
    pt = np.array(plan.vectors["pour_point"])
    a, b = (k.M[:3, :3] @ pt + k.M[:3, 3] for k in plan.poses)
    np.testing.assert_allclose(a, b, atol=MM)  # the pour point stays put while the pan turns


def test_a_side_push_turns_the_far_end_of_the_tool_forward(region):
    """A brush lying across the sweep direction pushes with a side face, where its bristles stand inside
    the ferrule: the pose turns it sweep_lead_deg about the vertical so that its bristle end leads."""
    from services.planner.skills.sweep import lead

    tool = region("brush", "bristles", at=(0.45, -0.3))
    grasp = region("brush", "handle", at=(0.45, -0.3))
    target = region("block", "block", at=(0.5, 0.0))
    d = np.array([0.0, 1.0, 0.0])
    plan = key_poses("sweep", grasp, tool, target, S, sweep_direction=d)
    R = plan.poses[0].M[:3, :3]
    lever = tool.centroid - grasp.centroid
    a = R @ lever
    a = a * [1, 1, 0] / np.linalg.norm(a * [1, 1, 0])
    assert abs(np.degrees(np.arcsin(a @ d)) - S.sweep_lead_deg) < DEG  # the bristle end is ahead
    face = np.array(plan.poses[0].constraint["tool_face_normal"])
    ns = np.array(plan.poses[0].constraint["target_normal"])
    assert abs(_angle(R @ face, -ns) - S.sweep_lead_deg) < DEG
    # The tool's nearest point is still sweep_offset from the target along its normal.
    p = np.array(plan.vectors["target_point"])
    assert abs(((tool.transformed(plan.poses[0].M).points - p) @ ns).min() - S.sweep_offset) < MM
    # A push with the tip first (the lever along the direction) is left square.
    np.testing.assert_allclose(lead(np.eye(3), np.array([0.0, 0.2, 0.0]), d, 10.0), np.eye(3))
    turned = lead(np.eye(3), np.array([0.2, 0.0, 0.0]), d, 10.0) @ [1.0, 0.0, 0.0]
    assert turned[1] > 0 and abs(np.degrees(np.arcsin(turned[1])) - 10.0) < 1e-6


def test_a_cup_held_by_its_sleeve_pours_over_the_lip_facing_the_target(region):
    """A cup's pour direction runs along its axis (the sleeve's centroid to the rim's is straight up): tilted
    30° below horizontal it would stand upside down at the pre-pour pose, and every rim point is as far from
    the grasp. The pre-pour turns its opening at most pre_pour_max_turn_deg; the pour point is the lip, the
    rim point lowest once tipped, placed over the target and on its side towards the target's centre."""
    tool = region("cup", "rim", at=(0.4, 0.3))
    grasp = region("cup", "sleeve", at=(0.4, 0.3))
    target = region("bowl", "rim", at=(0.6, -0.1))
    plan = key_poses("pour", grasp, tool, target, S)
    out = np.array(plan.vectors["pour_direction"])
    assert np.degrees(np.arcsin(out[2])) > 80  # along the cup's axis
    turns = [np.degrees(np.arccos(np.clip((k.M[:3, :3] @ [0, 0, 1])[2], -1, 1))) for k in plan.poses]
    assert abs(turns[0] - S.pre_pour_max_turn_deg) < DEG
    assert turns[1] >= S.pour_empty_tilt_deg - DEG
    pt = np.array(plan.vectors["pour_point"])
    R_post, t_post = plan.poses[1].M[:3, :3], plan.poses[1].M[:3, 3]
    world = tool.points @ R_post.T + t_post
    lip = R_post @ pt + t_post
    assert lip[2] <= world[:, 2].min() + MM  # the lowest point of the tipped rim
    rim = plan.vectors["rim"]
    c = np.array(rim["centre"][:2])
    # The rest of the tipped rim lies beyond the lip towards the target's centre: the cup leans over it.
    assert np.linalg.norm(world[:, :2].mean(0) - c) < np.linalg.norm(lip[:2] - c)
    for k in plan.poses:  # the lip stays put, over the target
        p = k.M[:3, :3] @ pt + k.M[:3, 3]
        np.testing.assert_allclose(p, lip, atol=MM)
        assert abs(np.linalg.norm(p[:2] - c) - S.pour_lateral * rim["radius"]) < MM


def test_pour_variants_try_the_reach_turn_and_a_lower_stream_over_a_small_target(region):
    """Variants 8-15 cap the post-pour turn at pour_reach_turn_deg (a cup upside down over a mug put the
    wrist on it); the pour point's height is pour_height_radii rim radii, within [pour_min_height,
    pour_height]."""
    tool = region("cup", "rim", at=(0.4, 0.3))
    grasp = region("cup", "sleeve", at=(0.4, 0.3))
    target = region("bowl", "rim", at=(0.6, -0.1))

    def post_turn(v: int) -> float:
        k = key_poses("pour", grasp, tool, target, S, variant=v).poses[1]
        return float(np.degrees(np.arccos(np.clip((k.M[:3, :3] @ [0, 0, 1])[2], -1, 1))))

    assert post_turn(0) > 175  # along the axis (about 89° up) + 90°: upside down
    assert abs(post_turn(8) - S.pour_reach_turn_deg) < DEG
    r = key_poses("pour", grasp, tool, target, S).vectors["rim"]["radius"]
    for scale, want in ((1.0, None), (0.01, S.pour_min_height), (100.0, S.pour_height)):
        small = target.points.copy()
        c = small.mean(0)
        small[:, :2] = c[:2] + (small[:, :2] - c[:2]) * scale
        t = RegionGeometry.from_points(small, target.normals)
        plan = key_poses("pour", grasp, tool, t, S)
        pt, k = np.array(plan.vectors["pour_point"]), plan.poses[0]
        h = (k.M[:3, :3] @ pt + k.M[:3, 3])[2] - float(small[:, 2].max())
        assert abs(h - (want if want is not None else S.pour_height_radii * r)) < MM


def _surface(category, at, n=4000):
    from services.common.geometry import sample_surface
    from services.simulator.objects import build_object

    m = build_object(category, 0)
    return sample_surface(m.vertices + [at[0], at[1], 0.0], m.faces, n, seed=0)[0]


def test_a_bottle_has_only_the_full_turn_and_a_cup_the_reach_turn_as_well(region):
    """A bottle's neck is half as wide as its body (neck_ratio 0.5, under pour_narrow_neck): turned
    pour_reach_turn_deg (135°) it keeps its content in the shoulder, so every variant turns it upside
    down; a cup (ratio 1.2) and a mug (0.8, its handle off the axis) keep the reach-turn variants."""
    from services.planner.skills.pour import neck_ratio, pour_direction, pour_region

    target = region("bowl", "rim", at=(0.6, -0.1))

    def post_turn(cat, fn, gp, v):
        tool, grasp = region(cat, fn, at=(0.4, 0.3)), region(cat, gp, at=(0.4, 0.3))
        pts = _surface(cat, (0.4, 0.3))
        k = key_poses("pour", grasp, tool, target, S, variant=v, tool_points=pts).poses[1]
        spout = pour_region(tool, grasp, S.pour_tip_fraction)
        ratio = neck_ratio(spout, pour_direction(spout, grasp, tool, pts), pts)
        return float(np.degrees(np.arccos(np.clip((k.M[:3, :3] @ [0, 0, 1])[2], -1, 1)))), ratio

    for v in (0, 8, 13):
        turn, ratio = post_turn("bottle", "neck", "label", v)
        assert turn > 175 and ratio < S.pour_narrow_neck - 0.1
    turn, ratio = post_turn("cup", "rim", "sleeve", 8)
    assert abs(turn - S.pour_reach_turn_deg) < DEG and ratio > S.pour_narrow_neck + 0.3
    assert post_turn("mug", "rim", "handle", 0)[1] > S.pour_narrow_neck
