"""Service-wide settings (pydantic-settings, env prefix ``GROW2_``).

No broker URL → embedded mode: the gateway runs the stage functions in-process. With a broker URL the gateway
only validates, stores inputs as artifacts and sends the first stage to Celery; workers do the rest. Backend
choices live in each service's own ``config.py`` (``REASONER_``, ``SEGMENTER_``, ``RECONSTRUCTOR_``).
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from pydantic import Field, field_validator, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict


class Settings(BaseSettings):
    """Times in seconds, sizes in bytes. ``api_keys`` is a comma-separated list (empty: no auth)."""

    model_config = SettingsConfigDict(env_prefix="GROW2_", extra="ignore")

    broker_url: str | None = Field(None, description="redis://host:6379/0; unset → embedded mode")
    artifacts_dir: Path = Path("var/artifacts")
    api_keys: str = ""
    rate_limit_per_minute: int = Field(120, ge=1, description="job submissions per API key per minute")
    max_active_jobs: int = Field(256, ge=1, description="queued + running jobs before 503")
    max_body_bytes: int = Field(64 * 2**20, ge=1024)
    max_pixels: int = Field(4096 * 4096, ge=64)
    max_batch: int = Field(200, ge=1)
    select_attempts: int = Field(
        3, ge=1, le=10, description="closed loop: tool selections tried before a job ends without a plan"
    )
    max_benchmark_episodes: int = Field(1500, ge=1, description="episodes in one benchmark request, at most")
    max_archive_bytes: int = Field(
        512 * 2**20, ge=1024, description="archive batches: total uncompressed size"
    )
    max_archive_members: int = Field(4000, ge=1, description="archive batches: files in one archive")
    default_wait: float = Field(60.0, ge=0, le=600)
    soft_time_limit: float = Field(600.0, gt=0, description="per stage task")
    hard_time_limit: float = Field(660.0, gt=0)
    visibility_timeout: float = Field(3600.0, gt=0, description="Redis broker redelivery of unacked tasks")
    lease: float = Field(
        120.0,
        gt=0,
        description="a job without progress this long has its pending stage re-sent (Celery mode)",
    )
    max_resends: int = Field(
        2, ge=0, le=20, description="re-sends of a job's pending stage before it is failed"
    )
    reaper_interval: float = Field(15.0, gt=0, description="how often the gateway looks for expired leases")
    benchmark_interval: float = Field(
        1.0, gt=0, le=60, description="how often the gateway collects and launches benchmark episodes"
    )
    benchmark_window: int = Field(
        0, ge=0, le=256, description="episodes in flight per benchmark; 0: twice the live simulator workers"
    )
    trim_interval: float = Field(
        5.0,
        ge=0,
        description="a worker collects garbage and gives freed heap back to the OS after a task at most this "
        "often (s; 0: after every task)",
    )
    job_ttl: float = Field(7 * 86400.0, gt=0, description="how long job records and events are kept")
    artifact_max_age: float = Field(7 * 86400.0, gt=0, description="retention: artifacts unused this long go")
    artifact_max_bytes: int = Field(50 * 2**30, ge=2**20, description="retention: the store's size limit")
    artifact_sweep_interval: float = Field(600.0, gt=0, description="how often the gateway sweeps")
    embedded_workers: int = Field(2, ge=1, le=64, description="concurrent jobs in embedded mode")

    @field_validator("broker_url")
    @classmethod
    def _empty_is_none(cls, v: str | None) -> str | None:
        return v or None

    @model_validator(mode="after")
    def _limits_ordered(self) -> Settings:
        if not self.soft_time_limit < self.hard_time_limit < self.visibility_timeout:
            raise ValueError(
                "need soft_time_limit < hard_time_limit < visibility_timeout, got "
                f"{self.soft_time_limit} / {self.hard_time_limit} / {self.visibility_timeout}"
            )
        return self

    @property
    def keys(self) -> set[str]:
        return {k.strip() for k in self.api_keys.split(",") if k.strip()}

    @property
    def stall_after(self) -> float:
        """A job with no progress for this long is failed (a lost task can't leave it hanging)."""
        return self.visibility_timeout + self.hard_time_limit


@lru_cache(maxsize=1)
def get_settings() -> Settings:
    return Settings()
