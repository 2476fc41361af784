"""A small Python client for the GROW² gateway: numpy arrays in, typed results out (httpx + Pillow; no torch).

from services.client import Grow2Client
c = Grow2Client("http://gpu-server:8000", api_key="...")
job = c.ground(rgb, depth, intrinsics, "cut the cake", T_world_camera=T)   # JobOut with .result
pts = c.region_points(job.result.regions["tool_grasp"], frame="world")  # (N, 3) metres
"""

from __future__ import annotations

import base64
import io
import json
import re
import time
from collections.abc import Iterator
from typing import Any

import httpx
import numpy as np

from services.common.errors import Grow2Error
from services.common.images import png_bytes
from services.common.schemas import BatchOut, EventOut, JobOut, RegionOut
from services.common.vocab import FINAL


class ClientError(Grow2Error, RuntimeError):
    """The server refused a request (status and its message) or a job ended without a result. Part of the
    project's one error hierarchy: ``except Grow2Error`` catches it with every other error of the service."""

    def __init__(self, message: str, status: int | None = None) -> None:
        self.status = status
        super().__init__(message)


def encode_rgb(rgb: np.ndarray) -> bytes:
    """(H, W, 3) uint8 → PNG bytes."""
    return png_bytes(np.asarray(rgb, dtype=np.uint8))


def encode_mask(mask: np.ndarray) -> str:
    """(H, W) bool (non-zero = object) → base64 PNG, as ``observation.objects[].mask`` takes it."""
    return base64.b64encode(png_bytes((np.asarray(mask) != 0).astype(np.uint8) * 255)).decode()


def encode_depth(depth: np.ndarray) -> bytes:
    """(H, W) depth: uint16 mm → 16-bit PNG; floats (m) → ``.npy``."""
    d = np.asarray(depth)
    if d.dtype == np.uint16:
        return png_bytes(d)
    buf = io.BytesIO()
    np.save(buf, d.astype(np.float32), allow_pickle=False)
    return buf.getvalue()


class _Reach(httpx.BaseTransport):
    """Turns a failure to reach the server (refused, unresolvable, timed out) into one ``ClientError``
    sentence: ``cannot reach http://host:port: connection refused``."""

    def __init__(self, inner: httpx.BaseTransport) -> None:
        self.inner = inner

    def handle_request(self, request: httpx.Request) -> httpx.Response:
        try:
            return self.inner.handle_request(request)
        except httpx.TransportError as exc:
            u = request.url
            where = f"{u.scheme}://{u.host}" + (f":{u.port}" if u.port else "")
            why = re.sub(r"^\[Errno -?\d+\] ", "", str(exc) or type(exc).__name__).strip().lower()
            raise ClientError(f"cannot reach {where}: {why or type(exc).__name__}") from None

    def close(self) -> None:
        self.inner.close()


class Grow2Client:
    def __init__(
        self,
        base_url: str = "http://127.0.0.1:8000",
        api_key: str | None = None,
        timeout: float = 120.0,
        http: httpx.Client | None = None,
    ) -> None:
        """``http``: an existing client to use instead (e.g. FastAPI's TestClient for an in-process gateway)."""
        headers = {"Authorization": f"Bearer {api_key}"} if api_key else {}
        self.http = http or httpx.Client(
            base_url=base_url.rstrip("/"),
            headers=headers,
            timeout=timeout,
            transport=_Reach(httpx.HTTPTransport()),
        )
        if http is not None and api_key:
            self.http.headers.update(headers)

    def close(self) -> None:
        self.http.close()

    def __enter__(self) -> Grow2Client:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _check(self, r: httpx.Response) -> httpx.Response:
        if r.status_code >= 400:
            try:
                detail = r.json().get("detail")
            except (json.JSONDecodeError, ValueError, AttributeError):
                detail = r.text
            raise ClientError(f"HTTP {r.status_code}: {detail}", r.status_code)
        return r

    @staticmethod
    def observation_body(
        rgb: np.ndarray,
        depth: np.ndarray,
        intrinsics: dict,
        instruction: str,
        T_world_camera: np.ndarray | None = None,
        task_type: str | None = None,
        robot: dict | None = None,
        objects: list[dict] | None = None,
        **options: Any,
    ) -> dict:
        """The JSON body for an RGB-D observation (images as base64). ``T_world_camera`` (4, 4): the camera in
        the robot's base frame; ``robot``: ``{joints: [7 rad], gripper_width: m, table: z m or 'estimate'}``;
        ``objects``: your detector's ``{name, mask, parts?}`` (mask: (H, W) bool array, or base64 PNG / RLE)."""
        obs = {
            "rgb": base64.b64encode(encode_rgb(rgb)).decode(),
            "depth": base64.b64encode(encode_depth(depth)).decode(),
            "intrinsics": dict(intrinsics),
            "T_world_camera": None if T_world_camera is None else np.asarray(T_world_camera).tolist(),
        }
        if objects is not None:
            obs["objects"] = [
                {**o, "mask": encode_mask(o["mask"]) if isinstance(o["mask"], np.ndarray) else o["mask"]}
                for o in objects
            ]
        body = {
            "observation": obs,
            "instruction": instruction,
            "task_type": task_type,
            "options": options,
        }
        if robot is not None:
            body["robot"] = dict(robot)
        return body

    def submit(self, body: dict) -> JobOut:
        """POST /v1/jobs (returns at once)."""
        return JobOut.model_validate(self._check(self.http.post("/v1/jobs", json=body)).json())

    def job(self, job_id: str) -> JobOut:
        return JobOut.model_validate(self._check(self.http.get(f"/v1/jobs/{job_id}")).json())

    def cancel(self, job_id: str) -> JobOut:
        return JobOut.model_validate(self._check(self.http.delete(f"/v1/jobs/{job_id}")).json())

    def events(self, job_id: str, after: int = 0) -> Iterator[EventOut]:
        """Server-sent events of a job until its final status."""
        with self.http.stream("GET", f"/v1/jobs/{job_id}/events", params={"after": after}, timeout=None) as r:
            self._check(r)
            for line in r.iter_lines():
                if line.startswith("data: "):
                    yield EventOut.model_validate_json(line[6:])

    def wait(self, job_id: str, timeout: float = 600.0, poll: float = 0.2) -> JobOut:
        """Poll until the job ends; raises ClientError if it failed or was cancelled."""
        deadline = time.monotonic() + timeout
        while True:
            job = self.job(job_id)
            if job.status in FINAL:
                if job.status != "succeeded":
                    raise ClientError(f"job {job_id} {job.status}: {job.error}")
                return job
            if time.monotonic() > deadline:
                raise ClientError(f"job {job_id} still {job.status} after {timeout} s")
            time.sleep(poll)

    def _ground(self, body: dict, wait: float) -> JobOut:
        r = self._check(self.http.post("/v1/ground", json=body, params={"wait": wait}))
        job = JobOut.model_validate(r.json())
        if job.status not in FINAL:
            job = self.wait(job.id)
        if job.status != "succeeded":
            raise ClientError(f"job {job.id} {job.status}: {job.error}")
        return job

    def ground(
        self,
        rgb: np.ndarray,
        depth: np.ndarray,
        intrinsics: dict,
        instruction: str,
        T_world_camera: np.ndarray | None = None,
        task_type: str | None = None,
        wait: float = 60.0,
        robot: dict | None = None,
        objects: list[dict] | None = None,
        **options: Any,
    ) -> JobOut:
        """Ground an instruction on one RGB-D image (depth uint16 mm or float m, registered to the colour
        image); blocks until the result. ``robot``, ``objects``: see ``observation_body``."""
        body = self.observation_body(
            rgb, depth, intrinsics, instruction, T_world_camera, task_type, robot, objects, **options
        )
        return self._ground(body, wait)

    def ground_scene(
        self, task: str, seed: int = 0, occlusion: float = 0.0, wait: float = 60.0, **options: Any
    ) -> JobOut:
        """Ground a scene-kit scene sampled on the server (the embedded default's input)."""
        body = {"scene": {"task": task, "seed": seed, "occlusion": occlusion}, "options": options}
        return self._ground(body, wait)

    def view(self, job_id: str) -> str:
        """The job viewer page (self-contained HTML) of a succeeded job."""
        return self._check(self.http.get(f"/v1/jobs/{job_id}/view")).text

    def recording(self, job_id: str) -> bytes:
        """The job as a Rerun recording (``.rrd`` bytes; the gateway needs ``grow2[rerun]``)."""
        return self._check(self.http.get(f"/v1/jobs/{job_id}/rerun")).content

    def artifact(self, artifact_id: str) -> bytes:
        return self._check(self.http.get(f"/v1/artifacts/{artifact_id}")).content

    def region_points(self, region: RegionOut, frame: str = "camera") -> np.ndarray:
        """All points of a region, (N, 3) metres, in the camera or world frame (from its .npz artifact)."""
        with np.load(io.BytesIO(self.artifact(region.artifacts["data"])), allow_pickle=False) as z:
            return z["points" if frame == "camera" else "points_world"]

    def batch(self, bodies: list[dict]) -> BatchOut:
        return BatchOut.model_validate(
            self._check(self.http.post("/v1/batches", json={"requests": bodies})).json()
        )

    def batch_status(self, batch_id: str) -> BatchOut:
        return BatchOut.model_validate(self._check(self.http.get(f"/v1/batches/{batch_id}")).json())
