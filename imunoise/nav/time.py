"""Deprecated import path: use :mod:`imunoise.geo.time`.

``imunoise.nav.time`` moved to ``imunoise.geo.time`` in the package re-layout. This module
re-exports it so that existing code keeps working, and warns (``DeprecationWarning``) when
imported. It will be removed in a future release.
"""

import warnings
from typing import Any

import imunoise.geo.time as _target
from imunoise.geo.time import *  # noqa: F403
from imunoise.geo.time import __all__ as __all__

warnings.warn("imunoise.nav.time is deprecated: import imunoise.geo.time",
              DeprecationWarning, stacklevel=2)


def __getattr__(name: str) -> Any:
    return getattr(_target, name)
