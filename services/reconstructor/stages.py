"""The reconstructor service's stage: one mesh per role (tool, target), in parallel, in the camera frame.
A thin shell over the :class:`~services.reconstructor.backends.base.ReconstructorBackend` the request or the
settings name."""

from __future__ import annotations

from services.common.observation import load_observation
from services.common.stage_io import ReconstructOut, SelectOut, State, earlier_output
from services.reconstructor.backends.base import ReconstructorBackend
from services.reconstructor.config import ReconstructorSettings


def _backend(ctx, cfg: ReconstructorSettings, name: str) -> ReconstructorBackend:
    """The loaded backend ``name`` (once per process)."""
    return ctx.cached(f"reconstructor:{name}:{cfg.model_dump_json()}", lambda: cfg.build(name))


def warm(ctx) -> str:
    """Load the server's default backend at worker start; returns its label."""
    cfg = ReconstructorSettings()
    _backend(ctx, cfg, cfg.backend)
    return cfg.backend


def capabilities() -> dict[str, bool]:
    """``reconstruct_images``: the default backend reconstructs uploaded images (the oracle cannot);
    ``reconstructor_<name>``: a request's ``options.reconstructor = name`` can be served."""
    cfg = ReconstructorSettings()
    return {
        "reconstruct_images": bool(cfg.backend_class(cfg.backend).serves_images),
        # which backends a request may name here (sam3d needs its local checkpoints configured)
        "reconstructor_classical": True,
        "reconstructor_oracle": True,
        "reconstructor_sam3d": cfg.backend == "sam3d" or cfg.sam3d_config is not None,
    }


def reconstruct(ctx, state: State, item: str | None) -> dict:
    """``item`` = "tool" | "target" → mesh artifact (vertices (V, 3) m camera frame, faces (F, 3))."""
    name = getattr(SelectOut.of(state).selection, item)
    if (same := earlier_output(state, "reconstruct", item, {"object": name})) is not None:
        return same  # the closed loop re-selected: this object's mesh is already built
    obs = load_observation(ctx.artifacts, state)
    cfg = ReconstructorSettings()
    recon = _backend(ctx, cfg, state.options.get("reconstructor") or cfg.backend).for_observation(obs)
    seed = state.seed
    rec = recon.reconstruct(obs.rgb, obs.points, obs.mask(name), obs.intrinsics, seed=seed)
    return ReconstructOut(
        object=name,
        mesh=ctx.artifacts.put_arrays(vertices=rec.vertices, faces=rec.faces),
        backend=rec.backend,
        metadata={k: v for k, v in rec.metadata.items() if k != "perturbation"},
        faces=len(rec.faces),
    ).dump()
