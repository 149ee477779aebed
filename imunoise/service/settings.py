"""Service settings: embedded defaults, overridable by environment variables and CLI options."""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

__all__ = ["Settings", "default_processes"]

#: One mebibyte, bytes.
MIB = 1024 * 1024


def _env_float(name: str, default: float) -> float:
    raw = os.environ.get(name)
    if raw is None or raw.strip() == "":
        return default
    try:
        return float(raw)
    except ValueError:
        raise SystemExit(f"imunoise serve: {name}={raw!r} is not a number") from None


def default_processes() -> int:
    """Server processes by default: one per CPU this process may use, at most 4."""
    try:
        cpus = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        cpus = os.cpu_count() or 1
    return max(1, min(4, cpus))


@dataclass(frozen=True)
class Settings:
    """Everything the service needs to know; see :meth:`from_env` for the variables.

    Attributes
    ----------
    data_dir : Path
        Where uploads, validated recordings, results and the SQLite database live.
    max_upload_mb : float
        Largest accepted upload body (``POST /recordings``), MiB (``IMUNOISE_MAX_UPLOAD_MB``,
        default 1024).
    max_json_kb : float
        Largest accepted body on every other endpoint (``POST /process-noise`` and any JSON
        request), KiB (``IMUNOISE_MAX_JSON_KB``, default 1024). A real request is well under
        10 KiB; the budget keeps a parse of a huge document from growing the server.
    api_token : str or None
        Bearer token required on every writing endpoint (``IMUNOISE_API_TOKEN``).
    workers : int
        Concurrent analysis worker processes (``IMUNOISE_WORKERS``, default 2).
    dask_scheduler : str or None
        dask.distributed scheduler address; analyses then run there
        (``IMUNOISE_DASK_SCHEDULER``). The cluster's workers must see ``data_dir``.
    cors_origins : tuple of str
        Allowed CORS origins (``IMUNOISE_CORS_ORIGINS``, comma-separated); none by default.
    max_queue : int
        Most jobs waiting or running before new uploads get 503 (``IMUNOISE_MAX_QUEUE``).
    job_timeout : float
        Seconds after which a local worker still running its job is killed and the job failed
        (``IMUNOISE_JOB_TIMEOUT``, default 3600; 0 = no limit). Not applied on dask.
    max_attempts : int
        A job interrupted by the server stopping is re-run on start, up to this many attempts
        in all (``IMUNOISE_MAX_ATTEMPTS``, default 3); then it is failed.
    max_columns, max_rows : int
        Limits on an uploaded recording's shape, enforced while it is parsed
        (:attr:`read_limits`).
    max_form_bytes : int
        Limit on each form field's length, bytes.
    processes : int
        Server processes answering requests on one socket (``IMUNOISE_PROCESSES``, default
        the number of CPUs, at most 4). One of them runs the jobs; see
        :mod:`imunoise.service.dispatch`.
    max_batch_files : int
        Most recordings in one ``POST /batches`` (``IMUNOISE_MAX_BATCH_FILES``, default 64).
    max_batch_mb : float
        Largest ``POST /batches`` body, all files together, MiB (``IMUNOISE_MAX_BATCH_MB``,
        default 4096); each file is also held to ``max_upload_mb``.
    stream_above_mb : float
        An upload whose float64 samples would take more than this, MiB, is validated, stored
        and analysed chunk by chunk with bounded memory (``.npy`` and text uploads;
        ``IMUNOISE_STREAM_ABOVE_MB``, default 512).
    """

    data_dir: Path = field(default_factory=lambda: Path("imunoise-data"))
    max_upload_mb: float = 1024.0
    max_json_kb: float = 1024.0
    api_token: str | None = None
    workers: int = 2
    dask_scheduler: str | None = None
    cors_origins: tuple[str, ...] = ()
    max_queue: int = 64
    job_timeout: float = 3600.0
    max_attempts: int = 3
    max_columns: int = 64
    max_rows: int = 100_000_000
    max_form_bytes: int = 4096
    processes: int = 1
    max_batch_files: int = 64
    max_batch_mb: float = 4096.0
    stream_above_mb: float = 512.0

    @property
    def stream_above_bytes(self) -> int:
        """``stream_above_mb`` in bytes."""
        return int(self.stream_above_mb * MIB)

    @property
    def max_batch_bytes(self) -> int:
        """``max_batch_mb`` in bytes."""
        return int(self.max_batch_mb * MIB)

    @property
    def max_upload_bytes(self) -> int:
        """``max_upload_mb`` in bytes."""
        return int(self.max_upload_mb * MIB)

    @property
    def max_json_bytes(self) -> int:
        """``max_json_kb`` in bytes."""
        return int(self.max_json_kb * 1024)

    @property
    def read_limits(self) -> Any:
        """The :class:`imunoise.recording.ReadLimits` an upload is validated with: its
        decompressed bytes count against ``max_upload_mb`` (a 1 MB ``.csv.gz`` may not expand
        past what an uncompressed upload could be), ``max_rows``/``max_columns`` as they are
        parsed, lines ≤ 64 KiB, runs of blank/comment lines and the header ≤ 1 MiB each."""
        from imunoise.recording import ReadLimits

        return ReadLimits(max_bytes=max(1, self.max_upload_bytes), max_rows=self.max_rows,
                          max_columns=self.max_columns, max_line_bytes=64 << 10,
                          max_blank_bytes=1 << 20, max_header_bytes=1 << 20)

    @property
    def db_path(self) -> Path:
        """The SQLite database file."""
        return self.data_dir / "imunoise.sqlite3"

    @classmethod
    def from_env(cls, **overrides: Any) -> Settings:
        """Settings from ``IMUNOISE_*`` environment variables, then explicit overrides."""
        s = cls(
            data_dir=Path(os.environ.get("IMUNOISE_DATA_DIR", "imunoise-data")),
            max_upload_mb=_env_float("IMUNOISE_MAX_UPLOAD_MB", 1024.0),
            max_json_kb=_env_float("IMUNOISE_MAX_JSON_KB", 1024.0),
            api_token=os.environ.get("IMUNOISE_API_TOKEN") or None,
            workers=int(_env_float("IMUNOISE_WORKERS", 2)),
            dask_scheduler=os.environ.get("IMUNOISE_DASK_SCHEDULER") or None,
            cors_origins=tuple(o.strip() for o in os.environ.get("IMUNOISE_CORS_ORIGINS",
                                                                  "").split(",") if o.strip()),
            max_queue=int(_env_float("IMUNOISE_MAX_QUEUE", 64)),
            job_timeout=_env_float("IMUNOISE_JOB_TIMEOUT", 3600.0),
            max_attempts=int(_env_float("IMUNOISE_MAX_ATTEMPTS", 3)),
            processes=int(_env_float("IMUNOISE_PROCESSES", default_processes())),
            max_batch_files=int(_env_float("IMUNOISE_MAX_BATCH_FILES", 64)),
            max_batch_mb=_env_float("IMUNOISE_MAX_BATCH_MB", 4096.0),
            stream_above_mb=_env_float("IMUNOISE_STREAM_ABOVE_MB", 512.0),
        )
        clean = {k: v for k, v in overrides.items() if v is not None}
        if "data_dir" in clean:
            clean["data_dir"] = Path(clean["data_dir"])
        return replace(s, **clean)

    def to_json(self) -> dict[str, Any]:
        """The settings as JSON-ready values (handed to the server processes)."""
        out = dataclasses.asdict(self)
        out["data_dir"] = str(self.data_dir)
        out["cors_origins"] = list(self.cors_origins)
        return out

    @classmethod
    def from_json(cls, doc: dict[str, Any]) -> Settings:
        """Settings from :meth:`to_json`'s output."""
        names = {f.name for f in dataclasses.fields(cls)}
        values = {k: v for k, v in doc.items() if k in names}
        values["data_dir"] = Path(values.get("data_dir", "imunoise-data"))
        values["cors_origins"] = tuple(values.get("cors_origins", ()))
        return cls(**values)
