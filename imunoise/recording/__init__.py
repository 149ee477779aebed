"""Characterization: loading and checking static IMU recordings (the file edge).

:func:`load` and :func:`from_array` return a checked :class:`Recording` in SI units. The
readers live in :mod:`.text` (delimited text, gzip), :mod:`.arrays` (``.npy``/``.npz``) and
:mod:`.rosbag` (ROS1/ROS2 bags: ``sensor_msgs/msg/Imu`` topics, :func:`list_topics`), the strict
``.npy`` header parser in :mod:`.npyformat`, the read budgets
(:class:`ReadLimits`, ``load(..., limits=...)``) in :mod:`.limits`, the checks in
:mod:`.checks`, the channel units in :mod:`.units` (over the datasheet unit table of
:mod:`imunoise.specs.units`), and the parsers of option text (``NAME=VALUE,..``, column lists)
shared by the CLI and the web service in :mod:`.options`. Recordings larger than memory:
:func:`open_chunked` (or ``load(..., stream=True)``) gives a :class:`ChunkedRecording` read in
chunks (:mod:`.chunked`).
"""

from imunoise.recording.chunked import ChunkedRecording, open_chunked
from imunoise.recording.loader import *  # noqa: F403
from imunoise.recording.loader import __all__ as _loader_all

__all__ = [*_loader_all, "ChunkedRecording", "open_chunked"]
