"""Deprecated import path: use :mod:`imunoise.stats.deviations`.

``imunoise.allan`` moved to ``imunoise.stats.deviations`` in the package re-layout. This module
re-exports it so that existing code keeps working, and warns (``DeprecationWarning``) when
imported. It will be removed in a future release.
"""

import warnings
from typing import Any

import imunoise.stats.deviations as _target
from imunoise.stats.deviations import *  # noqa: F403
from imunoise.stats.deviations import __all__ as __all__

warnings.warn("imunoise.allan is deprecated: import imunoise.stats.deviations",
              DeprecationWarning, stacklevel=2)


def __getattr__(name: str) -> Any:
    return getattr(_target, name)
