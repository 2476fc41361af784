"""What stages see and what they return: the job's :class:`State` and one pydantic model per stage output.

A stage function ``fn(ctx, state, item) -> dict`` returns ``SomeOut(...).dump()``; a later stage reads it
with ``SomeOut.of(state)`` (single stages) or ``SomeOut.items(state)`` (fan-out stages, by item), never by
string keys. The dumps are the JSON stored per (job, stage, item) in the job store, so the wire format of
stored outputs is exactly these models: fields that were not given are left out (``exclude_unset``), which
keeps optional keys (a region's world-frame fields) absent rather than null.

Arrays never appear here: they are artifacts, and the fields named like ``mesh``, ``masks``, ``views``,
``data`` hold artifact ids. Frames: ``*_camera`` in the observing camera (OpenCV), ``*_world`` in the frame
of ``T_world_camera``; metres.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar, Self

from pydantic import BaseModel, ConfigDict, Field

from services.common.vocab import LOOP_STAGES, split_key


@dataclass
class State:
    """What a stage sees: the normalised request and the outputs of the stages before it (stored dumps).

    ``outputs`` is the view of attempt ``attempt`` of the closed loop (``vocab.LOOP_STAGES``): its loop stages
    under their plain names, earlier attempts hidden; ``raw`` holds every stored key. Build it with
    :meth:`at`."""

    job_id: str
    request: dict
    outputs: dict[str, Any]
    attempt: int = 1
    raw: dict[str, Any] | None = None

    @classmethod
    def at(cls, job_id: str, request: dict, raw: dict[str, Any], attempt: int | None = None) -> State:
        """The state of attempt ``attempt`` (None: the latest one that has stored anything)."""
        attempt = latest_attempt(raw) if attempt is None else attempt
        return cls(job_id, request, view(raw, attempt), attempt, raw)

    def previous(self) -> list[dict[str, Any]]:
        """Every earlier attempt's view (attempt 1 first)."""
        return [st.outputs for st in self.attempt_states()[:-1]]

    def attempt_states(self) -> list[State]:
        """The state of every attempt up to this one (attempt 1 first; the last is ``self``)."""
        raw = self.raw if self.raw is not None else self.outputs
        earlier = [State(self.job_id, self.request, view(raw, k), k, raw) for k in range(1, self.attempt)]
        return [*earlier, self]

    def out(self, stage: str) -> Any:
        """Raw stored output of a single stage (KeyError if it has not run)."""
        return self.outputs[stage]

    def items(self, stage: str) -> dict[str, Any]:
        """Raw stored outputs of a fan-out stage by item."""
        prefix = stage + "/"
        return {k[len(prefix) :]: v for k, v in self.outputs.items() if k.startswith(prefix)}

    def has(self, stage: str) -> bool:
        return stage in self.outputs

    @property
    def options(self) -> dict:
        return self.request.get("options", {})

    @property
    def seed(self) -> int:
        """The request's ``options.seed`` (a benchmark trial's): every random step of a stage uses it."""
        return int(self.options.get("seed", 0))


def latest_attempt(raw: dict[str, Any]) -> int:
    """The highest attempt with a stored output (1 when the loop has not gone round)."""
    return max([split_key(k)[1] for k in raw] or [1])


def view(raw: dict[str, Any], attempt: int) -> dict[str, Any]:
    """Stored outputs as attempt ``attempt`` sees them: loop stages of that attempt under their plain
    names; stages outside the loop as they are."""
    out: dict[str, Any] = {}
    for k, v in raw.items():
        stage, n, item = split_key(k)
        if stage in LOOP_STAGES and n != attempt:
            continue
        out[stage if item is None else f"{stage}/{item}"] = v
    return out


class StageOut(BaseModel):
    """Base of every stage output; ``stage`` names the stage that writes it."""

    model_config = ConfigDict(extra="forbid")
    stage: ClassVar[str]

    def dump(self) -> dict:
        """The JSON-safe dict stored for this output (unset fields left out)."""
        return self.model_dump(mode="json", exclude_unset=True)

    @classmethod
    def of(cls, state: State) -> Self:
        """This stage's output in ``state`` (KeyError if it has not run)."""
        return cls.model_validate(state.out(cls.stage))

    @classmethod
    def maybe(cls, state: State) -> Self | None:
        return cls.of(state) if state.has(cls.stage) else None

    @classmethod
    def items(cls, state: State) -> dict[str, Self]:
        """A fan-out stage's outputs by item."""
        return {k: cls.model_validate(v) for k, v in state.items(cls.stage).items()}


class Loose(BaseModel):
    model_config = ConfigDict(extra="forbid")


# ------------------------------------------------------------------------------------------------ observe
class GivenObjects(Loose):
    """The client's own objects (``observation.objects``): ``names`` in order, ``masks`` .npz (N, H, W) bool
    in that order, ``parts`` by name where the client listed them."""

    names: list[str]
    masks: str
    parts: dict[str, list[str]] = {}


class ObservationRecord(Loose):
    """The observation: ``arrays`` (.npz: rgb (H, W, 3) uint8, depth (H, W) float32 m), ``rgb_png``, and
    the client's ``objects`` when it sent them."""

    arrays: str
    rgb_png: str
    intrinsics: dict[str, Any]
    T_world_camera: list[list[float]] | None = None
    objects: GivenObjects | None = None


class TruthObject(Loose):
    instance_id: int
    name: str
    parts: list[str]
    part_ids: list[int]


class SceneTruthRecord(Loose):
    """The scene kit's truth for oracle backends: ``labels`` (.npz instance, part (H, W) int32), ``meshes``
    (.npz v{k} (V, 3) camera frame m, f{k} (F, 3), p{k} (F,) part index) for ``objects[k]``."""

    labels: str
    meshes: str
    objects: list[TruthObject]


class ObserveOut(StageOut):
    stage: ClassVar[str] = "observe"
    observation: ObservationRecord
    instruction: str
    answer_key: dict[str, Any]
    truth: SceneTruthRecord


# ------------------------------------------------------------------------------------------ reasoner
class EnumerateOut(StageOut):
    stage: ClassVar[str] = "enumerate"
    names: list[str]
    backend: str


class ListPartsOut(StageOut):
    stage: ClassVar[str] = "list_parts"
    parts: list[str]


class SelectionRecord(Loose):
    target: str
    target_part: str
    tool: str
    grasp_part: str
    function_part: str
    task_type: str
    reasoning: str = ""


class SelectOut(StageOut):
    stage: ClassVar[str] = "select"
    selection: SelectionRecord
    instruction: str
    backend: str
    warnings: list[str] = []


# ------------------------------------------------------------------------------------------ segmenter
class ObjectEntry(Loose):
    score: float
    pixels: int
    box: list[int] = Field(..., description="x0, y0, x1, y1 pixels (exclusive)")
    rle: dict[str, Any]


class FallbackCounts(Loose):
    fired: int = 0
    recovered: int = 0


class SegmentObjectsOut(StageOut):
    """``masks``: .npz ``masks`` (N, H, W) bool, in ``order``."""

    stage: ClassVar[str] = "segment_objects"
    order: list[str]
    objects: dict[str, ObjectEntry]
    masks: str
    backend: str
    fallback: FallbackCounts
    warnings: list[str] = []


class PartMasks(Loose):
    """One region's masks in its object's views: ``masks`` .npz (K, H, W) bool."""

    role: str
    object: str
    part: str
    masks: str
    views_with_mask: int


class SegmentPartsOut(StageOut):
    stage: ClassVar[str] = "segment_parts"
    regions: dict[str, PartMasks]
    backend: str
    fallback: FallbackCounts
    warnings: list[str] = []
    notes: dict[str, str] = Field({}, description="geometric part segmenter: how each object was read")


# ------------------------------------------------------------------------------------------ reconstructor
class ReconstructOut(StageOut):
    """``mesh``: .npz vertices (V, 3) camera frame m, faces (F, 3)."""

    stage: ClassVar[str] = "reconstruct"
    object: str
    mesh: str
    backend: str
    metadata: dict[str, Any] = {}
    faces: int


# ------------------------------------------------------------------------------------------ grounder
class RegisterOut(StageOut):
    """The registered mesh (camera frame) and its K views: ``views`` .npz rgb, depth, triangle, bary,
    poses (K, 4, 4) T_camera_view; ``intrinsics`` of the views."""

    stage: ClassVar[str] = "register"
    object: str
    registration: dict[str, Any]
    mesh: str
    mesh_ply: str
    mesh_glb: str
    mesh_ply_world: str | None = None
    mesh_glb_world: str | None = None
    views: str
    poses: list[list[list[float]]]
    intrinsics: dict[str, Any]
    warnings: list[str] = []


class FuseOut(StageOut):
    """One region: summary + ``data`` (.npz points, normals, triangle_ids[, points_world, normals_world])."""

    stage: ClassVar[str] = "fuse"
    object: str
    part: str
    points: int
    area_m2: float
    centroid_camera: list[float]
    obb_camera: dict[str, Any]
    mean_normal_camera: list[float]
    stats: dict[str, Any] = {}
    data: str
    ply_camera: str
    centroid_world: list[float] | None = None
    obb_world: dict[str, Any] | None = None
    mean_normal_world: list[float] | None = None
    ply_world: str | None = None


# ------------------------------------------------------------------------------------------ planner
class FeasibilityOut(StageOut):
    """The chosen tool checked against its geometry and the robot before planning. ``feasible`` None: not
    checked (no camera pose, or a task type without key poses). ``code`` is machine-readable
    (``no_grasp``, ``no_antipodal_pair``, ``unreachable``, ``function_geometry``), ``reason`` a sentence."""

    stage: ClassVar[str] = "feasibility"
    feasible: bool | None
    code: str | None = None
    reason: str | None = None
    checks: dict[str, Any] = {}
    grasps: str | None = Field(None, description="artifact: the ranked grasps sampled (planner reuses)")
    warnings: list[str] = []


class PlanOut(StageOut):
    stage: ClassVar[str] = "plan"
    plan: dict[str, Any] | None
    warnings: list[str] = []


class SimulateOut(StageOut):
    """The plan executed in physics: ``simulation`` is the episode record (success, flags, measures,
    execution, mode, thresholds) or why it could not run."""

    stage: ClassVar[str] = "simulate"
    simulation: dict[str, Any]
    warnings: list[str] = []


OUTPUTS: tuple[type[StageOut], ...] = (
    ObserveOut,
    EnumerateOut,
    SegmentObjectsOut,
    ListPartsOut,
    SelectOut,
    ReconstructOut,
    RegisterOut,
    SegmentPartsOut,
    FuseOut,
    PlanOut,
    SimulateOut,
)


def attempt_failure(state: State) -> dict[str, Any] | None:
    """Why ``state``'s attempt of the closed loop failed — its feasibility check or its motion plan — as
    ``{"stage", "code", "reason"}``, or None."""
    p = PlanOut.maybe(state)
    if p is not None and p.plan is not None and p.plan.get("success"):
        return None  # planned: the planner's search has the last word over the cheap check
    f = FeasibilityOut.maybe(state)
    if f is not None and f.feasible is False:
        return {"stage": "feasibility", "code": f.code, "reason": f.reason}
    if p is not None and p.plan is not None:
        return {"stage": "plan", "code": "no_motion_plan", "reason": p.plan.get("failure")}
    return None


def previous_attempts(state: State) -> list[tuple[State, dict[str, Any]]]:
    """Earlier attempts that failed: (their state, :func:`attempt_failure`), attempt 1 first."""
    out = []
    for st in state.attempt_states()[:-1]:
        why = attempt_failure(st)
        if why is not None and st.has("select"):
            out.append((st, why))
    return out


def earlier_output(state: State, stage: str, item: str, match: dict[str, Any]) -> dict[str, Any] | None:
    """The latest earlier attempt's stored output of ``stage``/``item`` whose fields equal ``match`` (e.g.
    the same object reconstructed from the same observation), or None: a re-selection that keeps the
    target (or the tool) reuses its mesh and views instead of rebuilding them."""
    for outputs in reversed(state.previous()):
        out = outputs.get(f"{stage}/{item}")
        if isinstance(out, dict) and all(out.get(k) == v for k, v in match.items()):
            return out
    return None
