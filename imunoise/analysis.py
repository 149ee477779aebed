"""Deprecated import path: use :mod:`imunoise.pipeline`.

``imunoise.analysis`` moved to ``imunoise.pipeline`` in the package re-layout. This module
re-exports it so that existing code keeps working, and warns (``DeprecationWarning``) when
imported. It will be removed in a future release.
"""

import warnings
from typing import Any

import imunoise.pipeline as _target
from imunoise.pipeline import *  # noqa: F403
from imunoise.pipeline import __all__ as __all__

warnings.warn("imunoise.analysis is deprecated: import imunoise.pipeline",
              DeprecationWarning, stacklevel=2)


def __getattr__(name: str) -> Any:
    return getattr(_target, name)
