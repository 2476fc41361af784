"""The reconstructor service's stage: one mesh per role (tool, target), in parallel, in the camera frame."""

from __future__ import annotations

import numpy as np

from services.common.errors import InvalidInputError
from services.common.observation import load_observation, truth
from services.reconstructor.config import ReconstructorSettings


def _backend(ctx, cfg: ReconstructorSettings, name: str):
    """The loaded backend ``name`` (once per process)."""
    return ctx.cached(f"reconstructor:{name}", lambda: cfg.build(name))


def warm(ctx) -> str:
    """Load the server's default backend at worker start; returns its label."""
    cfg = ReconstructorSettings()
    _backend(ctx, cfg, cfg.backend)
    return cfg.backend


def _oracle(ctx, state, cfg: ReconstructorSettings):
    from services.reconstructor.backends.oracle import OracleReconstructor

    t = truth(state)
    if t is None:
        raise InvalidInputError("options.reconstructor", "the oracle reconstructor needs a scene-kit scene")
    m = ctx.artifacts.get_arrays(t["meshes"])
    inst = ctx.artifacts.get_arrays(t["labels"])["instance"]
    objects = {
        o["instance_id"]: (m[f"v{k}"], m[f"f{k}"], m[f"p{k}"], o["parts"], np.eye(4))
        for k, o in enumerate(t["objects"])
    }
    # Meshes are stored in the camera frame, so the oracle's world is the camera (T_world_camera = I).
    return OracleReconstructor(objects, inst, np.eye(4), cfg.oracle_max_rot_deg, cfg.oracle_max_trans)


def reconstruct(ctx, state, item: str | None) -> dict:
    """``item`` = "tool" | "target" → mesh artifact (vertices (V, 3) m camera frame, faces (F, 3))."""
    from services.common.geometry import point_map

    sel = state.out("select")["selection"]
    name = sel[item]
    seg = state.out("segment_objects")
    mask = ctx.artifacts.get_arrays(seg["masks"])["masks"][seg["order"].index(name)]
    obs = load_observation(ctx.artifacts, state)
    cfg = ReconstructorSettings()
    which = state.options.get("reconstructor") or cfg.backend
    recon = _oracle(ctx, state, cfg) if which == "oracle" else _backend(ctx, cfg, which)
    seed = int(state.options.get("seed", 0))
    rec = recon.reconstruct(obs.rgb, point_map(obs.depth, obs.intrinsics), mask, obs.intrinsics, seed=seed)
    return {
        "object": name,
        "mesh": ctx.artifacts.put_arrays(vertices=rec.vertices, faces=rec.faces),
        "backend": rec.backend,
        "metadata": {k: v for k, v in rec.metadata.items() if k != "perturbation"},
        "faces": len(rec.faces),
    }
