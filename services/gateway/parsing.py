"""Request parsing: a grounding request as JSON (base64 images) or multipart (files + text fields) becomes
the job's record, with its images decoded, checked and stored as artifacts. Every error is a 4xx naming
the field (``inputs.py`` decodes the images)."""

from __future__ import annotations

import json
import re
from typing import Any

from fastapi import HTTPException, Request
from fastapi.concurrency import run_in_threadpool
from pydantic import ValidationError

from services.common.camera import Intrinsics
from services.common.errors import InvalidInputError
from services.common.images import png_bytes
from services.common.schemas import GroundFields, GroundRequest
from services.common.vocab import SCENE_TASKS
from services.gateway import inputs
from services.gateway.runtime import Gateway, unavailable

MAX_JSON_DEPTH = 64


def errors(exc: ValidationError) -> str:
    """A pydantic error as one line: ``field.path: message; …``."""
    return "; ".join(f"{'.'.join(str(p) for p in e['loc']) or 'body'}: {e['msg']}" for e in exc.errors())


async def parse_ground(request: Request, gw: Gateway) -> dict:
    """JSON (base64 images) or multipart (files rgb/depth + fields) → the job's record."""
    ctype = request.headers.get("content-type", "")
    if ctype.startswith("multipart/form-data"):
        return await run_in_threadpool(multipart, await request.form(), gw)
    body = loads(await request.body(), "body")
    try:
        req = GroundRequest.model_validate(body)
    except ValidationError as exc:
        raise HTTPException(422, errors(exc)) from None
    return await run_in_threadpool(normalise, req, gw)


def normalise(req: GroundRequest, gw: Gateway) -> dict:
    """Validated request → the job's record (images become artifacts). Raises HTTPException 4xx/501."""
    rec = req.record()
    if req.scene is not None:
        if req.scene.task not in SCENE_TASKS:
            raise HTTPException(
                422, f"scene.task: unknown task {req.scene.task!r} (one of {', '.join(SCENE_TASKS)})"
            )
        return rec
    obs = req.observation
    max_px = gw.settings.max_pixels
    try:
        rgb = inputs.decode_rgb(inputs.b64("rgb", obs.rgb), max_px)
        depth = inputs.decode_depth(inputs.b64("depth", obs.depth), max_px)
        pose = inputs.check_observation(rgb, depth, obs.intrinsics, obs.T_world_camera)
        masks = None if obs.objects is None else inputs.check_objects(obs.objects, rgb, depth, max_px)
    except InvalidInputError as exc:
        raise HTTPException(422, f"observation.{exc}") from None
    return store_observation(gw, rec, rgb, depth, obs.intrinsics.model_dump(), pose, obs.objects, masks)


def multipart(form: Any, gw: Gateway) -> dict:
    """Files ``rgb``, ``depth`` and text fields → the job's record."""
    try:
        intr = Intrinsics(**(form_json(form, "intrinsics", True) or {}))
        given = form_json(form, "objects")
        objects = None if given is None else objects_adapter().validate_python(given)
        fields = GroundFields(
            instruction=form_text(form, "instruction", True),
            task_type=form_text(form, "task_type"),
            options=form_json(form, "options") or {},
            robot=form_json(form, "robot"),
        )
    except (ValidationError, TypeError) as exc:
        raise HTTPException(422, errors(exc) if isinstance(exc, ValidationError) else str(exc)) from None
    max_px = gw.settings.max_pixels
    try:
        rgb = inputs.decode_rgb(form_file(form, "rgb"), max_px)
        depth = inputs.decode_depth(form_file(form, "depth"), max_px)
        pose = inputs.check_observation(rgb, depth, intr, form_json(form, "T_world_camera"))
        masks = None if objects is None else inputs.check_objects(objects, rgb, depth, max_px)
    except InvalidInputError as exc:
        raise HTTPException(422, str(exc)) from None
    return store_observation(gw, fields.record(), rgb, depth, intr.model_dump(), pose, objects, masks)


def objects_adapter():
    """The multipart ``objects`` field: the JSON list ``observation.objects`` takes."""
    from pydantic import TypeAdapter

    from services.common.schemas import ObjectsField

    return TypeAdapter(ObjectsField)


def store_observation(
    gw: Gateway, rec: dict, rgb, depth, intrinsics: dict, pose, objects=None, masks=None
) -> dict:
    """Check the services can serve images, store them as artifacts and add them to the record. With the
    client's ``objects`` (and their decoded ``masks`` (N, H, W)) no object naming or segmentation is needed."""
    if rec["options"].get("reconstructor") == "oracle":
        raise HTTPException(422, "options.reconstructor: oracle needs a scene-kit scene")
    if (rec.get("robot") or {}).get("table") == "estimate" and pose is None:
        raise HTTPException(
            422, "robot.table: 'estimate' needs T_world_camera (the table is found in the base frame)"
        )
    if objects is None:
        gw.check_images()
    try:
        arrays = gw.artifacts.put_arrays(rgb=rgb, depth=depth)
        given = None
        if objects is not None:
            given = {
                "names": [o.name for o in objects],
                "parts": {o.name: o.parts for o in objects if o.parts is not None},
                "masks": gw.artifacts.put_arrays(masks=masks),
            }
    except OSError as exc:
        raise unavailable("artifact store", exc) from None
    rec["observation"] = {
        "arrays": arrays,
        "rgb_png": gw.put_artifact(png_bytes(rgb), "image/png"),
        "intrinsics": intrinsics,
        "T_world_camera": None if pose is None else pose.tolist(),
        "objects": given,
    }
    return rec


def form_text(form: Any, name: str, required: bool = False) -> str | None:
    v = form.get(name)
    if v is None or (isinstance(v, str) and not v.strip()):
        if required:
            raise HTTPException(422, f"{name}: required")
        return None
    if not isinstance(v, str):
        raise HTTPException(422, f"{name}: must be a text field")
    return v


def loads(data: bytes | str, field: str) -> Any:
    """JSON with bounded nesting and number size: 422 naming ``field`` for anything else (Python's parser
    refuses integers over 4300 digits with ValueError and recurses on nesting, so both are checked)."""
    try:
        text = data.decode("utf-8") if isinstance(data, bytes | bytearray) else data
        depth = _max_depth(text)
        if depth > MAX_JSON_DEPTH:
            raise HTTPException(422, f"{field}: JSON nested {depth} deep, at most {MAX_JSON_DEPTH}")
        return json.loads(text)
    except (json.JSONDecodeError, UnicodeDecodeError):
        raise HTTPException(422, f"{field}: not valid JSON (or send multipart/form-data)") from None
    except (ValueError, RecursionError) as exc:  # an integer of more than 4300 digits, and the like
        raise HTTPException(422, f"{field}: {exc}") from None


_STRING = re.compile(r'"[^"\\]*(?:\\.[^"\\]*)*"')


def _max_depth(text: str) -> int:
    """Bracket nesting depth outside strings, in C speed (strings removed by a regex, then a cumulative sum
    of openers minus closers)."""
    import numpy as np

    b = np.frombuffer(_STRING.sub("", text).encode("utf-8", "replace"), dtype=np.uint8)
    step = np.isin(b, (91, 123)).astype(np.int64) - np.isin(b, (93, 125)).astype(np.int64)
    return int(np.cumsum(step).max(initial=0))


def form_json(form: Any, name: str, required: bool = False) -> Any:
    v = form_text(form, name, required)
    if v is None:
        return None
    return loads(v, name)


def form_file(form: Any, name: str) -> bytes:
    f = form.get(name)
    if f is None or isinstance(f, str):
        raise HTTPException(422, f"{name}: required file")
    return f.file.read()
