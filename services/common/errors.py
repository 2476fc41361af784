"""Exception types shared by all services. Each names the offending field in its message."""

from __future__ import annotations


class Grow2Error(Exception):
    """Base class of every error the service raises on purpose."""


class InvalidInputError(Grow2Error, ValueError):
    """A caller-supplied value is malformed; ``field`` names it."""

    def __init__(self, field: str, message: str) -> None:
        self.field = field
        super().__init__(f"{field}: {message}")
