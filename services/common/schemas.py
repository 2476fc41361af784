"""Wire schemas shared by the gateway, the CLI and the client (pydantic; no torch, no numpy).

Frames and units (docs/architecture.md, "Conventions"): metres; ``*_camera`` in the observing camera's OpenCV frame, ``*_world`` in
the frame of ``T_world_camera`` (row-major 4×4); areas m²; times s. Masks are row-major run lengths starting
with a run of background: ``{"size": [H, W], "counts": [...]}``.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, field_validator, model_validator

from services.common.camera import Intrinsics
from services.common.vocab import JobStatus, TaskHint


class SceneRef(BaseModel):
    """A scene-kit scene, sampled deterministically on the server (the embedded default's input)."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    task: str = Field(..., min_length=1, max_length=32, description="pound, cut, lift, sweep, pour, scoop, …")
    seed: int = Field(0, ge=0, le=2**31 - 1)
    occlusion: float = Field(0.0, ge=0.0, le=0.9)
    candidates: int | None = Field(None, ge=1, le=8, description="candidate tools (default: 3–5 by seed)")
    acceptable: int | None = Field(
        None, ge=1, le=2, description="how many candidates suit the task (default: 1–2 by seed)"
    )
    distractors: int | None = Field(None, ge=0, le=4, description="other objects (default: 0–2 by seed)")

    @model_validator(mode="after")
    def _acceptable_among_candidates(self) -> SceneRef:
        if self.acceptable is not None and self.candidates is not None and self.acceptable > self.candidates:
            raise ValueError(f"acceptable ({self.acceptable}) cannot exceed candidates ({self.candidates})")
        return self


class RLEIn(BaseModel):
    """A mask as row-major run lengths starting with a run of background (as masks in the result)."""

    model_config = ConfigDict(extra="forbid")

    size: list[int] = Field(..., min_length=2, max_length=2, description="[H, W] pixels")
    counts: list[int] = Field(..., min_length=1, max_length=2**22)


class ObjectIn(BaseModel):
    """One object of the observation, from the client's own detector: its name (what the reasoner reasons
    about, e.g. "hammer"), its mask in the colour image and, optionally, its part names."""

    model_config = ConfigDict(extra="forbid")

    name: str = Field(..., min_length=1, max_length=64, description="e.g. 'hammer', 'peg'")
    mask: str | RLEIn = Field(
        ..., description="base64 PNG (non-zero = object) of the image's size, or run lengths as in the result"
    )
    parts: list[str] | None = Field(
        None, max_length=16, description="part names (default: the reasoner lists them)"
    )

    @field_validator("name")
    @classmethod
    def _name(cls, v: str) -> str:
        v = " ".join(v.split()).lower()
        if not v:
            raise ValueError("name is empty")
        return v

    @field_validator("parts")
    @classmethod
    def _parts(cls, v: list[str] | None) -> list[str] | None:
        if v is None:
            return v
        out = [" ".join(p.split()).lower() for p in v]
        if any(not p or len(p) > 48 for p in out):
            raise ValueError("each part name is 1–48 characters")
        if len(set(out)) != len(out):
            raise ValueError("part names repeat")
        return out


def _unique_names(objects: list[ObjectIn]) -> list[ObjectIn]:
    names = [o.name for o in objects]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ValueError(f"object names repeat: {', '.join(twice)}")
    return objects


# The multipart form's ``objects`` field (the same list as ``observation.objects``).
ObjectsField = Annotated[list[ObjectIn], Field(min_length=2, max_length=32), AfterValidator(_unique_names)]


class ObservationIn(BaseModel):
    """One RGB-D observation with base64 images: ``rgb`` PNG/JPEG; ``depth`` a 16-bit PNG in millimetres or
    a ``.npy`` float array in metres (0 or NaN = missing), registered to the colour image (the same pixel of
    both sees the same point); ``T_world_camera`` (row-major 4×4) the camera's pose in the robot's base frame
    (the world frame: the Panda's base at the origin, z up), optional but needed for world-frame regions and
    for planning."""

    model_config = ConfigDict(extra="forbid")

    rgb: str = Field(..., min_length=1, description="base64 PNG or JPEG")
    depth: str = Field(..., min_length=1, description="base64 16-bit PNG (mm) or .npy (m)")
    intrinsics: Intrinsics
    T_world_camera: list[list[float]] | None = Field(
        None, description="row-major 4×4: the camera's pose in the robot's base frame (world frame, z up)"
    )
    objects: list[ObjectIn] | None = Field(
        None,
        min_length=2,
        max_length=32,
        description="the objects with their masks, from your own detector: then no VLM or SAM3 is needed to "
        "name and segment them (at least a tool and a target; names unique)",
    )

    @field_validator("objects")
    @classmethod
    def _unique(cls, v: list[ObjectIn] | None) -> list[ObjectIn] | None:
        return v if v is None else _unique_names(v)


class GroundOptions(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    reconstructor: Literal["classical", "oracle", "sam3d"] | None = Field(
        None, description="default: the server's RECONSTRUCTOR_BACKEND; oracle needs a scene-kit scene"
    )
    n_views: int = Field(8, ge=1, le=32, description="views rendered around each mesh")
    registration: Literal["robust", "fast"] = Field(
        "robust",
        description="robust: local multi-start + two re-rendered rounds; fast: one start, one re-render (~40 ms less per object)",
    )
    grounding: Literal["multi-view", "single-view"] = Field(
        "multi-view",
        description="multi-view: parts segmented in views of the registered mesh, back-projected, unioned "
        "and cleaned (the paper); single-view: the paper's 'w/o multi-view' ablation, parts segmented in the "
        "observed image only and back-projected through its depth (the mesh is still built, for planning)",
    )
    plan: bool = Field(True, description="key poses, grasps and a Panda trajectory (five task types)")
    plan_timeout: float = Field(20.0, ge=1.0, le=120.0, description="planner resampling budget, s")
    attempts: int | None = Field(
        None,
        ge=1,
        le=10,
        description="closed loop: at most this many tool selections, each checked (grasp, reach, "
        "function-part geometry) and planned; a failed one is fed back to the reasoner with its reason. "
        "Default: the server's GROW2_SELECT_ATTEMPTS (3); 1 = open loop",
    )
    seed: int = Field(0, ge=0, le=2**31 - 1)
    points_per_region: int = Field(256, ge=0, le=20000, description="region points inlined in the result")
    region_voxel: float = Field(
        0.002,
        ge=0.0,
        le=0.02,
        description="region density, m: at most one stored point per cube of this size (the planner and "
        "the .npz/PLY downloads use them; centroid, OBB and area are of every point); 0 = every point",
    )
    masks: bool = Field(True, description="include per-object RLE masks")
    simulate: bool = Field(
        False, description="scene-kit scenes: execute the plan in SAPIEN physics and check the task"
    )
    simulate_mode: Literal["attached", "physical"] = Field(
        "attached",
        description="attached: the tool is fixed to the hand after a valid grasp; physical: friction only",
    )


class RobotIn(BaseModel):
    """The robot's state when the image was taken. World frame = the Panda's base frame (origin at the base,
    z up); ``T_world_camera`` is the camera's pose in it."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    joints: list[float] | None = Field(
        None,
        min_length=7,
        max_length=7,
        description="the arm's 7 joint positions (rad, panda_joint1…7) to plan from; default: the home "
        "configuration [0, -0.6, 0, -2.3, 0, 1.7, 0.785]",
    )
    gripper_width: float = Field(0.08, ge=0.0, le=0.08, description="the gripper's opening at the start, m")
    table: Annotated[float, Field(ge=-0.5, le=0.5)] | Literal["estimate"] = Field(
        0.0,
        description="the table top's height z in the base frame (m), or 'estimate': fit the horizontal "
        "plane under the objects in the depth image (needs T_world_camera)",
    )

    @field_validator("joints")
    @classmethod
    def _within_limits(cls, v: list[float] | None) -> list[float] | None:
        from services.common.robot import ARM_JOINTS, ARM_LIMITS

        for name, q, (lo, hi) in zip(ARM_JOINTS, v or [], ARM_LIMITS, strict=False):
            if not lo <= q <= hi:
                raise ValueError(f"{name} = {q:.4f} rad is outside its limits [{lo:.4f}, {hi:.4f}]")
        return v


class GroundFields(BaseModel):
    """What every grounding request has besides its input (the multipart form's text fields)."""

    model_config = ConfigDict(extra="forbid")

    instruction: str | None = Field(None, max_length=500)
    task_type: TaskHint | None = Field(
        None,
        description="the task, when the instruction leaves it open: steers the choice of tool and parts; "
        "key poses exist for pound, cut, lift, sweep and pour (the others are reported as 'other')",
    )
    robot: RobotIn | None = Field(
        None, description="the robot's start joints and the table height (default: home, table at z = 0)"
    )
    options: GroundOptions = GroundOptions()

    @field_validator("instruction")
    @classmethod
    def _not_blank(cls, v: str | None) -> str | None:
        if v is not None and not v.strip():
            raise ValueError("instruction is empty")
        return v

    def record(self) -> dict:
        """The job record's fields (JSON-safe); the gateway adds the input (scene or stored observation)."""
        return {
            "instruction": self.instruction,
            "task_type": self.task_type,
            "options": self.options.model_dump(),
            **({"robot": self.robot.model_dump()} if self.robot is not None else {}),
        }


class GroundRequest(GroundFields):
    """Exactly one of ``scene`` (scene kit) or ``observation`` (your RGB-D image). ``instruction`` is required
    with an observation (a scene has its own unless you give one)."""

    scene: SceneRef | None = None
    observation: ObservationIn | None = None

    def record(self) -> dict:
        rec = super().record()
        if self.scene is not None:
            rec["scene"] = self.scene.model_dump(exclude_none=True)
        return rec

    @model_validator(mode="after")
    def _one_source(self) -> GroundRequest:
        if (self.scene is None) == (self.observation is None):
            raise ValueError("give exactly one of scene or observation")
        if self.observation is not None and self.instruction is None:
            raise ValueError("instruction: required with an observation")
        return self


class AttemptOut(BaseModel):
    """One attempt of the closed loop: the choice, how it ended (``failed``, ``planned``, ``checked``:
    feasible but not planned, ``chosen``: nothing to check against), and for a failed one the stage
    (``feasibility`` or ``plan``), a machine-readable ``code`` and a ``reason`` sentence."""

    attempt: int
    tool: str
    grasp_part: str
    function_part: str
    target: str
    outcome: Literal["failed", "planned", "checked", "chosen"]
    stage: str | None = None
    code: str | None = None
    reason: str | None = None
    checks: dict[str, Any] = {}


class SelectionOut(BaseModel):
    target: str
    target_part: str
    tool: str
    grasp_part: str
    function_part: str
    task_type: str
    reasoning: str = ""
    attempts: list[AttemptOut] = Field(
        [], description="closed loop: every tool choice made, in order (the last one is this selection)"
    )


class ObjectOut(BaseModel):
    parts: list[str]
    score: float
    pixels: int
    box: list[int] = Field(..., description="x0, y0, x1, y1 pixels (exclusive)")
    rle: dict | None = None


class OBBOut(BaseModel):
    center: list[float]
    rotation: list[list[float]]
    extents: list[float]


class RegionOut(BaseModel):
    object: str
    part: str
    points: int = Field(..., description="surface points in the region (all of them are in the artifacts)")
    area_m2: float
    centroid_camera: list[float]
    obb_camera: OBBOut
    mean_normal_camera: list[float]
    centroid_world: list[float] | None = None
    obb_world: OBBOut | None = None
    mean_normal_world: list[float] | None = None
    sample_camera: list[list[float]] = []
    sample_world: list[list[float]] | None = None
    stats: dict[str, Any] = {}
    artifacts: dict[str, str] = Field(..., description="data (.npz), ply_camera, ply_world → artifact ids")


class RegistrationOut(BaseModel):
    object: str
    ok: bool
    fitness: float
    inlier_rmse: float
    reason: str | None = None
    T: list[list[float]]
    n_source: int = 0
    n_target: int = 0
    used_global_init: bool = False


class MeshOut(BaseModel):
    """Artifact ids of the registered mesh: ``ply`` / ``glb`` in the camera frame, ``*_world`` in the base
    frame (with a camera pose). PLY keeps the frame's axes; GLB is turned to glTF's y-up (base z → y;
    camera −y → y) so standard viewers show it upright."""

    object: str
    backend: str
    faces: int
    ply: str
    glb: str
    ply_world: str | None = None
    glb_world: str | None = None


FRAMES = {
    "base": "the robot's base frame = the world frame: the Panda's base at the origin, z up, metres; "
    "T_world_camera is the camera's pose in it (all *_world fields, the plan and camera_pose)",
    "camera": "the observing camera's OpenCV frame: x right, y down, z forward, metres (all *_camera fields)",
}


class GroundResult(BaseModel):
    """Grounded regions, meshes and the plan of one job; ``frames`` says what each frame name means."""

    instruction: str
    selection: SelectionOut
    objects: dict[str, ObjectOut]
    regions: dict[str, RegionOut]
    registration: dict[str, RegistrationOut]
    meshes: dict[str, MeshOut]
    plan: dict[str, Any] | None = None
    timings: dict[str, float]
    backends: dict[str, str]
    box_fallback: dict[str, int] = {}
    warnings: list[str]
    observation: dict[str, Any] = Field(
        ..., description="the stored inputs, and camera_pose (the camera in the base frame) when given"
    )
    frames: dict[str, str] = FRAMES
    answer_key: dict[str, Any] | None = None
    simulation: dict[str, Any] | None = Field(
        None, description="options.simulate: success, sub-flags, measures, mode, thresholds (physics)"
    )


class JobOut(BaseModel):
    id: str
    status: JobStatus
    stage: str | None = None
    created: float
    updated: float
    finished: float | None = None
    error: str | None = None
    result: GroundResult | dict[str, Any] | None = Field(
        None,
        description="a ground job's result; for a benchmark episode job its episode record, for a benchmark "
        "its summary (GET /v1/benchmarks/{id} has it typed)",
    )


class EventOut(BaseModel):
    seq: int
    type: Literal["job", "stage_start", "stage_end"]
    time: float
    stage: str | None = None
    item: str | None = None
    seconds: float | None = None
    status: str | None = None
    error: str | None = None


class BatchRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")

    requests: list[GroundRequest] = Field(..., min_length=1, max_length=200)


class BatchItem(BaseModel):
    index: int
    job_id: str | None
    status: str
    error: str | None = None


class BatchOut(BaseModel):
    id: str
    counts: dict[str, int]
    items: list[BatchItem]


class Health(BaseModel):
    status: Literal["ok"] = "ok"


class Readiness(BaseModel):
    ready: bool
    mode: Literal["embedded", "celery"]
    broker: bool | None = None
    workers: dict[str, int] = {}
    models: dict[str, str] = {}
    detail: str = ""


class ErrorOut(BaseModel):
    detail: Any


BenchMethod = Literal["oracle", "random-tool", "pipeline", "single-view", "icp-oneshot"]
BenchTask = Literal["pound", "cut", "lift", "sweep", "pour", "all"]


class BenchmarkRequest(BaseModel):
    """The physics benchmark as a job: every (method, task, scene, trial) episode of the versioned scene set
    planned and executed in SAPIEN by this server's workers."""

    model_config = ConfigDict(extra="forbid")

    methods: list[BenchMethod] = Field(
        ...,
        min_length=1,
        max_length=5,
        description="oracle (true parts of an admitted tool), random-tool, pipeline (the stage graph on this "
        "server's backends), single-view (the paper's w/o multi-view ablation), icp-oneshot (the "
        "appendix's one-shot 3D matching baseline)",
    )
    tasks: list[BenchTask] = Field(
        ["all"], min_length=1, max_length=5, description="planned task types, or all"
    )
    scenes: int = Field(5, ge=1, le=20, description="scenes per task, the scene set's first ones")
    trials: int = Field(1, ge=1, le=3, description="trials with different seeds")
    mode: Literal["attached", "physical"] = Field(
        "attached",
        description="attached: the tool is fixed to the hand after a valid grasp; physical: friction only",
    )
    plan_timeout: float = Field(10.0, ge=1.0, le=60.0, description="planner budget per episode, s")
    reconstructor: Literal["classical", "oracle", "sam3d"] | None = Field(
        None, description="pipeline methods: the reconstructor backend (default: the server's)"
    )

    @field_validator("methods", "tasks")
    @classmethod
    def _unique(cls, v: list[str]) -> list[str]:
        if len(set(v)) != len(v):
            raise ValueError("each entry at most once")
        return v

    def spec(self) -> dict:
        """The normalised request the benchmark job stores (``tasks`` expanded, pipeline options)."""
        from services.common.vocab import PLANNED_TASKS

        tasks = list(PLANNED_TASKS) if "all" in self.tasks else [t for t in PLANNED_TASKS if t in self.tasks]
        opts = {"reconstructor": self.reconstructor} if self.reconstructor else {}
        return self.model_dump(exclude={"tasks", "reconstructor"}) | {"tasks": tasks, "options": opts}


class EpisodeOut(BaseModel):
    item: str = Field(..., description="method/task/seed/trial")
    job_id: str | None = None
    status: str = Field(..., description="queued, running or ended")
    success: bool | None = None
    failure_stage: str | None = None
    failure: str | None = None
    tool: str | None = None
    pictures: dict[str, str] | None = Field(None, description="png, gif → artifact ids (key frames)")


class BenchmarkOut(BaseModel):
    id: str
    status: JobStatus
    created: float
    updated: float
    finished: float | None = None
    error: str | None = None
    request: dict[str, Any]
    total: int = Field(..., description="episodes in the benchmark")
    done: int
    running: int
    summary: dict[str, Any] = Field(
        ...,
        description="so far: methods → task → {success, std, n} and average (null until a task has ended "
        "episodes), failures by stage, times, thresholds, mode, a markdown table",
    )
    episodes: list[EpisodeOut]
