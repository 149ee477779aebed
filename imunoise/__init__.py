"""imunoise: IMU noise characterization you can feed to a Kalman filter.

The library is pure computation over numpy arrays (SI units inside); file, CLI and HTTP
adapters sit at the edges. Main entry points:

* :func:`imunoise.recording.load` — read and check a static IMU recording;
* :func:`imunoise.stats.deviations.deviation` / :func:`imunoise.stats.deviations.deviations` — the
  Allan family with
  confidence intervals.
"""

from pathlib import Path as _Path

from imunoise import _numba_cache
from imunoise.errors import (
    ImunoiseError,
    InputError,
    InsufficientDataError,
    RecordingError,
    UnsupportedFormatError,
)

__version__ = "0.1.0"

#: numba's cache directory for this source tree (see :mod:`imunoise._numba_cache`).
NUMBA_CACHE_DIR = _numba_cache.configure(_Path(__file__).resolve().parent, __version__)

__all__ = [
    "ImunoiseError",
    "InputError",
    "InsufficientDataError",
    "RecordingError",
    "UnsupportedFormatError",
    "__version__",
]
