"""A SAPIEN CPU scene of a scene-kit scene: the table (the ground plane z = 0), every object as a dynamic
body made of convex pieces (each piece knows its part), and the Franka Panda at the world origin.

World frame as everywhere: the Panda's base at the origin, z up, the table top at z = 0. Poses are 4×4
``T_world_*`` matrices at this module's boundary; SAPIEN poses stay inside.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from services.common.errors import InvalidInputError
from services.common.robot import ARM_JOINTS, FINGER_JOINTS, FINGER_LINKS, URDF
from services.simulator.config import PhysicsSettings
from services.simulator.physics.collision import convex_pieces
from services.simulator.shapes import PartMesh


def _sapien():
    with warnings.catch_warnings():  # "Failed to find system libvulkan": no render device is used
        warnings.simplefilter("ignore")
        import sapien
    return sapien


def to_pose(T: np.ndarray):
    """4×4 → sapien.Pose."""
    from scipy.spatial.transform import Rotation

    sapien = _sapien()
    T = np.asarray(T, dtype=np.float64)
    x, y, z, w = Rotation.from_matrix(T[:3, :3]).as_quat()
    return sapien.Pose(T[:3, 3].astype(np.float32), np.array([w, x, y, z], np.float32))


def to_matrix(pose) -> np.ndarray:
    """sapien.Pose → 4×4 (float64)."""
    return np.asarray(pose.to_transformation_matrix(), dtype=np.float64)


@dataclass
class Body:
    """One object: its entity and rigid component, the part of each collision shape, its mesh."""

    name: str
    entity: object
    component: object
    mesh: PartMesh
    shape_part: dict[int, int] = field(default_factory=dict)  # id(shape) → part index
    _shapes: list = field(default_factory=list, repr=False)  # keeps the shape wrappers (and their ids) alive

    @property
    def pose(self) -> np.ndarray:
        """T_world_object (4, 4)."""
        return to_matrix(self.entity.get_pose())

    @property
    def mass(self) -> float:
        return float(self.component.mass)

    @property
    def centre(self) -> np.ndarray:
        """The centre of mass (3,), world frame, m: where the body is, whichever way it has turned (its frame's
        origin lies on a ball's surface, and rolls round with it)."""
        c = to_matrix(self.component.get_cmass_local_pose())[:3, 3]
        T = self.pose
        return T[:3, :3] @ c + T[:3, 3]

    def world_points(self, part: int | None = None) -> np.ndarray:
        """Mesh vertices (of one part's faces, or all) in the world frame, (N, 3) m."""
        v = self.mesh.vertices
        if part is not None:
            v = v[np.unique(self.mesh.faces[self.mesh.face_part == part])]
        T = self.pose
        return v @ T[:3, :3].T + T[:3, 3]


@dataclass
class Contact:
    """Summed contact between two bodies' shapes in one step: force (N) on the first, unit normal (world),
    a point (world), the parts involved (None for the robot or the ground), and the least separation of
    its points (m; > 0: the shapes are within the contact offset but apart — PhysX reports such pairs with
    zero force)."""

    force: float
    normal: np.ndarray
    point: np.ndarray
    part_a: int | None
    part_b: int | None
    separation: float = 0.0

    def touches(self, max_separation: float) -> bool:
        """Whether the shapes touch: the contact pushes, or they are at most ``max_separation`` m apart."""
        return self.force > 0.0 or self.separation <= max_separation


class Panda:
    """The planner's Panda URDF (visuals dropped) under PD position + velocity control, gravity compensated
    every step; both fingers always commanded alike (the URDF's mimic joint would otherwise fight)."""

    def __init__(self, world: PhysicsWorld, q0: np.ndarray) -> None:
        s = world.settings
        loader = world.scene.create_urdf_loader()
        loader.fix_root_link = True
        ab = loader.load_file_as_articulation_builder(str(URDF))
        for lb in ab.link_builders:
            lb.visual_records = []
        self.robot = ab.build()
        self.joints = {j.name: j for j in self.robot.get_active_joints()}
        missing = [n for n in ARM_JOINTS + FINGER_JOINTS if n not in self.joints]
        if missing:
            raise InvalidInputError("robot", f"the Panda URDF lacks joints {missing}")
        self.links = {lk.name: lk for lk in self.robot.get_links()}
        # Each link's collision-shape wrappers, kept alive so that their ids identify them in contacts.
        self.link_shapes = {name: list(lk.get_collision_shapes()) for name, lk in self.links.items()}
        self.link_shape_ids = {name: {id(sh) for sh in shapes} for name, shapes in self.link_shapes.items()}
        mat = world.sapien.physx.PhysxMaterial(s.finger_friction, s.finger_friction, 0.0)
        for name in FINGER_LINKS:
            for shape in self.link_shapes[name]:
                shape.set_physical_material(mat)
        for n in ARM_JOINTS:
            self.joints[n].set_drive_property(s.arm_stiffness, s.arm_damping, s.arm_force_limit)
        for j in self.joints.values():
            j.set_friction(s.joint_friction)
        for n in FINGER_JOINTS:
            self.joints[n].set_drive_property(s.finger_stiffness, s.finger_damping, s.finger_force_limit)
        self.order = [j.name for j in self.robot.get_active_joints()]
        q = np.zeros(len(self.order))
        for i, n in enumerate(self.order):
            q[i] = q0[ARM_JOINTS.index(n)] if n in ARM_JOINTS else q0[7 + FINGER_JOINTS.index(n)]
        self.robot.set_qpos(q)
        self.command(q0[:7], np.zeros(7), float(q0[7]))

    def command(self, q_arm: np.ndarray, qd_arm: np.ndarray, finger: float) -> None:
        """Arm position and velocity targets (rad, rad/s) and the fingers' position target (m, each)."""
        for i, n in enumerate(ARM_JOINTS):
            self.joints[n].set_drive_target(float(q_arm[i]))
            self.joints[n].set_drive_velocity_target(float(qd_arm[i]))
        for n in FINGER_JOINTS:
            self.joints[n].set_drive_target(float(finger))
            self.joints[n].set_drive_velocity_target(0.0)

    def compensate(self) -> None:
        self.robot.set_qf(self.robot.compute_passive_force(gravity=True, coriolis_and_centrifugal=True))

    def qpos(self) -> dict[str, float]:
        return dict(zip(self.order, self.robot.get_qpos().tolist(), strict=True))

    def link_pose(self, name: str) -> np.ndarray:
        return to_matrix(self.links[name].entity_pose)


class PhysicsWorld:
    """One episode's scene. ``step()`` advances one timestep with the Panda's gravity compensation."""

    def __init__(self, settings: PhysicsSettings | None = None) -> None:
        self.settings = s = settings or PhysicsSettings()
        self.sapien = _sapien()
        self.scene = self.sapien.Scene([self.sapien.physx.PhysxCpuSystem()])
        self.scene.set_timestep(s.timestep)
        table = self.sapien.physx.PhysxMaterial(*s.material_friction("hard"), s.restitution)
        self.ground = self.scene.add_ground(0.0, render=False, material=table)
        self.bodies: dict[str, Body] = {}
        self.panda: Panda | None = None
        self.time = 0.0
        self._drives: list = []
        self._steps = 0
        self._raw: tuple[int, list] = (-1, [])  # (step, this step's contacts) for every query of one step

    # ----------------------------------------------------------------------------------------- building
    def add_body(
        self,
        name: str,
        mesh: PartMesh,
        T_world_object: np.ndarray,
        density: float,
        friction: tuple[float, float] = (0.6, 0.5),
    ) -> Body:
        """A dynamic body from the mesh's convex pieces (density kg/m³); an error if it gets no shape."""
        s = self.settings
        if name in self.bodies:
            raise InvalidInputError("name", f"two bodies called {name!r}")
        mat = self.sapien.physx.PhysxMaterial(friction[0], friction[1], s.restitution)
        comp = self.sapien.physx.PhysxRigidDynamicComponent()
        shapes = []  # (shape, part): the wrappers stay alive, so their ids identify them in contacts
        for piece in convex_pieces(mesh):
            shape = self.sapien.physx.PhysxCollisionShapeConvexMesh(
                piece.vertices.astype(np.float32), np.ones(3, np.float32), mat
            )
            shape.set_density(float(density))
            comp.attach(shape)
            shapes.append((shape, piece.part))
        if not comp.get_collision_shapes() or not comp.mass > 0:
            raise InvalidInputError("mesh", f"{name}: no collision shape or zero mass after building")
        comp.set_angular_damping(s.angular_damping)
        comp.set_max_depenetration_velocity(s.max_depenetration_velocity)
        comp.set_solver_position_iterations(s.position_iterations)
        comp.set_solver_velocity_iterations(s.velocity_iterations)
        entity = self.sapien.Entity()
        entity.set_name(name)
        entity.add_component(comp)
        entity.set_pose(to_pose(T_world_object))
        self.scene.add_entity(entity)
        body = Body(name, entity, comp, mesh, {id(sh): part for sh, part in shapes}, shapes)
        self.bodies[name] = body
        return body

    def add_panda(self, q0: np.ndarray) -> Panda:
        self.panda = Panda(self, np.asarray(q0, dtype=np.float64))
        return self.panda

    def attach(self, body: Body, link: str = "panda_hand") -> object:
        """Fix ``body`` to a Panda link where it is now (a stiff 6-DoF drive): the attached mode."""
        s = self.settings
        lk = self.panda.links[link]
        T_link = to_matrix(lk.entity_pose)
        T_rel = np.linalg.inv(T_link) @ body.pose
        drive = self.scene.create_drive(lk.entity, to_pose(T_rel), body.entity, self.sapien.Pose())
        for axis in ("x", "y", "z"):
            getattr(drive, f"set_drive_property_{axis}")(s.attach_stiffness, s.attach_damping)
        drive.set_drive_property_twist(s.attach_stiffness, s.attach_damping)
        drive.set_drive_property_swing(s.attach_stiffness, s.attach_damping)
        drive.set_drive_target(self.sapien.Pose())
        self._drives.append(drive)
        return drive

    # ----------------------------------------------------------------------------------------- running
    def step(self) -> None:
        if self.panda is not None:
            self.panda.compensate()
        self.scene.step()
        self.time += self.settings.timestep
        self._steps += 1

    def settle(self, seconds: float) -> None:
        for _ in range(round(seconds / self.settings.timestep)):
            self.step()

    def contacts(self, a: Body | str, b: Body | str | None = None) -> list[Contact]:
        """This step's contacts of ``a`` (a body, or a Panda link / ``ground`` by name) with ``b`` (same;
        None: anything). Forces are impulse / timestep, summed per shape pair. Bodies and links are matched
        by their shapes' ids (the wrappers are kept alive), the ground by its entity's name; SAPIEN's contact
        list is read once per step however many queries ask."""
        dt = self.settings.timestep
        if self._raw[0] != self._steps:
            raw = []
            for c in self.scene.get_contacts():
                s0, s1 = c.shapes
                raw.append(((id(s0), id(s1)), (s0, s1), c))
            self._raw = (self._steps, raw)
        ids_a, ids_b = self._shape_ids(a), None if b is None else self._shape_ids(b)
        out = []
        for pair, shapes, c in self._raw[1]:
            # Inline for shape ids (every query of every step walks every contact), by name otherwise.
            if ids_a is not None:
                ia = 0 if pair[0] in ids_a else 1 if pair[1] in ids_a else None
            else:
                ia = self._side(a, c, (0, 1))
            if ia is None:
                continue
            ib = 1 - ia
            if b is not None and (
                pair[ib] not in ids_b if ids_b is not None else self._side(b, c, (ib,)) is None
            ):
                continue
            points = c.points
            if not points:
                continue
            imp = np.sum([p.impulse for p in points], axis=0)
            f = float(np.linalg.norm(imp)) / dt
            n = np.asarray(points[0].normal, dtype=np.float64) * (1 if ia == 0 else -1)
            pt = np.mean([p.position for p in points], axis=0)
            out.append(
                Contact(
                    f,
                    n,
                    np.asarray(pt, dtype=np.float64),
                    self._part(a, shapes[ia]),
                    self._part(b, shapes[ib]),
                    float(min(p.separation for p in points)),
                )
            )
        return out

    def _shape_ids(self, who: Body | str) -> set[int] | None:
        """The ids of a body's or a Panda link's collision shapes; None for what is matched by name."""
        if isinstance(who, Body):
            return who.shape_part.keys()  # type: ignore[return-value]
        if self.panda is not None and who in self.panda.link_shape_ids:
            return self.panda.link_shape_ids[who]
        return None

    @staticmethod
    def _side(who: Body | str, c, sides: tuple[int, ...]) -> int | None:
        """Which of ``sides`` of contact ``c`` the entity named ``who`` is on, or None."""
        name = who.name if isinstance(who, Body) else who
        for i in sides:
            if c.bodies[i].entity.name == name:
                return i
        return None

    def _part(self, who: Body | str | None, shape) -> int | None:
        if isinstance(who, Body):
            return who.shape_part.get(id(shape))
        return None
