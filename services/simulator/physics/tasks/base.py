"""What every task check shares: its context (the tool, the target, their parts), its result, and the named
thresholds (metres, seconds, newtons) printed with every result."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from services.simulator.physics.world import Body, PhysicsWorld


@dataclass(frozen=True)
class TaskThresholds:
    # pound: the nail sits in a 1-DoF prismatic joint with Coulomb friction (a nail in soft wood)
    pound_min_depth: float = 0.005
    pound_static_friction: float = 10.0
    pound_kinetic_friction: float = 8.0
    pound_max_depth: float = 0.04
    pound_effective_mass: float = 0.2
    # cut: the blade passes through the target (no collision between them)
    cut_min_depth: float = 0.02
    cut_min_width_fraction: float = 0.5
    # lift
    lift_min_height: float = 0.03
    lift_min_duration: float = 0.5
    # sweep
    sweep_min_fraction: float = 0.6
    sweep_max_error: float = 0.05
    sweep_max_lift: float = 0.02
    # pour
    pour_sphere_radius: float = 0.003
    pour_max_spheres: int = 20
    pour_min_fraction: float = 0.9
    pour_sphere_density: float = 1000.0
    pour_sphere_friction: float = 0.0  # the content stands for a liquid: it flows, it does not pile up
    # every task: a contact is a touch when it pushes or its shapes are at most this far apart (m); PhysX
    # also reports shapes within its contact offset (1-2 cm apart) with zero force
    touch_max_separation: float = 0.001

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class TaskContext:
    """The episode's tool and target bodies, the tool's grasp and function parts and the target's part
    (indices into each mesh's part names), the commanded sweep direction and distance (world)."""

    tool: Body
    target: Body
    tool_function: int
    tool_grasp: int
    target_part: int
    sweep_direction: np.ndarray = field(default_factory=lambda: np.array([0.0, 1.0, 0.0]))
    sweep_distance: float = 0.15


@dataclass
class TaskResult:
    """``success`` and the sub-flags it is the conjunction of, plus measures (numbers for diagnosis)."""

    success: bool
    flags: dict[str, bool]
    measures: dict[str, float]

    def to_dict(self) -> dict:
        return {
            "success": bool(self.success),
            "flags": {k: bool(v) for k, v in self.flags.items()},
            "measures": {
                k: (round(float(v), 5) if np.isfinite(v) else None) for k, v in self.measures.items()
            },
        }


class TaskCheck:
    """Base class: no setup, nothing per step; subclasses implement ``evaluate``."""

    name = ""

    def __init__(self, thresholds: TaskThresholds) -> None:
        self.th = thresholds
        self.ctx: TaskContext | None = None

    def cannot_judge(self, tool_mesh) -> str | None:
        """Why this check cannot judge the task done with ``tool_mesh`` (a ``PartMesh``, object frame), or
        None. The physics benchmark admits no scene with such an acceptable tool: a method that chose it
        would fail for the simulator's sake, not its own."""
        return None

    def setup(self, world: PhysicsWorld, ctx: TaskContext) -> None:
        self.ctx = ctx

    def on_step(self, world: PhysicsWorld, segment: str) -> None:
        pass

    def evaluate(self, world: PhysicsWorld, execution) -> TaskResult:
        raise NotImplementedError
