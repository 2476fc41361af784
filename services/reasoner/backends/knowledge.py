"""The offline knowledge reasoner as a backend (:mod:`services.reasoner.knowledge`): parts from its lexicon,
the selection from its tables and the observed geometry of each candidate. It cannot name the objects in an
arbitrary image, so it takes the names from a scene-kit scene's labels (and says so in ``objects_label``)."""

from __future__ import annotations

from collections.abc import Sequence

from services.common.errors import InvalidInputError
from services.common.observation import Observation
from services.reasoner import knowledge
from services.reasoner.parsing import Rejected, Selection


class KnowledgeReasoner:
    label = "knowledge"
    objects_label = "oracle (scene labels)"

    @classmethod
    def from_settings(cls, cfg) -> KnowledgeReasoner:
        return cls()

    def warm(self) -> None:
        """Load the sentence-embedding model now (a worker at start; otherwise on first use)."""
        knowledge.embedder()

    def enumerate_objects(self, obs: Observation, seed: int | None = None) -> list[str]:
        """The scene's labels (deterministic: ``seed`` is not used)."""
        if obs.truth is None:
            raise InvalidInputError(
                "observation", "the knowledge reasoner cannot name objects in an image: configure a VLM"
            )
        return [o.name for o in obs.truth.objects]

    def list_parts(self, obs: Observation, name: str, seed: int | None = None) -> list[str]:
        return knowledge.list_parts(name)

    def select(
        self,
        obs: Observation,
        instruction: str,
        parts: dict[str, list[str]],
        rejected: Sequence[Rejected] = (),
        task_type: str | None = None,
        seed: int | None = None,
    ) -> Selection:
        """The best-scoring tool; a tool of a rejected attempt is excluded and the next best taken (the same
        every time: ``seed`` is not used)."""
        pm, nrm = obs.points, obs.normals
        cands = []
        for n in parts:
            m = obs.mask(n)
            cands.append(knowledge.Candidate(n, parts[n], pm[m], nrm[m]))
        return knowledge.select(instruction, cands, exclude={r.tool for r in rejected}, task=task_type)
