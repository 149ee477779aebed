"""JSON helpers shared by the result dataclasses (private).

:func:`jsonable` turns a dataclass into a JSON-ready dict (arrays and tuples become lists,
nested objects with ``to_dict`` are serialised by it); :class:`JsonMixin` gives a frozen result
dataclass its ``to_dict()``.
"""

from __future__ import annotations

from dataclasses import fields, is_dataclass
from typing import Any

import numpy as np

__all__ = ["JsonMixin", "jsonable"]


def jsonable(obj: Any, top: bool = True) -> Any:
    """Dataclass → JSON-ready dict (arrays and tuples → lists; nested ``to_dict`` is used)."""
    if is_dataclass(obj) and not isinstance(obj, type):
        if not top and hasattr(obj, "to_dict"):
            return obj.to_dict()
        return {f.name: jsonable(getattr(obj, f.name), False) for f in fields(obj)}
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, tuple | list):
        return [jsonable(x, False) for x in obj]
    return obj.item() if isinstance(obj, np.generic) else obj


class JsonMixin:
    """``to_dict()`` for frozen result dataclasses (JSON-ready, SI)."""

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (SI; arrays and tuples as lists)."""
        d: dict[str, Any] = jsonable(self)
        return d
