"""FastAPI dependencies over ``app.state``: the gateway runtime and the caller's API key."""

from __future__ import annotations

import hashlib
from typing import Annotated

from fastapi import Depends, HTTPException, Request

from services.gateway.runtime import Gateway


def gateway(request: Request) -> Gateway:
    return request.app.state.gateway


GatewayDep = Annotated[Gateway, Depends(gateway)]


def api_key(request: Request, gw: GatewayDep) -> str:
    """The caller's key id (a hash, never the key): ``anonymous`` without auth; 401 for a wrong key."""
    keys = gw.settings.keys
    if not keys:
        return "anonymous"
    auth = request.headers.get("authorization", "")
    token = auth[7:].strip() if auth.lower().startswith("bearer ") else ""
    if token not in keys:
        raise HTTPException(401, "missing or invalid API key", headers={"WWW-Authenticate": "Bearer"})
    return hashlib.sha256(token.encode()).hexdigest()[:16]


ApiKey = Annotated[str, Depends(api_key)]
