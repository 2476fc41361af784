"""The reasoner Protocol: the paper's stages 1, 3 and 4 (name the objects, list an object's parts, select the
tool, target and parts) over one observation."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

from services.common.observation import Observation
from services.reasoner.parsing import Rejected, Selection


class Reasoner(Protocol):
    """``label`` names the backend in results; ``objects_label`` names what named the objects (a VLM, or
    the scene's labels for the knowledge reasoner). Every answer is validated before it is returned; a
    backend that cannot serve a request raises ``InvalidInputError`` naming the field."""

    label: str
    objects_label: str

    def enumerate_objects(self, obs: Observation, seed: int | None = None) -> list[str]:
        """Names of the objects in the observation (unique, in a stable order). ``seed`` (every method):
        the request's ``options.seed``, which picks a sampling VLM's answer (a deterministic backend
        ignores it)."""
        ...

    def list_parts(self, obs: Observation, name: str, seed: int | None = None) -> list[str]:
        """Part names of object ``name`` (its mask is ``obs.mask(name)``)."""
        ...

    def warm(self) -> None:
        """Load whatever loads lazily (called once at worker start)."""
        ...

    def select(
        self,
        obs: Observation,
        instruction: str,
        parts: dict[str, list[str]],
        rejected: Sequence[Rejected] = (),
        task_type: str | None = None,
        seed: int | None = None,
    ) -> Selection:
        """Tool, target and parts for ``instruction`` among the candidates ``parts`` (name → part names),
        never one of the ``rejected`` choices of earlier attempts (the closed loop feeds their reasons).
        ``task_type``: the client's task (one of ``KNOWN_TASKS``), else the instruction says it."""
        ...
