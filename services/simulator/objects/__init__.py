"""The object library: procedural, part-labelled categories with physical hints.

Each category builds a :class:`~services.simulator.shapes.PartMesh` from a seed: sizes and proportions
vary per seed within ranges typical of the real object. Tools lie in their stable pose with their long
axis along x, the grasp end towards −x; containers stand upright. Part names follow the paper's
vocabulary (1–2 concrete words; no body/area/edge/surface words except established names such as
"cooking surface"). Objects that cannot be decomposed (ruler, stick, ball…) have one part named like
the object itself, as the paper's prompt allows.

Categories are registered by name with ``@category`` in the family modules, imported here in a fixed order
(the registry's order is part of what a scene seed means): adding a category is adding a function to a
family module (or a new module imported below).
"""

from __future__ import annotations

# isort: off
# Registration order = the order of the families (scene seeds depend on it).
from services.simulator.objects import tools  # noqa: F401
from services.simulator.objects import utensils  # noqa: F401
from services.simulator.objects import containers  # noqa: F401
from services.simulator.objects import food  # noqa: F401

# isort: on
from services.simulator.objects.library import (
    CATEGORIES,
    SYMMETRIES,
    Category,
    PartSpec,
    build_object,
    category,
    get_category,
)

__all__ = ["CATEGORIES", "SYMMETRIES", "Category", "PartSpec", "build_object", "category", "get_category"]
