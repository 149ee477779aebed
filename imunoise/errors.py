"""The one exception hierarchy of imunoise.

Every error raised on purpose by the library derives from :class:`ImunoiseError`.
Errors caused by a bad argument or bad input content also derive from
:class:`ValueError`, so callers that only know the standard library still catch them.
Messages always name the offending parameter, file, field or line.
"""

from __future__ import annotations

__all__ = [
    "ImunoiseError",
    "InputError",
    "InsufficientDataError",
    "LimitExceededError",
    "RecordingError",
    "UnsupportedFormatError",
]


class ImunoiseError(Exception):
    """Base class of every error raised by imunoise on purpose."""


class InputError(ImunoiseError, ValueError):
    """A parameter or an input value is invalid; the message names it."""


class RecordingError(InputError):
    """A recording file cannot be read as asked; the message names file, line or column."""


class InsufficientDataError(InputError):
    """The data are too short for the requested statistic or averaging time."""


class UnsupportedFormatError(RecordingError):
    """The file is not of a supported type at all (an image, a PDF, binary bytes in "text")."""


class LimitExceededError(RecordingError):
    """A recording exceeds a read budget of :class:`imunoise.recording.limits.ReadLimits`
    (decompressed bytes, rows, columns, line, token, blank run or header length); the message
    names the file, the line where it applies, the limit and its value."""
