"""OpenAPI fragments the routes share: error responses and the two request bodies FastAPI cannot infer
(a grounding request as JSON or multipart; an archive upload)."""

from __future__ import annotations

from services.common.schemas import ErrorOut

ERRORS = {
    401: {"model": ErrorOut, "description": "missing or wrong API key"},
    413: {"model": ErrorOut, "description": "request body too large"},
    422: {"model": ErrorOut, "description": "invalid request (the message names the field)"},
    429: {"model": ErrorOut, "description": "rate limit (Retry-After)"},
    501: {"model": ErrorOut, "description": "needs backends this server does not have configured"},
    503: {"model": ErrorOut, "description": "queue full or broker unavailable (Retry-After)"},
}
NOT_FOUND = {404: {"model": ErrorOut}, 401: ERRORS[401]}

GROUND_BODY = {
    "requestBody": {
        "required": True,
        "content": {
            "application/json": {"schema": {"$ref": "#/components/schemas/GroundRequest"}},
            "multipart/form-data": {
                "schema": {
                    "type": "object",
                    "required": ["rgb", "depth", "intrinsics", "instruction"],
                    "properties": {
                        "rgb": {"type": "string", "format": "binary", "description": "PNG or JPEG"},
                        "depth": {
                            "type": "string",
                            "format": "binary",
                            "description": "16-bit PNG mm or .npy m, registered to the colour image "
                            "(pixel (u, v) of both sees the same point)",
                        },
                        "intrinsics": {
                            "type": "string",
                            "description": "JSON {fx, fy, cx, cy, width, height} or {K: 3×3, width, height}",
                        },
                        "instruction": {"type": "string"},
                        "T_world_camera": {
                            "type": "string",
                            "description": "JSON 4×4, row-major: the camera's pose in the robot's base frame",
                        },
                        "task_type": {"type": "string"},
                        "robot": {
                            "type": "string",
                            "description": "JSON RobotIn (start joints, table height)",
                        },
                        "objects": {"type": "string", "description": "JSON list of ObjectIn (names, masks)"},
                        "options": {"type": "string", "description": "JSON GroundOptions"},
                    },
                }
            },
        },
    }
}

ARCHIVE_BODY = {
    "requestBody": {
        "required": True,
        "content": {
            "multipart/form-data": {
                "schema": {
                    "type": "object",
                    "required": ["archive"],
                    "properties": {
                        "archive": {
                            "type": "string",
                            "format": "binary",
                            "description": ".tar, .tar.gz or .zip",
                        },
                        "options": {
                            "type": "string",
                            "description": "JSON GroundOptions for every item",
                        },
                    },
                }
            }
        },
    }
}
