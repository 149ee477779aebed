"""Deprecated import path: use :mod:`imunoise.specs.sources`.

``imunoise.sources`` moved to ``imunoise.specs.sources`` in the package re-layout. This module
re-exports it so that existing code keeps working, and warns (``DeprecationWarning``) when
imported. It will be removed in a future release.
"""

import warnings
from typing import Any

import imunoise.specs.sources as _target
from imunoise.specs.sources import *  # noqa: F403
from imunoise.specs.sources import __all__ as __all__

warnings.warn("imunoise.sources is deprecated: import imunoise.specs.sources",
              DeprecationWarning, stacklevel=2)


def __getattr__(name: str) -> Any:
    return getattr(_target, name)
