"""Deprecated import path: use :mod:`imunoise.geo.attitude`.

``imunoise.nav.attitude`` moved to ``imunoise.geo.attitude`` in the package re-layout. This module
re-exports it so that existing code keeps working, and warns (``DeprecationWarning``) when
imported. It will be removed in a future release.
"""

import warnings
from typing import Any

import imunoise.geo.attitude as _target
from imunoise.geo.attitude import *  # noqa: F403
from imunoise.geo.attitude import __all__ as __all__

warnings.warn("imunoise.nav.attitude is deprecated: import imunoise.geo.attitude",
              DeprecationWarning, stacklevel=2)


def __getattr__(name: str) -> Any:
    return getattr(_target, name)
