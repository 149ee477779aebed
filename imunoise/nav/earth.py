"""Deprecated import path: use :mod:`imunoise.geo.earth`.

``imunoise.nav.earth`` moved to ``imunoise.geo.earth`` in the package re-layout. This module
re-exports it so that existing code keeps working, and warns (``DeprecationWarning``) when
imported. It will be removed in a future release.
"""

import warnings
from typing import Any

import imunoise.geo.earth as _target
from imunoise.geo.earth import *  # noqa: F403
from imunoise.geo.earth import __all__ as __all__

warnings.warn("imunoise.nav.earth is deprecated: import imunoise.geo.earth",
              DeprecationWarning, stacklevel=2)


def __getattr__(name: str) -> Any:
    return getattr(_target, name)
