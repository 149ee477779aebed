"""/jobs: analysis job state."""

from __future__ import annotations

import re
from typing import Any

from fastapi import APIRouter, HTTPException, Request

from imunoise.service.deps import executor_of, store_of
from imunoise.service.schemas import Job

router = APIRouter(tags=["jobs"])
_ID = re.compile(r"^[0-9a-f]{32}$")


@router.get("/jobs/{job_id}", response_model=Job)
def get_job(job_id: str, request: Request) -> dict[str, Any]:
    """``{"status": queued|running|succeeded|failed, "progress": 0..1, "error": ..}``."""
    job = store_of(request).get_job(job_id) if _ID.match(job_id) else None
    if job is None:
        raise HTTPException(404, f"no job {job_id!r}")
    if job["status"] in ("queued", "running"):
        # a failure the database could not record yet (full disk) is shown as it is
        pending = getattr(executor_of(request), "pending_failure", None)
        error = pending(job_id) if pending is not None else None
        if error is not None:
            job = {**job, "status": "failed", "error": error}
    return job
