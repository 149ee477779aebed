"""/datasheets: the bundled datasheet library."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, HTTPException, Path

from imunoise.errors import ImunoiseError
from imunoise.specs import datasheet

router = APIRouter(tags=["datasheets"])

#: Longest datasheet name accepted in a request (the bundled names are under 40 characters).
MAX_NAME: int = 100


@router.get("/datasheets")
def list_datasheets() -> list[dict[str, Any]]:
    """Every bundled model: name, manufacturer, model, grade, status, ..."""
    return [d.summary_dict() for d in datasheet.all_datasheets()]


@router.get("/datasheets/{name}")
def get_datasheet(name: str = Path(max_length=MAX_NAME)) -> dict[str, Any]:
    """One datasheet: printed and SI values, warnings and its noise model.

    Only bundled names are looked up (never a path); anything else is a 404, a name longer
    than ``MAX_NAME`` characters a 422.
    """
    if name.lower() not in datasheet.names():
        raise HTTPException(404, f"no bundled datasheet {name!r}; see GET /datasheets")
    try:
        ds = datasheet.load(name)
    except ImunoiseError as exc:  # pragma: no cover - the bundled library loads
        raise HTTPException(404, str(exc)) from None
    doc = ds.to_dict()
    doc["noise_model"] = datasheet.to_noise_model(ds).to_dict()
    return doc
