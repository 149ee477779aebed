"""Deprecated import path: use :mod:`imunoise.nav.filter.ekf`.

``imunoise.nav.ekf`` moved to ``imunoise.nav.filter.ekf`` in the package re-layout. This module
re-exports it so that existing code keeps working, and warns (``DeprecationWarning``) when
imported. It will be removed in a future release.
"""

import warnings
from typing import Any

import imunoise.nav.filter.ekf as _target
from imunoise.nav.filter.ekf import *  # noqa: F403
from imunoise.nav.filter.ekf import __all__ as __all__

warnings.warn("imunoise.nav.ekf is deprecated: import imunoise.nav.filter.ekf",
              DeprecationWarning, stacklevel=2)


def __getattr__(name: str) -> Any:
    return getattr(_target, name)
