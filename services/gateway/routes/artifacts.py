"""``GET /v1/artifacts/{id}``: meshes, region clouds, arrays and images by content id."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException
from fastapi.responses import FileResponse

from services.common.artifacts import ArtifactNotFoundError
from services.common.errors import InvalidInputError
from services.common.schemas import ErrorOut
from services.gateway.deps import ApiKey, GatewayDep

router = APIRouter(tags=["artifacts"])
EXTENSIONS = {
    "application/x-ply": "ply",
    "model/gltf-binary": "glb",
    "image/png": "png",
    "application/x-npz": "npz",
}


@router.get(
    "/v1/artifacts/{artifact_id}",
    responses={200: {"content": {"application/octet-stream": {}}}, 404: {"model": ErrorOut}},
)
def artifact(artifact_id: str, gw: GatewayDep, key: ApiKey):
    """An artifact by id: meshes (PLY, GLB), region point clouds (PLY) and arrays (.npz), images (PNG)."""
    if not gw.owns_artifact(key, artifact_id):
        raise HTTPException(404, f"no artifact {artifact_id!r}")
    try:
        path = gw.artifacts.path(artifact_id)
        kind = path.with_suffix(".type")
        media = kind.read_text() if kind.exists() else None
    except (ArtifactNotFoundError, InvalidInputError):
        raise HTTPException(
            404, f"no artifact {artifact_id!r} (never stored, or removed by retention)"
        ) from None
    name = f"{artifact_id[:16]}.{EXTENSIONS.get(media or '', 'bin')}"
    return FileResponse(path, media_type=media or "application/octet-stream", filename=name)
