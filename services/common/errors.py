"""The one error hierarchy of the project. Every error raised on purpose is a :class:`Grow2Error`:

- :class:`InvalidInputError` — a caller-supplied value is malformed (the message names the field);
- :class:`BackendError` — a model endpoint or library failed (after retries for transient errors);
- :class:`AnswerError` — a model answered, but the answer is unusable (the message is what it is re-asked
  with);
- service-specific subclasses (``ReasonerError``, ``SceneError``, ``FusionError``, the client's
  ``ClientError``) derive from these.
"""

from __future__ import annotations


class Grow2Error(Exception):
    """Base class of every error the service raises on purpose."""


class InvalidInputError(Grow2Error, ValueError):
    """A caller-supplied value is malformed; ``field`` names it."""

    def __init__(self, field: str, message: str) -> None:
        self.field = field
        super().__init__(f"{field}: {message}")


class BackendError(Grow2Error, RuntimeError):
    """The model endpoint failed (after retries for transient errors); the message says how."""


class AnswerError(Grow2Error, ValueError):
    """A model's answer violates the expected format; the message says how (and is what it is re-asked with)."""
