"""Pydantic schemas of the HTTP API (requests and responses; OpenAPI at /docs)."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

__all__ = ["Created", "Health", "Job", "ProcessNoiseRequest", "RecordingInfo"]


class Created(BaseModel):
    """A stored recording and the id of its analysis job."""

    id: str
    job_id: str


class Job(BaseModel):
    """State of an analysis job."""

    id: str
    recording_id: str
    status: Literal["queued", "running", "succeeded", "failed"]
    progress: float = Field(ge=0.0, le=1.0)
    error: str | None = None
    created: float
    started: float | None = None
    finished: float | None = None
    attempts: int = 0


class RecordingInfo(BaseModel):
    """Metadata of a stored recording (as the loader read it) and its latest job."""

    model_config = ConfigDict(extra="allow")

    id: str
    name: str
    created: float
    rate_hz: float
    n_samples: int
    names: list[str]
    kinds: list[str]
    units: list[str]
    warnings: list[str]
    segments: list[list[int]]
    source: str
    job: Job | None = None


class ProcessNoiseRequest(BaseModel):
    """``POST /process-noise``: exactly one noise source, the filter step and the output."""

    model_config = ConfigDict(extra="forbid")

    datasheet: str | None = Field(default=None, max_length=100,
                                  description="a bundled datasheet name (GET /datasheets)")
    recording: str | None = Field(default=None, max_length=64,
                                  description="a recording id whose analysis has finished")
    spec: dict[str, Any] | None = Field(default=None,
                                        description="a noise spec (the TOML spec as JSON)")
    dt: float = Field(gt=0.0, le=100.0, allow_inf_nan=False, description="filter step, s")
    layout: Literal["ins15", "ins21"] = "ins15"
    format: Literal["json", "yaml", "npz", "csv", "kalibr", "kfgins", "matlab"] = "json"
    latitude: float = Field(default=45.0, gt=-90.0, lt=90.0, allow_inf_nan=False,
                            description="latitude of the static nominal state, deg "
                                        "(the navigation frame is singular at the poles)")


class Health(BaseModel):
    """Liveness and queue state."""

    status: Literal["ok"]
    version: str
    executor: str
    active_jobs: int
