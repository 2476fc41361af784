"""Wire schemas shared by the gateway, the CLI and clients (pydantic; no torch)."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field


class SceneRef(BaseModel):
    """A scene-kit scene, sampled deterministically on the server."""

    model_config = ConfigDict(extra="forbid")

    task: str = Field(
        ..., min_length=1, max_length=32, description="task type, e.g. pound, cut, lift, sweep, pour"
    )
    seed: int = Field(0, ge=0, le=2**31 - 1)
    occlusion: float = Field(0.0, ge=0.0, le=0.9)


class GroundOptions(BaseModel):
    model_config = ConfigDict(extra="forbid")

    reconstructor: Literal["classical", "oracle"] = "classical"
    n_views: int = Field(8, ge=1, le=32)
    plan: bool = True


class GroundRequest(BaseModel):
    """Ground an instruction. In embedded mode (no broker, no models configured) only scene-kit scenes can be
    grounded: the embedded default segments objects from the scene's labels."""

    model_config = ConfigDict(extra="forbid")

    scene: SceneRef | None = None
    images: dict | None = Field(
        None, description="rgb / depth / intrinsics for real observations (needs models)"
    )
    options: GroundOptions = GroundOptions()


class SelectionOut(BaseModel):
    target: str
    target_part: str
    tool: str
    grasp_part: str
    function_part: str
    task_type: str
    reasoning: str


class GroundResponse(BaseModel):
    """The grounding result: selection, regions (world frame), registration, optional plan, timings (s),
    backends used and warnings."""

    instruction: str
    selection: SelectionOut
    regions: dict
    registration: dict
    plan: dict | None = None
    timings: dict[str, float]
    backends: dict[str, str]
    warnings: list[str]


class Health(BaseModel):
    status: Literal["ok"] = "ok"


class Readiness(BaseModel):
    ready: bool
    mode: Literal["embedded", "celery"]
    broker: str | None = None
    detail: str = ""
