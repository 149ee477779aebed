"""Pydantic schemas of the HTTP API (requests and responses; OpenAPI at /docs)."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

__all__ = ["MAX_SPEC_DEPTH", "MAX_SPEC_ITEMS", "MAX_SPEC_STRING", "BatchCreated", "BatchInfo",
           "BatchMember", "Created", "Health", "Job", "ProcessNoiseRequest", "RecordingInfo",
           "check_spec_size"]

#: Longest string (a value such as "0.15 °/√h", a name or a key) in a request spec, characters.
MAX_SPEC_STRING: int = 200
#: Deepest nesting of a spec ({"gyro": {"gauss_markov": [{"sigma": ...}]}} is 4).
MAX_SPEC_DEPTH: int = 6
#: Most values (keys, list items, scalars) in a spec; the GM-term limit of the library is far
#: below (8 terms x 2 figures x 2 sensors), so this only stops floods before they are parsed.
MAX_SPEC_ITEMS: int = 20_000


def check_spec_size(spec: Any) -> None:
    """Refuse a spec with an overlong string, too deep a nesting or too many values.

    Parameters
    ----------
    spec : Any
        The spec as parsed from JSON (mappings, lists, strings, numbers).

    Raises
    ------
    ValueError
        Naming the offending place (``spec.gyro.arw``), the size and the limit.
    """
    count = 0
    stack: list[tuple[Any, str, int]] = [(spec, "spec", 0)]
    while stack:
        node, where, depth = stack.pop()
        count += 1
        if count > MAX_SPEC_ITEMS:
            raise ValueError(f"spec: more than {MAX_SPEC_ITEMS} values")
        if depth > MAX_SPEC_DEPTH:
            raise ValueError(f"{where}: nested deeper than {MAX_SPEC_DEPTH} levels")
        if isinstance(node, str) and len(node) > MAX_SPEC_STRING:
            raise ValueError(f"{where}: a string of {len(node)} characters, at most "
                             f"{MAX_SPEC_STRING}")
        if isinstance(node, dict):
            for key, value in node.items():
                k = str(key)
                if len(k) > MAX_SPEC_STRING:
                    raise ValueError(f"{where}: a key of {len(k)} characters, at most "
                                     f"{MAX_SPEC_STRING}")
                stack.append((value, f"{where}.{k}", depth + 1))
        elif isinstance(node, list):
            stack.extend((v, f"{where}[{i}]", depth + 1) for i, v in enumerate(node))


class Created(BaseModel):
    """A stored recording and the id of its analysis job."""

    id: str
    job_id: str


class Job(BaseModel):
    """State of a job: an analysis (of ``recording_id``), a navigation run (of
    ``navigation_id``) or a batch (of ``batch_id``: the analyses of its recordings)."""

    id: str
    kind: Literal["analysis", "navigation", "batch"] = "analysis"
    recording_id: str | None = None
    navigation_id: str | None = None
    batch_id: str | None = None
    status: Literal["queued", "running", "succeeded", "failed"]
    progress: float = Field(ge=0.0, le=1.0)
    error: str | None = None
    created: float
    started: float | None = None
    finished: float | None = None
    attempts: int = 0


class NavigationInfo(BaseModel):
    """A navigation run: its uploaded inputs and options, its latest job and, once the job
    has succeeded, the run's summary (``imunoise navigate --json``: statistics, verdict,
    error statistics against the truth)."""

    model_config = ConfigDict(extra="allow")

    id: str
    name: str
    created: float
    inputs: dict[str, str] = Field(description="input field -> the uploaded file's name")
    noise: dict[str, str] = Field(description="the noise source: datasheet, spec or analysis")
    options: dict[str, Any]
    job: Job | None = None
    consistent: bool | None = Field(default=None, description="the filter's verdict (None "
                                                              "until the job has succeeded)")
    failure_reason: str | None = None
    summary: dict[str, Any] | None = None


class BatchCreated(BaseModel):
    """A stored batch: its id, its job's id and its recordings (ordinary stored recordings,
    in upload order)."""

    id: str
    job_id: str
    recordings: list[Created] = Field(description="each recording's id and its own job's id")


class BatchMember(BaseModel):
    """One recording of a batch: its id (``/recordings/{id}`` serves it), its name, its own
    analysis job and, once that has succeeded, the five-term N, B, K of every channel."""

    model_config = ConfigDict(extra="allow")

    index: int
    id: str
    name: str
    status: Literal["queued", "running", "succeeded", "failed", "deleted"]
    error: str | None = None
    job: Job | None = None
    summary: dict[str, Any] | None = Field(
        default=None, description="channel -> {kind, unit, N, N_std, B, B_std, K, K_std (SI: "
                                  "U/sqrt(Hz), U, U/sqrt(s)), display: {term: {value, std, "
                                  "unit}} in datasheet units}")


class BatchInfo(BaseModel):
    """A batch: the loader and analysis options applied to all its recordings, its job and
    its recordings (``GET /batches/{id}``; the list leaves out the members' summaries)."""

    model_config = ConfigDict(extra="allow")

    id: str
    name: str
    created: float
    options: dict[str, Any] = Field(description="loader: the loader options; analysis: the "
                                                "analysis options")
    job: Job | None = None
    n_recordings: int
    recordings: list[BatchMember] = Field(default_factory=list)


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
    format: Literal["json", "yaml", "npz", "csv", "kalibr", "openvins", "vins", "kfgins",
                    "matlab"] = "json"
    latitude: float = Field(default=45.0, gt=-90.0, lt=90.0, allow_inf_nan=False,
                            description="latitude of the static nominal state, deg "
                                        "(the navigation frame is singular at the poles)")
    imu_rate: float | None = Field(default=None, gt=0.0, le=1e6, allow_inf_nan=False,
                                   description="the IMU's output rate, Hz (Kalibr's/OpenVINS's "
                                               "update_rate, the rate of the VINS values, "
                                               "imuSensor's SampleRate; default: the "
                                               "recording's rate, else 1/dt with a note)")
    rostopic: str = Field(default="/imu0", max_length=200,
                          description="the IMU topic of the Kalibr and OpenVINS files")

    @field_validator("spec")
    @classmethod
    def _bounded_spec(cls, spec: dict[str, Any] | None) -> dict[str, Any] | None:
        """Strings, nesting and size of the spec are bounded (:func:`check_spec_size`)."""
        if spec is not None:
            check_spec_size(spec)
        return spec


class Health(BaseModel):
    """Liveness and queue state."""

    status: Literal["ok"]
    version: str
    executor: str
    active_jobs: int
    pid: int = Field(description="the answering server process")
    supervisor: bool = Field(description="whether this process runs the jobs (one per data "
                                         "directory; the others only serve)")
