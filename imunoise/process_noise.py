"""Deprecated import path: use :mod:`imunoise.nav.error_model`.

``imunoise.process_noise`` moved to ``imunoise.nav.error_model`` in the package re-layout. This
module
re-exports it so that existing code keeps working, and warns (``DeprecationWarning``) when
imported. It will be removed in a future release.
"""

import warnings
from typing import Any

import imunoise.nav.error_model as _target
from imunoise.nav.error_model import *  # noqa: F403
from imunoise.nav.error_model import __all__ as __all__

warnings.warn("imunoise.process_noise is deprecated: import imunoise.nav.error_model",
              DeprecationWarning, stacklevel=2)


def __getattr__(name: str) -> Any:
    return getattr(_target, name)
