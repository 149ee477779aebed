"""/datasheets: the bundled datasheet library."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, HTTPException

from imunoise.errors import ImunoiseError
from imunoise.specs import datasheet

router = APIRouter(tags=["datasheets"])


@router.get("/datasheets")
def list_datasheets() -> list[dict[str, Any]]:
    """Every bundled model: name, manufacturer, model, grade, status, ..."""
    return [d.summary_dict() for d in datasheet.all_datasheets()]


@router.get("/datasheets/{name}")
def get_datasheet(name: str) -> dict[str, Any]:
    """One datasheet: printed and SI values, warnings and its noise model."""
    if name.lower() not in datasheet.names():
        raise HTTPException(404, f"no bundled datasheet {name!r}; see GET /datasheets")
    try:
        ds = datasheet.load(name)
    except ImunoiseError as exc:  # pragma: no cover - the bundled library loads
        raise HTTPException(404, str(exc)) from None
    doc = ds.to_dict()
    doc["noise_model"] = datasheet.to_noise_model(ds).to_dict()
    return doc
