"""/jobs: analysis job state."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException, Request
from fastapi.responses import Response

from imunoise.service.deps import executor_of, store_of
from imunoise.service.reads import ReadError, job_json
from imunoise.service.schemas import Job

router = APIRouter(tags=["jobs"])


@router.get("/jobs/{job_id}", response_model=Job)
def get_job(job_id: str, request: Request) -> Response:
    """``{"status": queued|running|succeeded|failed, "progress": 0..1, "error": ..}``."""
    try:
        doc = job_json(store_of(request), job_id, executor_of(request).pending_failure)
    except ReadError as err:
        raise HTTPException(err.status, err.detail) from None
    return Response(doc, media_type="application/json")
