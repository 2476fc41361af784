"""SAPIEN physics on the CPU: convex pieces, bodies, the Panda, and every task check on hand-built
episodes that must succeed and must fail (the tool moved kinematically along a scripted path, no planner),
plus a planned pound executed as returned."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("sapien")

from services.common.robot import HOME
from services.common.vocab import PLANNED_TASKS
from services.simulator.objects import CATEGORIES, build_object, get_category
from services.simulator.physics.collision import convex_pieces
from services.simulator.physics.tasks import TaskContext, TaskThresholds, get_task_check, tasks
from services.simulator.physics.world import PhysicsWorld, to_pose


def _at(x: float, y: float, z: float = 0.0, rot: np.ndarray | None = None) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = [x, y, z]
    if rot is not None:
        T[:3, :3] = rot
    return T


def _rx(deg: float) -> np.ndarray:
    a = np.radians(deg)
    return np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])


def _body(world, name, seed=0, T=None):
    c = get_category(name)
    return world.add_body(name, build_object(name, seed), _at(0.5, 0) if T is None else T, c.density)


def _script(world, check, tool, poses: list[np.ndarray], segment: str, steps_each: int = 10) -> None:
    """Move ``tool`` through ``poses`` (each held ``steps_each`` steps) roughly as the arm does in the
    attached mode: a 6-DoF drive of arm-like stiffness and force limit from a kinematic anchor (that collides
    with nothing) to the tool — an infinitely strong drive would push through any contact."""
    sp = world.sapien
    comp = sp.physx.PhysxRigidDynamicComponent()
    shape = sp.physx.PhysxCollisionShapeSphere(0.001, sp.physx.PhysxMaterial(0.5, 0.5, 0.0))
    shape.set_collision_groups([0, 0, 0, 0])
    comp.attach(shape)
    comp.set_kinematic(True)
    anchor = sp.Entity()
    anchor.set_name("anchor")
    anchor.add_component(comp)
    anchor.set_pose(to_pose(tool.pose))
    world.scene.add_entity(anchor)
    drive = world.scene.create_drive(anchor, sp.Pose(), tool.entity, sp.Pose())
    for axis in ("x", "y", "z"):
        getattr(drive, f"set_drive_property_{axis}")(5e3, 2e2, 200.0)
    drive.set_drive_property_twist(5e3, 2e2, 200.0)
    drive.set_drive_property_swing(5e3, 2e2, 200.0)
    for T in poses:
        for _ in range(steps_each):
            comp.set_kinematic_target(to_pose(T))
            world.step()
            check.on_step(world, segment)


def _part_x(mesh, part: str) -> tuple[float, float]:
    """(min, max) object-frame x of a part's vertices."""
    v = mesh.vertices[np.unique(mesh.faces[mesh.face_part == mesh.part_names.index(part)])]
    return float(v[:, 0].min()), float(v[:, 0].max())


def _line(T0: np.ndarray, T1: np.ndarray, n: int) -> list[np.ndarray]:
    out = []
    for u in np.linspace(0, 1, n):
        T = T0.copy()
        T[:3, 3] = (1 - u) * T0[:3, 3] + u * T1[:3, 3]
        out.append(T)
    return out


def test_every_category_gets_convex_pieces_and_vessels_stay_hollow():
    for name in CATEGORIES:
        assert convex_pieces(build_object(name, 0)), name
    block = convex_pieces(build_object("block", 0))
    assert len(block) == 1
    mug = build_object("mug", 0)
    pieces = convex_pieces(mug)
    assert len(pieces) > 8
    centre = np.array(
        [*((mug.vertices[:, :2].min(0) + mug.vertices[:, :2].max(0)) / 2), 0.6 * mug.extents[2]]
    )
    # The handle shifts the bbox centre; take the belly's axis: the mean of the rim part's vertices.
    rim = mug.vertices[np.unique(mug.faces[mug.face_part == mug.part_names.index("rim")])]
    centre[:2] = rim[:, :2].mean(axis=0)
    import trimesh

    inside = [trimesh.convex.convex_hull(p.vertices).contains([centre])[0] for p in pieces]
    assert not any(inside), "a collision piece fills the mug's cavity"


def test_a_box_weighs_density_times_volume_and_rests_on_the_table():
    w = PhysicsWorld()
    b = _body(w, "block", T=_at(0.5, 0.0, 0.02))
    m = build_object("block", 0)
    assert b.mass == pytest.approx(get_category("block").density * float(np.prod(m.extents)), rel=0.02)
    w.settle(1.0)
    assert b.world_points()[:, 2].min() == pytest.approx(0.0, abs=2e-3)


@pytest.mark.parametrize("name", ["chopstick", "ladle", "mallet", "whisk", "screwdriver", "pen"])
def test_an_object_laid_on_the_table_stays_where_the_scene_put_it(name):
    """The object frame's rest pose is a stable one (``shapes.rest_rotation``): laid alone on the table and
    left 0.5 s, no vertex moves 1 mm. Laid as built (a polygonal section on an edge, a heavy head or a
    taper), physics tipped or rolled these by 4–43 mm before anything touched them."""
    for seed in (0, 1):
        w = PhysicsWorld()
        b = _body(w, name, seed, T=np.eye(4))
        v0 = b.world_points()
        w.settle(0.5)
        moved = float(np.linalg.norm(b.world_points() - v0, axis=1).max())
        assert moved < 1e-3, (name, seed, moved)


def test_a_bodys_centre_is_its_centre_of_mass_however_it_has_turned():
    """A ball's frame origin is its lowest point as built: turned 90° about x, the origin is beside the
    centre, and ``centre`` (what the sweep check measures) is still the sphere's centre."""
    w = PhysicsWorld()
    m = build_object("ball", 0)
    T = _at(0.5, 0.1, 0.0, _rx(90.0))
    b = w.add_body("ball", m, T, get_category("ball").density)
    r = float(m.extents[2]) / 2
    want = T[:3, :3] @ [0.0, 0.0, r] + T[:3, 3]
    assert np.linalg.norm(b.pose[:3, 3] - want) == pytest.approx(r, rel=0.02)
    assert np.allclose(b.centre, want, atol=1e-3)


def test_the_panda_holds_home_under_gravity_compensation():
    w = PhysicsWorld()
    p = w.add_panda(HOME)
    w.settle(1.0)
    q = p.robot.get_qpos()
    assert np.abs(q[:7] - HOME[:7]).max() < 1e-3


def test_the_panda_reaches_a_target_it_was_driven_to():
    # Moved there (not placed): PhysX's default joint friction used to hold the arm mrad off its target.
    from services.common.robot import Kinematics

    w = PhysicsWorld()
    p = w.add_panda(HOME)
    w.settle(0.2)
    goal = HOME[:7] + np.array([0.3, 0.25, -0.2, -0.3, 0.2, 0.2, 0.3])
    steps = 400
    for k in range(steps):
        p.command(
            HOME[:7] + (k + 1) / steps * (goal - HOME[:7]),
            (goal - HOME[:7]) / (steps * w.settings.timestep),
            0.04,
        )
        w.step()
    for _ in range(250):  # 0.5 s holding still
        p.command(goal, np.zeros(7), 0.04)
        w.step()
    q = np.array([p.qpos()[f"panda_joint{i}"] for i in range(1, 8)])
    assert np.abs(q - goal).max() < 2e-4  # rad
    hand = Kinematics().fk(goal)["panda_hand"][:3, 3]
    assert np.linalg.norm(p.link_pose("panda_hand")[:3, 3] - hand) < 2e-4  # m


def test_the_task_checks_are_the_planned_tasks():
    assert sorted(tasks()) == sorted(PLANNED_TASKS)


def _ctx(tool, target, fn: str, grasp: str, tpart: str) -> TaskContext:
    return TaskContext(
        tool,
        target,
        tool.mesh.part_names.index(fn),
        tool.mesh.part_names.index(grasp),
        target.mesh.part_names.index(tpart),
    )


def _pound_world(strike_x: float):
    w = PhysicsWorld()
    peg = _body(w, "peg", T=_at(0.5, 0.0))
    top = peg.world_points()[:, 2].max()
    block = _body(w, "block", T=_at(strike_x, 0.0, top + 0.06))
    check = get_task_check("pound")
    check.setup(w, _ctx(block, peg, "block", "block", "head"))
    T0 = block.pose
    T1 = T0.copy()
    T1[2, 3] = top - 0.012  # the block's bottom (its frame's origin) 12 mm past touching the head
    return w, check, block, _line(T0, T1, 40) + [T1] * 30


def test_pound_drives_the_peg_when_struck_and_not_when_missed():
    w, check, block, path = _pound_world(0.5)
    _script(w, check, block, path, "post-pound", steps_each=2)
    r = check.evaluate(w, None)
    assert r.success and r.measures["depth_m"] >= 0.005, r
    w, check, block, path = _pound_world(0.62)  # 12 cm beside the peg
    _script(w, check, block, path, "post-pound", steps_each=2)
    r = check.evaluate(w, None)
    assert not r.success and not r.flags["function_part_on_head"] and r.measures["depth_m"] == 0.0


def _cut_world(y: float, handle_first: bool = False):
    w = PhysicsWorld()
    cake = _body(w, "cake", T=_at(0.5, 0.0))
    top = cake.world_points()[:, 2].max()
    rot = _rx(90)  # the knife's blade (thin along z in its frame) stands vertical, its edge down
    lo_cake = float(cake.world_points()[:, 0].min())
    h_lo, h_hi = _part_x(build_object("knife", 0), "handle")
    # The handle ends 5 mm before the cake's near edge (x) and the blade reaches over it; or the other way.
    x = lo_cake - 0.005 - h_hi if not handle_first else 0.5 - (h_lo + h_hi) / 2
    knife = _body(w, "knife", T=_at(x, y, top + 0.05, rot))
    check = get_task_check("cut")
    check.setup(w, _ctx(knife, cake, "blade", "handle", "frosting"))
    T0 = knife.pose
    T1 = T0.copy()
    T1[2, 3] = top - 0.02  # the centre line 2 cm below the top: the blade's lower edge ~3.5 cm in
    return w, check, knife, _line(T0, T1, 30)


def test_cut_passes_through_with_the_blade_and_fails_beside_or_with_the_handle():
    w, check, knife, path = _cut_world(0.0)
    _script(w, check, knife, path, "post-cut")
    r = check.evaluate(w, None)
    assert r.success, r
    assert w.bodies["cake"].pose[:3, 3] == pytest.approx([0.5, 0.0, 0.0], abs=1e-3)  # no collision: untouched
    w, check, knife, path = _cut_world(0.3)  # 30 cm beside the cake
    _script(w, check, knife, path, "post-cut")
    assert not check.evaluate(w, None).flags["deep_enough"]
    w, check, knife, path = _cut_world(0.0, handle_first=True)  # the handle over the cake
    _script(w, check, knife, path, "post-cut")
    assert not check.evaluate(w, None).flags["handle_stayed_out"]


def test_cut_measures_the_blade_along_its_axis_as_it_enters_not_as_it_lay():
    """A plan may turn the tool about the vertical between picking it up and cutting: the knife first lies
    turned 90° (its long axis along y), then cuts as in the passing case (long axis along x). Measured along
    the axis it lay in, the entered blade would span only its thickness."""
    w, check, knife, path = _cut_world(0.0)
    rz = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    rest = path[0].copy()
    rest[:3, :3] = rz @ rest[:3, :3]
    rest[:3, 3] += [0.0, 0.35, 0.0]  # beside the cake, far from it
    _script(w, check, knife, [rest] * 5 + [path[0]] * 30 + path, "post-cut")
    assert abs(check.axis[0]) > 0.95  # along x, as it entered
    r = check.evaluate(w, None)
    assert r.success and r.measures["width_fraction"] >= 0.5, r


def test_cut_holds_the_handle_to_the_target_body_not_its_bounding_box():
    """A round cake's bounding box has empty corners: a knife lowered there, its handle's end 5 mm outside
    the cake's side and 4 cm below its top, touched nothing with its handle (a box test said it entered);
    its blade, further out, never came near."""
    w = PhysicsWorld()
    cake = _body(w, "cake", T=_at(0.5, 0.0))
    top = cake.world_points()[:, 2].max()
    radius = float(np.linalg.norm(cake.world_points()[:, :2] - [0.5, 0.0], axis=1).max())
    h_lo, _ = _part_x(build_object("knife", 0), "handle")
    c, s = np.cos(np.radians(45)), np.sin(np.radians(45))
    rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    d = radius + 0.005 - h_lo  # the handle's end 5 mm outside the side, the blade pointing away (+x, +y)
    knife = _body(w, "knife", T=_at(0.5 + d * c, d * s, top + 0.05, rz @ _rx(90)))
    check = get_task_check("cut")
    check.setup(w, _ctx(knife, cake, "blade", "handle", "frosting"))
    T0 = knife.pose
    T1 = T0.copy()
    T1[2, 3] = top - 0.03
    _script(w, check, knife, _line(T0, T1, 30), "post-cut")
    assert check._in_target(check.grasp_local)[
        1
    ].any()  # the premise: the handle is inside the box, below the top
    r = check.evaluate(w, None)
    assert r.flags["handle_stayed_out"] and not r.flags["deep_enough"] and r.measures["depth_m"] == 0.0
    # and the volume itself: inside the cylinder near its side, outside at the box's corner and above it
    inside = check.volume.contains(
        np.array([[0.9 * radius, 0, 0.05], [0.75 * radius, 0.75 * radius, 0.05], [0, 0, top + 0.01]])
    )
    assert inside.tolist() == [True, False, False]


def test_a_solid_volume_is_its_closed_parts_and_a_flat_sheet_has_no_inside():
    import trimesh

    from services.simulator.physics.tasks.cut import SolidVolume

    box = trimesh.creation.box((0.1, 0.1, 0.1))  # closed, centred at the origin
    sheet = trimesh.Trimesh(
        [[0, 0, 0.2], [0.1, 0, 0.2], [0, 0.1, 0.2], [0.1, 0.1, 0.2]], [[0, 1, 2], [1, 3, 2]]
    )
    m = trimesh.util.concatenate([box, sheet])
    vol = SolidVolume(m.vertices, m.faces)
    pts = np.array([[0.0, 0.0, 0.0], [0.049, 0.049, -0.049], [0.06, 0.0, 0.0], [0.05, 0.05, 0.2]])
    assert vol.contains(pts).tolist() == [True, True, False, False]
    assert vol.contains(np.zeros((0, 3))).shape == (0,)


def _sweep_world(direction):
    w = PhysicsWorld()
    block = _body(w, "block", T=_at(0.5, 0.0))
    b_lo, b_hi = _part_x(build_object("spatula", 0), "blade")
    x = 0.5 - (b_lo + b_hi) / 2  # the blade, standing vertical and facing +y, behind the block
    spatula = _body(w, "spatula", T=_at(x, -0.05, 0.004, _rx(90)))
    check = get_task_check("sweep")
    ctx = _ctx(spatula, block, "blade", "handle", "block")
    check.setup(w, ctx)
    T0 = spatula.pose
    T1 = T0.copy()
    T1[:3, 3] += 0.165 * np.asarray(direction)  # the block is 1.5 cm ahead of the blade: pushed ~15 cm
    return w, check, spatula, _line(T0, T1, 80)


def test_sweep_succeeds_pushing_along_the_direction_and_fails_pushing_elsewhere():
    w, check, tool, path = _sweep_world([0.0, 1.0, 0.0])
    _script(w, check, tool, path, "post-sweep", steps_each=5)
    w.settle(0.5)
    r = check.evaluate(w, None)
    assert r.success, r
    w, check, tool, path = _sweep_world([1.0, 0.0, 0.0])  # slides past along x: the block stays
    _script(w, check, tool, path, "post-sweep", steps_each=5)
    r = check.evaluate(w, None)
    assert not r.success and not r.flags["moved_along"]


def test_a_contact_within_the_offset_but_apart_is_no_touch():
    """Two blocks 8 mm apart on the table: PhysX lists their shapes as a contact pair (within its contact
    offset) with zero force and 8 mm separation, which is no touch; pushed together they touch."""
    w = PhysicsWorld()
    a = _body(w, "block", T=_at(0.5, 0.0))
    lo, hi = _part_x(build_object("block", 0), "block")
    c = get_category("block")
    b = w.add_body("block2", build_object("block", 0), _at(0.5 + (hi - lo) + 0.008, 0.0), c.density)
    w.settle(0.1)
    tol = TaskThresholds().touch_max_separation
    cs = w.contacts(a, b)
    assert cs, "PhysX reports the pair within its contact offset"
    assert all(c.force == 0.0 and 0.006 < c.separation < 0.010 for c in cs)
    assert not any(c.touches(tol) for c in cs)
    touched = False
    for _ in range(100):  # b slides into a
        b.component.set_linear_velocity([-0.2, 0.0, 0.0])
        w.step()
        touched = touched or any(c.touches(tol) for c in w.contacts(a, b))
    assert touched


def _lift_world(under: bool):
    w = PhysicsWorld()
    basket = _body(w, "basket", T=_at(0.5, 0.0))
    pts = basket.world_points(basket.mesh.part_names.index("handle"))
    top = pts[pts[:, 2] > pts[:, 2].max() - 0.01].mean(axis=0)  # the handle's apex
    # A screwdriver's shaft through the handle's loop right under its apex (its long axis across the loop's
    # plane), or 15 cm beside it.
    ext = pts.max(axis=0) - pts.min(axis=0)
    across = np.array([0.0, 1.0, 0.0]) if ext[0] >= ext[1] else np.array([1.0, 0.0, 0.0])
    rz = np.eye(3) if across[0] else np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    sd = build_object("screwdriver", 0)
    s_lo, s_hi = _part_x(sd, "shaft")
    shaft_mid = (s_lo + s_hi) / 2  # along the tool's x
    centre = top + (0.0 if under else 0.15) * (
        np.array([1.0, 0.0, 0.0]) if across[1] else np.array([0.0, 1.0, 0.0])
    )
    origin = centre - rz @ np.array([shaft_mid, 0.0, 0.0])
    tool = _body(w, "screwdriver", T=_at(origin[0], origin[1], top[2] - 0.035, rz))
    check = get_task_check("lift")
    check.setup(w, _ctx(tool, basket, "shaft", "handle", "handle"))
    T0 = tool.pose
    T1 = T0.copy()
    T1[2, 3] += 0.12
    path = _line(T0, T1, 60) + [T1] * 60  # lift 12 cm, then hold
    return w, check, tool, path


def test_lift_raises_the_target_by_its_handle_and_fails_when_nothing_is_under_it():
    w, check, tool, path = _lift_world(True)
    _script(w, check, tool, path, "post-lift", steps_each=10)
    r = check.evaluate(w, None)
    assert r.success, r
    w, check, tool, path = _lift_world(False)
    _script(w, check, tool, path, "post-lift", steps_each=10)
    r = check.evaluate(w, None)
    assert not r.success and r.measures["max_rise_m"] < 0.005


def _tipped(mouth: np.ndarray, p_mouth: np.ndarray, deg: float) -> np.ndarray:
    """The pose that turns a vessel ``deg`` about its ``mouth`` (object frame), the mouth towards +x, with the
    mouth held at ``p_mouth`` (world)."""
    a = np.radians(deg)
    R = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    return _at(*(p_mouth - R @ mouth), rot=R)


def _pour_world(dx: float):
    w = PhysicsWorld()
    bowl = _body(w, "bowl", T=_at(0.5, 0.0))
    rim = bowl.world_points()[:, 2].max()
    m = build_object("mug", 0)
    rim_v = m.vertices[np.unique(m.faces[m.face_part == m.part_names.index("rim")])]
    mouth = np.array([*rim_v[:, :2].mean(axis=0), rim_v[:, 2].max()])  # the mug's mouth centre (object frame)
    # The mouth 6 cm above the bowl's rim, just beside its centre (or 35 cm away).
    p_mouth = np.array([0.5 - 0.02 + dx, 0.0, rim + 0.13])  # the mug's bottom above the bowl's rim
    mug = _body(w, "mug", T=_at(*(p_mouth - mouth)))
    check = get_task_check("pour")
    check.setup(w, _ctx(mug, bowl, "rim", "handle", "rim"))
    path = [_tipped(mouth, p_mouth, d) for d in np.linspace(0, 110, 60)]
    return w, check, mug, path + [path[-1]] * 40


def test_pour_fills_the_target_and_fails_beside_it():
    w, check, mug, path = _pour_world(0.0)
    assert len(check.local) >= 5
    w.step()
    check.on_step(w, "post-pour")  # the content appears in the mug at the pre-pour pose
    _script(w, check, mug, path, "post-pour", steps_each=8)
    w.settle(1.0)
    r = check.evaluate(w, None)
    assert r.flags["content_placed"] and r.success, r
    w, check, mug, path = _pour_world(0.35)
    w.step()
    check.on_step(w, "post-pour")
    _script(w, check, mug, path, "post-pour", steps_each=8)
    w.settle(1.0)
    r = check.evaluate(w, None)
    assert not r.success and r.measures["inside"] == 0


def test_content_goes_only_into_real_cavities():
    """Cavity points lie inside a vessel's walls (a mug, an open bottle), never beside or under a closed solid
    (the scene kit's kettle: its content could leave only by the spout, which spheres do not pass)."""
    from services.simulator.physics.tasks.pour import cavity_points

    r = TaskThresholds().pour_sphere_radius
    assert len(cavity_points(build_object("kettle", 0), r, 20)) == 0
    assert len(cavity_points(build_object("teapot", 0), r, 20)) == 0
    for name, wall in (("mug", 0.004), ("bottle", 0.002)):
        m = build_object(name, 1)
        p = cavity_points(m, r, 20)
        assert len(p) == 20, name
        c = (m.vertices[:, :2].min(0) + m.vertices[:, :2].max(0)) / 2
        if name == "mug":  # the handle shifts the box: the belly's axis is the rim's centre
            rim = m.vertices[np.unique(m.faces[m.face_part == m.part_names.index("rim")])]
            c = rim[:, :2].mean(axis=0)
        body = m.vertices[
            np.unique(m.faces[m.face_part == m.part_names.index("belly" if name == "mug" else "label")])
        ]
        R = np.linalg.norm(body[:, :2] - c, axis=1).max()
        assert (np.linalg.norm(p[:, :2] - c, axis=1) <= R - wall - r).all(), name
        assert (p[:, 2] >= wall + r).all(), name  # on or above the inside floor


def test_an_open_bottles_neck_stays_open_and_it_pours():
    """The collision pieces keep the bottle's neck a bore (a 90° patch's hull would narrow it by 30 %), and
    an upturned bottle over a bowl empties into it."""
    import trimesh

    m = build_object("bottle", 2)
    hulls = [trimesh.convex.convex_hull(p.vertices) for p in convex_pieces(m)]
    H = m.extents[2]
    tm = trimesh.Trimesh(m.vertices, m.faces, process=False)
    c = (m.vertices[:, :2].min(0) + m.vertices[:, :2].max(0)) / 2
    z = 0.87 * H
    loc, _, _ = tm.ray.intersects_location([[*c, z]], [[1.0, 0.0, 0.0]])
    rin = float(np.linalg.norm(loc[:, :2] - c, axis=1).min())
    g = np.stack(np.meshgrid(np.linspace(-rin, rin, 31), np.linspace(-rin, rin, 31)), -1).reshape(-1, 2)
    g = g[np.linalg.norm(g, axis=1) < rin]
    disc = np.column_stack([g + c, np.full(len(g), z)])
    covered = np.zeros(len(disc), bool)
    for h in hulls:
        covered |= h.contains(disc)
    assert covered.mean() < 0.12, f"{covered.mean():.0%} of the neck's bore is inside collision pieces"

    w = PhysicsWorld()
    bowl = _body(w, "bowl", T=_at(0.5, 0.0))
    rim = bowl.world_points()[:, 2].max()
    mouth = np.array([*c, m.vertices[:, 2].max()])
    p_mouth = np.array([0.5, 0.0, rim + 0.06])  # the mouth 6 cm over the bowl's centre, as at a pre-pour pose

    bottle = _body(w, "bottle", seed=2, T=_tipped(mouth, p_mouth, 80.0))
    check = get_task_check("pour")
    check.setup(w, _ctx(bottle, bowl, "neck", "label", "rim"))
    assert len(check.local) == 20
    path = [
        _tipped(mouth, p_mouth, d) for d in np.linspace(80, 170, 40)
    ]  # from lying nearly level to nearly upside down
    w.step()
    check.on_step(w, "post-pour")
    _script(w, check, bottle, path + [path[-1]] * 60, "post-pour", steps_each=8)
    w.settle(1.0)
    r = check.evaluate(w, None)
    assert r.success, r


def test_thresholds_are_printed_with_results():
    assert TaskThresholds().to_dict()["sweep_max_error"] == 0.05
