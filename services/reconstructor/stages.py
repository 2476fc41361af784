"""The reconstructor service's stage: one mesh per role (tool, target), in parallel, in the camera frame."""

from __future__ import annotations

import numpy as np

from services.common.errors import InvalidInputError
from services.common.observation import load_observation, truth
from services.reconstructor.config import ReconstructorSettings


def backend_name(state) -> str:
    return state.options.get("reconstructor") or ReconstructorSettings().backend


def warm(ctx) -> None:
    cfg = ReconstructorSettings()
    ctx.cached(f"reconstructor:{cfg.backend}", lambda: cfg.build(cfg.backend))


def _oracle(ctx, state, T_wc: np.ndarray | None):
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
    cfg = ReconstructorSettings()
    # Meshes are stored in the camera frame, so the oracle's world is the camera (T_world_camera = I).
    return OracleReconstructor(objects, inst, np.eye(4), cfg.oracle_max_rot_deg, cfg.oracle_max_trans)


def reconstruct(ctx, state, item: str | None) -> dict:
    """``item`` = "tool" | "target" → mesh artifact (vertices (V, 3) m camera frame, faces (F, 3))."""
    from services.grounder.pointmap import point_map

    sel = state.out("select")["selection"]
    name = sel[item]
    seg = state.out("segment_objects")
    mask = ctx.artifacts.get_arrays(seg["masks"])["masks"][seg["order"].index(name)]
    obs = load_observation(ctx.artifacts, state)
    which = backend_name(state)
    cfg = ReconstructorSettings()
    recon = (
        _oracle(ctx, state, obs.T_world_camera)
        if which == "oracle"
        else ctx.cached(f"reconstructor:{which}", lambda: cfg.build(which))
    )
    seed = int(state.options.get("seed", 0))
    rec = recon.reconstruct(obs.rgb, point_map(obs.depth, obs.intrinsics), mask, obs.intrinsics, seed=seed)
    return {
        "object": name,
        "mesh": ctx.artifacts.put_arrays(vertices=rec.vertices, faces=rec.faces),
        "backend": rec.backend,
        "metadata": {k: v for k, v in rec.metadata.items() if k != "perturbation"},
        "faces": len(rec.faces),
    }
