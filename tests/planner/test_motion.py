import numpy as np
import pytest
import trimesh

from services.common.errors import InvalidInputError
from services.common.robot import HOME
from services.planner.check import PandaModel, check_trajectory, pose_error
from services.planner.config import MotionSettings
from services.planner.grasps import Grasp
from services.planner.motion import PairScreen, ToolClearance, grown, off_screw_path, pair_order
from services.planner.skills import RegionGeometry
from services.planner.tool_use import plan_tool_use
from services.simulator.objects import build_object
from services.simulator.scene import rot_z, translation

pytestmark = pytest.mark.slow


def _placed(cat, at, yaw=0.0, seed=0):
    m = build_object(cat, seed)
    T = translation([at[0], at[1], 0.0]) @ rot_z(yaw)
    return m, trimesh.Trimesh(m.vertices @ T[:3, :3].T + T[:3, 3], m.faces, process=False)


def _region(m, tm, part, n=3000):
    return RegionGeometry.from_faces(
        np.asarray(tm.vertices), m.faces[m.face_part == m.part_names.index(part)], n
    )


def _recheck(model, out, tool, target):
    """The independent FK + FCL check of a plan's trajectory; tool-target contact is the task from the
    pre-pose (the fifth segment) on."""
    traj = out.motion.trajectory
    return check_trajectory(
        model,
        traj,
        {"target": target},
        tool=tool,
        T_hand_tool=np.linalg.inv(out.grasp.T_world_ee),
        allow_tool_with=("target",),
        interaction_from=traj.segments[4][1],
        finger=out.motion.finger_opening,
    )


CASES = {
    "pound": (("hammer", "handle", "head", (0.45, 0.25), 0.3), ("peg", "head", (0.55, -0.1))),
    "cut": (("cleaver", "handle", "blade", (0.40, 0.25), -0.2), ("cake", "frosting", (0.55, -0.1))),
    "lift": (("stick", "stick", "stick", (0.40, 0.30), 0.3), ("mug", "handle", (0.55, -0.15))),
    "sweep": (("spatula", "handle", "blade", (0.40, 0.30), 0.2), ("block", "block", (0.55, -0.15))),
    "pour": (("mug", "handle", "rim", (0.40, 0.25), 0.0), ("bowl", "rim", (0.55, -0.15))),
}


def _pound_scene():
    """The pound case's hammer and peg (world meshes) and the hammer's ranked grasps on its handle."""
    from services.planner.grasps import AntipodalSampler

    (tc, gp, _fp, tat, tyaw), (gc, _tp, gat) = CASES["pound"]
    tm_, tool = _placed(tc, tat, tyaw)
    _, target = _placed(gc, gat)
    g = _region(tm_, tool, gp)
    return tool, target, AntipodalSampler().sample(tool, g.points, g.normals, [target], table_height=0.0)


@pytest.mark.parametrize("task", sorted(CASES))
def test_trajectory_is_collision_free_starts_at_start_and_reaches_the_key_poses(task):
    (tc, gp, fp, tat, tyaw), (gc, tp, gat) = CASES[task]
    tm_, tool = _placed(tc, tat, tyaw)
    gm_, target = _placed(gc, gat)
    out = plan_tool_use(
        task, tool, target, _region(tm_, tool, gp), _region(tm_, tool, fp), _region(gm_, target, tp)
    )
    assert out.success, out.failure
    traj = out.motion.trajectory
    np.testing.assert_allclose(traj.positions[0], HOME[:7], atol=1e-9)
    assert np.all(np.diff(traj.times) > 0)
    model = PandaModel()
    names = [n for n, _, _ in traj.segments]
    assert names[:3] == ["pre-grasp", "grasp", "retreat"] and names[3:] == [n for n, _ in out.ee_poses]
    # Each key pose is reached within 5 mm / 2°, checked with our own forward kinematics.
    for (name, T), (_, _, end) in zip(out.ee_poses, traj.segments[3:], strict=True):
        d, ang = pose_error(model, traj.positions[end - 1], T)
        assert d < 0.005 and ang < 2.0, (name, d, ang)
    d, ang = pose_error(model, traj.positions[traj.segments[1][2] - 1], out.grasp.T_world_ee)
    assert d < 0.005 and ang < 2.0
    # The grasp approach and each contact motion keep to the straight (screw) path between their ends.
    for name, a, b in [traj.segments[1], *traj.segments[4:]]:
        hand = [model.fk(q)["panda_hand"] for q in traj.positions[a - 1 : b]]
        off_m, off_deg = off_screw_path(hand[1:], hand[0], hand[-1])
        assert off_m < 0.021 and off_deg < 10.5, (name, off_m, off_deg)
    rep = _recheck(model, out, tool, target)
    assert rep.collision_free, rep.first_collision


def test_a_ball_is_pushed_no_faster_than_the_roll_speed_on_a_straight_collision_free_path():
    """A ball (r 3 cm) swept with a spatula: the post-sweep segment's hand speed stays under
    ``roll_push_speed`` (the other motions keep the planner's own, faster timing), the push still ends at
    its key pose on the straight path, and the whole trajectory passes the independent checker."""
    from services.planner.config import KeyPoseSettings

    tm_, tool = _placed("spatula", (0.40, 0.30), 0.2)
    ball = trimesh.creation.icosphere(3, radius=0.03)
    ball.apply_translation([0.55, -0.15, 0.03])
    out = plan_tool_use(
        "sweep",
        tool,
        ball,
        _region(tm_, tool, "handle"),
        _region(tm_, tool, "blade"),
        RegionGeometry.from_faces(np.asarray(ball.vertices), np.asarray(ball.faces), 3000),
    )
    assert out.success, out.failure
    traj, model = out.motion.trajectory, PandaModel()
    limit = KeyPoseSettings().roll_push_speed
    dt = float(np.median(np.diff(traj.times)))
    speeds = {}
    for name, a, b in traj.segments:
        x = np.array([model.fk(q)["panda_hand"][:3, 3] for q in traj.positions[max(a - 1, 0) : b]])
        speeds[name] = float(np.linalg.norm(np.diff(x, axis=0), axis=1).max() / dt)
    assert speeds["post-sweep"] <= limit + 1e-6
    assert speeds["pre-sweep"] > 2 * limit  # the transfer is not slowed
    a, b = next((a, b) for n, a, b in traj.segments if n == "post-sweep")
    hand = [model.fk(q)["panda_hand"] for q in traj.positions[a - 1 : b]]
    assert off_screw_path(hand[1:], hand[0], hand[-1])[0] < 0.021
    d, ang = pose_error(model, traj.positions[b - 1], out.ee_poses[-1][1])
    assert d < 0.005 and ang < 2.0
    rep = _recheck(model, out, tool, ball)
    assert rep.collision_free, rep.first_collision


def test_out_of_reach_target_fails_fast_with_a_reason():
    tm_, tool = _placed("hammer", (0.45, 0.25), 0.3)
    gm_, target = _placed("peg", (1.6, 0.0))  # far beyond the Panda's reach
    out = plan_tool_use(
        "pound",
        tool,
        target,
        _region(tm_, tool, "handle"),
        _region(tm_, tool, "head"),
        _region(gm_, target, "head"),
    )
    assert not out.success and "reach" in out.failure
    assert out.timings["motion"] < 5.0


def test_grasp_region_wider_than_the_gripper_is_refused():
    big = trimesh.creation.box((0.3, 0.3, 0.2), transform=translation([0.5, 0.0, 0.1]))
    p, fi = trimesh.sample.sample_surface(big, 500, seed=0)
    region = RegionGeometry.from_points(p, big.face_normals[fi])
    _, target = _placed("peg", (0.55, -0.2))
    with pytest.raises(InvalidInputError, match="max opening"):
        plan_tool_use("pound", big, target, region, region, region)


def test_the_same_request_plans_the_same_trajectory():
    (tc, gp, fp, tat, tyaw), (gc, tp, gat) = CASES["pound"]
    tm_, tool = _placed(tc, tat, tyaw)
    gm_, target = _placed(gc, gat)
    regions = (_region(tm_, tool, gp), _region(tm_, tool, fp), _region(gm_, target, tp))
    a = plan_tool_use("pound", tool, target, *regions)
    b = plan_tool_use("pound", tool, target, *regions)
    assert a.success and b.success
    np.testing.assert_array_equal(a.motion.trajectory.positions, b.motion.trajectory.positions)


def test_the_screw_path_distance_is_measured_against_the_straight_move():
    """Analytic cases: poses on a straight move are on it; one 2 cm aside is 2 cm off; a turn about the
    hand's own axis is matched by the path's orientation at that point."""
    from scipy.spatial.transform import Rotation

    T0, T1 = np.eye(4), np.eye(4)
    T1[:3, 3] = [0.2, 0.0, 0.0]
    on = [np.eye(4) for _ in range(5)]
    for k, P in enumerate(on):
        P[0, 3] = 0.05 * k
    assert off_screw_path(on, T0, T1) == pytest.approx((0.0, 0.0), abs=1e-9)
    aside = np.eye(4)
    aside[:3, 3] = [0.1, 0.02, 0.0]
    assert off_screw_path([aside], T0, T1)[0] == pytest.approx(0.02, abs=1e-6)
    T2 = np.eye(4)
    T2[:3, :3] = Rotation.from_euler("z", 90, degrees=True).as_matrix()
    half = np.eye(4)
    half[:3, :3] = Rotation.from_euler("z", 45, degrees=True).as_matrix()
    assert off_screw_path([half], T0, T2) == pytest.approx((0.0, 0.0), abs=1e-6)
    wrong = np.eye(4)
    wrong[:3, :3] = Rotation.from_euler("x", 30, degrees=True).as_matrix()
    assert off_screw_path([wrong], T0, T2)[1] == pytest.approx(30.0, abs=0.5)


def test_the_pair_order_covers_the_grid_once_with_the_diagonal_first():
    order = pair_order(5, 12, 8)
    assert order[:8] == [(k % 5, k) for k in range(8)]
    assert len(order) == len(set(order)) == 5 * 12
    assert set(order) == {(g, v) for g in range(5) for v in range(12)}
    # After the diagonal: variant by variant, each with every grasp in rank order.
    assert order[8:13] == [(1, 0), (2, 0), (3, 0), (4, 0), (0, 1)]


def test_the_pair_screen_rejects_a_tool_in_the_table_and_an_unreachable_pose_and_skips_repeats():
    down = np.diag([1.0, -1.0, -1.0, 1.0])  # panda_hand pointing down
    down[:3, 3] = [0.5, 0.0, 0.2]
    grasp = Grasp(down, 0.02, np.zeros((2, 3)), 1.0)
    tool_pts = np.array(
        [[0.5, 0.0, 0.0], [0.6, 0.0, 0.02]]
    )  # the tool on the table, its handle under the hand
    moves = {
        0: [("pre-pound", translation([0.0, 0.0, -0.05]))],  # 5 cm into the table
        1: [("pre-pound", translation([0.0, 0.1, 0.1]))],
        2: [("pre-pound", translation([0.0, 0.1, 0.1]))],  # the same poses as variant 1
        3: [("pre-pound", translation([1.5, 0.0, 0.1]))],  # 2 m from the shoulder
    }
    screen = PairScreen(lambda v: moves[v], tool_pts, ik=None)
    assert [screen.motions(v) is None for v in range(4)] == [False, False, True, False]
    step, why = screen(grasp, 0)
    assert step == "pre-pound" and "50 mm inside the table" in why
    assert screen(grasp, 1) is None
    step, why = screen(grasp, 3)
    assert step == "pre-pound" and "beyond the Panda's reach" in why


def test_the_pair_screen_rejects_a_carried_tool_that_would_hit_the_scene():
    """A 10 cm bar carried 20 cm up: clear; carried into a box beside it: rejected at that key pose; into
    the target at the pre-pose (no contact allowed yet) but not at the interaction pose; near observed
    points that have no mesh."""
    down = np.diag([1.0, -1.0, -1.0, 1.0])
    down[:3, 3] = [0.5, 0.0, 0.2]
    grasp = Grasp(down, 0.02, np.zeros((2, 3)), 1.0)
    bar = trimesh.creation.box((0.1, 0.02, 0.02))
    bar.apply_translation([0.5, 0.0, 0.01])
    box = trimesh.creation.box((0.1, 0.1, 0.1))
    box.apply_translation([0.5, 0.3, 0.25])  # 30 cm to the left, 20–30 cm up
    target = trimesh.creation.box((0.05, 0.05, 0.05))
    target.apply_translation([0.5, -0.3, 0.125])
    cloud = np.array([[0.75, 0.0, 0.21], [0.9, 0.0, 0.21]])  # in the bar moved 25 cm on; 10 cm beyond
    up, left = translation([0.0, 0.0, 0.2]), translation([0.0, 0.3, 0.22])
    at_target = translation([0.0, -0.3, 0.11])
    moves = {
        0: [("pre-pound", up), ("pound", up)],
        1: [("pre-pound", up), ("pound", left)],
        2: [("pre-pound", at_target), ("pound", up)],
        3: [("pre-pound", up), ("pound", at_target)],
        4: [("pre-pound", translation([0.25, 0.0, 0.2]))],  # the bar's far end at the point
    }
    clear = ToolClearance(bar, target, [box], cloud)
    screen = PairScreen(lambda v: moves[v], np.asarray(bar.vertices), ik=None, clearance=clear)
    assert all(screen.motions(v) is not None for v in moves)
    assert screen(grasp, 0) is None
    assert screen(grasp, 1) == ("pound", "the carried tool would hit obstacle0")
    assert screen(grasp, 2) == ("pre-pound", "the carried tool would hit the target before the interaction")
    assert screen(grasp, 3) is None  # the interaction touches the target by definition
    step, why = screen(grasp, 4)
    assert step == "pre-pound" and "of the point cloud" in why
    # Without a clearance the same pairs pass: the screen is what rejects them.
    bare = PairScreen(lambda v: moves[v], np.asarray(bar.vertices), ik=None)
    assert all(bare.motions(v) is not None and bare(grasp, v) is None for v in (1, 2, 4))
    # A point 4 mm from the bar's end is in its way, one 6 mm from it is not (margin 5 mm).
    near = ToolClearance(bar, None, [], np.array([[0.804, 0.0, 0.21]]))
    assert near(translation([0.25, 0.0, 0.2]), True) is not None
    assert (
        ToolClearance(bar, None, [], np.array([[0.806, 0.0, 0.21]]))(translation([0.25, 0.0, 0.2]), True)
        is None
    )


def test_grown_moves_the_surface_out_by_the_margin():
    ball = trimesh.creation.icosphere(subdivisions=3, radius=0.05)
    big = grown(ball, 0.004)
    np.testing.assert_allclose(np.linalg.norm(big.vertices, axis=1), 0.054, atol=5e-5)  # faces: 4 mm out
    np.testing.assert_array_equal(big.faces, ball.faces)
    box = trimesh.creation.box((0.1, 0.2, 0.3))
    np.testing.assert_allclose(grown(box, 0.004).bounds, box.bounds + [[-0.004] * 3, [0.004] * 3], atol=1e-9)


def test_the_tool_margin_holds_on_the_way_to_the_pre_pose():
    """The pre-pose holds the hammer 6 mm over a box: carried with a 4 mm margin, the path keeps 4 mm from
    the box; with a 1 cm margin the pre-pose is planned to with the second rung, a quarter of it (2.5 mm),
    and the path keeps that; with 3 cm (second rung 7.5 mm) with the tool as it is (no plan otherwise)."""
    from services.planner.motion import PandaPlanner

    tool, target, grasps = _pound_scene()
    up = translation([0.0, -0.25, 0.2])  # 25 cm to the right, 20 cm up
    (x0, y0, z0), (x1, y1, _) = tool.bounds
    box = trimesh.creation.box((x1 - x0, y1 - y0, 0.05))
    box.apply_translation([(x0 + x1) / 2, (y0 + y1) / 2 - 0.25, z0 + 0.2 - 0.006 - 0.025])
    moves = [("pre-pound", up), ("pound", translation([0.0, -0.25, 0.22]))]
    out = {}
    for m in (0.004, 0.01, 0.03):
        cfg = MotionSettings(tool_margin=m, variants=1, max_attempts=3, timeout=20.0)
        out[m] = PandaPlanner(cfg).plan(HOME, tool, target, grasps, lambda v: moves, [box])
    assert all(res.success for res in out.values())
    model = PandaModel()
    cm = trimesh.collision.CollisionManager()
    cm.add_object("box", box)
    for m, res in out.items():
        name, a, b = res.trajectory.segments[3]
        assert name == "pre-pound"
        T_hand_tool = np.linalg.inv(res.grasp.T_world_ee)
        gaps = [
            cm.min_distance_single(tool, transform=model.fk(q)["panda_hand"] @ T_hand_tool)
            for q in res.trajectory.positions[a:b]
        ]
        assert gaps[-1] == pytest.approx(0.006, abs=0.001)  # the pre-pose, 6 mm over the box
        if m < 0.03:  # never nearer on the way than the margin the pre-pose allows
            assert min(gaps) >= {0.004: 0.004, 0.01: 0.0025}[m] - 0.0005


def test_a_path_the_re_check_rejects_is_planned_again_for_the_same_pair():
    """The validator rejects the first path: the same (grasp, variant) pair is planned again with another
    seed and that path returned; with no replans allowed the pair fails with the re-check's reason."""
    from services.planner.motion import PandaPlanner

    tool, target, grasps = _pound_scene()
    moves = [("pre-pound", translation([0.0, -0.25, 0.2])), ("pound", translation([0.0, -0.25, 0.18]))]
    seen: list[np.ndarray] = []

    def reject_first(traj, grasp):
        seen.append(traj.positions.copy())
        return "rejected by the test" if len(seen) == 1 else None

    cfg = MotionSettings(variants=1, max_attempts=1, timeout=30.0)
    res = PandaPlanner(cfg).plan(HOME, tool, target, grasps, lambda v: moves, validator=reject_first)
    assert res.success and len(seen) == 2 and not res.failures
    np.testing.assert_array_equal(res.trajectory.positions, seen[1])
    assert seen[0].shape != seen[1].shape or not np.array_equal(
        seen[0], seen[1]
    )  # another seed, another path

    seen.clear()
    cfg = MotionSettings(variants=1, max_attempts=1, timeout=30.0, recheck_replans=0)
    res = PandaPlanner(cfg).plan(HOME, tool, target, grasps, lambda v: moves, validator=reject_first)
    assert not res.success and len(seen) == 1
    assert res.failures[0]["step"] == "re-check" and res.failures[0]["reason"] == "rejected by the test"


def test_the_arm_keeps_the_approach_margin_from_the_tool_on_the_way_to_the_pre_grasp():
    """A 70 cm pole grasped from its far side: the arm reaches round it. Planned with no margin the path
    passes 6 mm from the pole; with ``approach_margin`` no robot link comes nearer than the margin (less
    2 mm between waypoints) on the way to the pre-grasp, on every seed that plans (the reconstruction's
    unseen back may be that far inside the real tool)."""
    from services.planner.grasps import AntipodalSampler
    from services.planner.motion import PandaPlanner

    pole = trimesh.creation.box((0.03, 0.03, 0.70))
    pole.apply_translation([0.55, 0.0, 0.35])
    pole = trimesh.Trimesh(*trimesh.remesh.subdivide_to_size(pole.vertices, pole.faces, 0.01))
    target = trimesh.creation.box((0.1, 0.1, 0.05))
    target.apply_translation([0.45, -0.35, 0.025])
    band = (pole.triangles_center[:, 2] > 0.2) & (pole.triangles_center[:, 2] < 0.3)
    g = RegionGeometry.from_faces(np.asarray(pole.vertices), pole.faces[band], 2000)
    grasps = AntipodalSampler().sample(pole, g.points, g.normals, [target], table_height=0.0)
    far = [x for x in grasps if x.T_world_ee[0, 2] < -0.5]  # approaching towards the robot
    assert far
    moves = [("pre-pour", translation([0.0, -0.2, 0.05])), ("pour", translation([0.0, -0.22, 0.05]))]
    model = PandaModel()
    cm = trimesh.collision.CollisionManager()
    cm.add_object("tool", pole)
    robot = model.robot_manager()

    def nearest(margin: float, seed: int) -> float | None:
        cfg = MotionSettings(approach_margin=margin, variants=1, max_attempts=5, timeout=30.0, seed=seed)
        res = PandaPlanner(cfg).plan(HOME, pole, target, far, lambda v: moves)
        if not res.success:
            return None
        name, a, b = res.trajectory.segments[0]
        assert name == "pre-grasp"
        gaps = []
        for q in res.trajectory.positions[a:b]:
            poses = model.fk(q, res.finger_opening)
            for link, (_, off) in model.meshes.items():
                robot.set_transform(link, poses[link] @ off)
            gaps.append(robot.min_distance_other(cm))
        return min(gaps)

    exact = nearest(0.0, 0)
    assert exact is not None and exact < 0.01
    kept = [d for d in (nearest(0.015, seed) for seed in range(3)) if d is not None]
    assert kept and min(kept) >= 0.013


def test_an_approach_margin_the_pre_grasp_cannot_keep_is_dropped():
    """30 cm: the hand at the pre-grasp is 8 cm from the hammer; planned with the hammer as it is."""
    from services.planner.motion import PandaPlanner

    tool, target, grasps = _pound_scene()
    moves = [("pre-pound", translation([0.0, -0.1, 0.2])), ("pound", translation([0.0, -0.1, 0.18]))]
    cfg = MotionSettings(approach_margin=0.3, variants=1, max_attempts=3, timeout=20.0)
    assert PandaPlanner(cfg).plan(HOME, tool, target, grasps, lambda v: moves).success


def test_the_hand_clearance_measures_the_gap_between_the_fingertips_and_the_target():
    """A box 1 cm beyond the open fingertips (the hand pointing down +z of its frame, world = hand frame):
    about 1 cm by the gripper's fill points against the box's surface samples; a clearance under the gap
    passes (None)."""
    from services.planner.grasps import GripperModel
    from services.planner.motion import HandClearance

    g = GripperModel()
    tip = max(
        float((g.fill_points(m) @ T[:3, :3].T + T[:3, 3])[:, 2].max()) for m, T in g.parts(np.eye(4), 0.03)
    )
    box = trimesh.creation.box((0.2, 0.2, 0.05))
    box.apply_translation([0.0, 0.0, tip + 0.01 + 0.025])
    near = HandClearance(box, n=20000)
    d = near(np.eye(4), 0.03, 0.015)
    assert d is not None and 0.007 < d < 0.0105
    assert near(np.eye(4), 0.03, 0.006) is None
    assert near(translation([0.0, 0.0, 0.009]), 0.03, 0.015) < 0.003  # 1 mm left


def test_a_pen_lifting_a_mug_on_its_barrel_is_held_clear_of_the_mug():
    """The pen's barrel is its grasp and its function part: either end may go in. The plan's hand and
    fingers (closed on the barrel) keep ``lift_hand_clearance`` from the mug at the post-insert pose,
    where a grasp near the inserted end would put a finger on the handle (5-7 mm from it without)."""
    from services.planner.config import KeyPoseSettings
    from services.planner.motion import HandClearance

    pm, pen = _placed("pen", (0.42, 0.25), 0.4)
    mm, mug = _placed("mug", (0.55, -0.12), 0.5)
    barrel = _region(pm, pen, "barrel")
    out = plan_tool_use("lift", pen, mug, barrel, barrel, _region(mm, mug, "handle"))
    assert out.success, out.failure
    post = dict(out.ee_poses)["post-insert"]
    c = KeyPoseSettings().lift_hand_clearance
    assert c >= 0.01 and HandClearance(mug)(post, out.grasp.width / 2, c) is None  # fingers closed on it
    assert _recheck(PandaModel(), out, pen, mug).collision_free


def test_a_pen_lifting_a_pot_by_its_side_handle_is_held_near_its_far_end():
    """A pot's side handle hugs its wall: with the pen's end 4 cm past the handle, a grasp on the middle
    half of the barrel puts a finger on the pot (every such pair fails the hand clearance), so those
    grasps are ranked last and the plan holds the pen nearer the end that stays out."""
    from services.planner.config import KeyPoseSettings
    from services.planner.motion import HandClearance
    from services.planner.skills.lift import near_inserted_end

    pm, pen = _placed("pen", (0.32, 0.14), 0.785)
    tm, pot = _placed("pot", (0.47, 0.31))
    barrel = _region(pm, pen, "barrel")
    out = plan_tool_use("lift", pen, pot, barrel, barrel, _region(tm, pot, "handle"))
    assert out.success, out.failure
    k = KeyPoseSettings()
    assert not near_inserted_end(
        out.grasp.tcp, barrel, k.insert_distance - k.insert_offset + k.lift_hand_reach
    )
    post = dict(out.ee_poses)["post-insert"]
    assert HandClearance(pot)(post, out.grasp.width / 2, KeyPoseSettings().lift_hand_clearance) is None
    assert _recheck(PandaModel(), out, pen, pot).collision_free


def test_only_a_tool_held_by_the_part_that_goes_in_is_held_off_its_middle():
    """The lift demotion ranks a pen's barrel grasps last where they would be under lift_hand_reach before
    the socket whichever end goes in (its middle); a chopstick, twice as long, has none, and a hook held by
    its shaft and a cut have no demotion."""
    from services.planner.config import KeyPoseSettings
    from services.planner.grasps import Grasp
    from services.planner.tool_use import grasp_demotion

    k = KeyPoseSettings()
    pm, pen = _placed("pen", (0.4, 0.1))
    barrel = _region(pm, pen, "barrel")
    demote = grasp_demotion("lift", barrel, k, barrel)
    obb = barrel.obb
    half = obb.extents[0] / 2
    along = obb.rotation[:, 0]
    edge = k.insert_distance - k.insert_offset + k.lift_hand_reach - half  # |along| under this: demoted
    assert 0.02 < edge < half

    def at(p):
        T = np.eye(4)
        T[:3, 3] = p - [0.0, 0.0, 0.105]
        return Grasp(T, 0.01, np.stack([p, p]), 1.0)

    assert demote(at(obb.center)) and demote(at(obb.center + (edge - 0.002) * along))
    assert not demote(at(obb.center + (edge + 0.002) * along)) and not demote(
        at(obb.center - 0.9 * half * along)
    )
    cm, chop = _placed("chopstick", (0.4, 0.1))
    stick = _region(cm, chop, "chopstick")
    assert not grasp_demotion("lift", stick, k, stick)(at(stick.obb.center))
    hm, hook = _placed("hook", (0.4, 0.1))
    assert grasp_demotion("lift", _region(hm, hook, "tip"), k, _region(hm, hook, "shaft")) is None
    assert grasp_demotion("cut", barrel, k, barrel) is None
