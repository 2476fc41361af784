"""Scene-kit settings: the workcell's geometry and the scene sampler's ranges (metres, degrees, pixels).

A plain frozen dataclass: scenes are sampled deterministically from (task, seed, occlusion) with these
defaults, so the same request gives the same scene everywhere.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass


@dataclass(frozen=True)
class SceneSettings:
    """Geometry of the workcell and the sampling ranges (metres, degrees)."""

    table_x: tuple[float, float] = (-0.25, 1.05)
    table_y: tuple[float, float] = (-0.65, 0.65)
    table_thickness: float = 0.04
    reach: tuple[float, float] = (0.32, 0.72)
    max_bearing_deg: float = 55.0
    clearance: float = 0.01
    image_size: tuple[int, int] = (640, 480)
    fov_x_deg: tuple[float, float] = (55.0, 65.0)
    cam_distance: tuple[float, float] = (0.45, 0.70)
    cam_elevation_deg: tuple[float, float] = (35.0, 62.0)
    occluded_cam_elevation_deg: tuple[float, float] = (28.0, 42.0)  # lower views when occlusion is asked
    cam_azimuth_deg: tuple[float, float] = (-110.0, 110.0)
    min_visible_pixels: int = 150
    placement_attempts: int = 200
    camera_attempts: int = 60


@dataclass(frozen=True)
class PhysicsSettings:
    """SAPIEN settings of the evaluation worker (SI units: s, N, m, kg/m³). Measured starting points
    (ManiSkill's Panda drives, a 1/500 s step so impact forces are not washed out); printed with every
    result."""

    timestep: float = 1 / 500
    position_iterations: int = 20
    velocity_iterations: int = 1
    # The tool's body (and so every contact island it is in: the fingers, the target): at 20 iterations a
    # light rod squeezed between the fingers (a 5 mm chopstick, a pen, a ruler on edge) sank 4 mm into one
    # finger and slipped out through it, the fingers closing on nothing; at 60 each is held at 11-25 N.
    tool_position_iterations: int = 60
    arm_stiffness: float = 1e3
    arm_damping: float = 1e2
    arm_force_limit: float = 100.0
    # PhysX's default articulation joint friction (0.05) holds a PD-driven arm several mrad off its target (a
    # few mm at the hand, enough for fingertips to miss a 3 mm part lying flat); the real Panda's joint
    # controllers reach their targets, so the joints are frictionless.
    joint_friction: float = 0.0
    finger_stiffness: float = 1e3
    finger_damping: float = 1e2
    finger_force_limit: float = 100.0
    finger_friction: float = 2.0
    grip_target: float = (
        -0.01
    )  # per-finger position target when closed: below closed, so thin parts are squeezed
    friction: dict | None = None  # material → (static, dynamic) friction; None: HARD/SOFT defaults below
    restitution: float = 0.0
    max_depenetration_velocity: float = 0.1  # m/s: resolve penetrations gently (no launches on impact)
    angular_damping: float = (
        1.0  # bodies' angular damping: PhysX has no rolling resistance, balls would roll on
    )
    settle_time: float = 0.5  # objects settle before the robot moves
    close_time: float = 0.6  # the gripper closes while the arm holds the grasp pose
    hold_time: float = 1.0  # after the last key pose
    grasp_min_force: float = 0.5  # per finger, N
    grasp_max_angle_deg: float = 85.0  # contact normal vs the finger's closing axis
    attach_stiffness: float = 1e6  # the attached mode's hand–tool drive
    attach_damping: float = 1e4

    def to_dict(self) -> dict:
        """The settings as printed with every result and recorded in a scene set (the material table aside)."""
        return {k: v for k, v in asdict(self).items() if k != "friction"}

    def material_friction(self, material: str) -> tuple[float, float]:
        table = self.friction or {"hard": (0.6, 0.5), "soft": (0.9, 0.8)}
        return table.get(material, (0.6, 0.5))
