"""Read budgets of the recording readers: :class:`ReadLimits` and the counting stream.

Every reader of :mod:`imunoise.recording` (delimited text, gzip, ``.npy``, ``.npz``) enforces a
:class:`ReadLimits` *while streaming*, before the memory is spent: decompressed bytes are counted
as blocks are read (:class:`BudgetStream`), rows and columns as blocks are parsed, a line longer
than ``max_line_bytes`` is refused without reading the rest of it, and the declared size of an
array (``.npy`` header, ``.npz`` directory) is checked before any data are read. A refusal raises
:class:`~imunoise.errors.LimitExceededError` (a :class:`~imunoise.errors.RecordingError`) whose
message names the file label, the line where it applies, the limit and its value, e.g.
``upload.csv.gz: more than 64 MiB of decompressed data (limit max_bytes=67108864)``.

:data:`DEFAULT_LIMITS` are generous (for the command line, where the user owns the machine); a
server passes tighter ones to :func:`imunoise.recording.load` (``limits=ReadLimits(...)``).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import BinaryIO

from imunoise.errors import InputError, LimitExceededError

__all__ = ["DEFAULT_LIMITS", "BudgetStream", "ReadLimits", "format_bytes", "refuse"]

#: Python refuses ``int()`` of a decimal string longer than this (``sys.int_info``); the token
#: limit never exceeds it, so an over-long integer token is our error, not Python's.
_INT_DIGITS: int = 4300


@dataclass(frozen=True)
class ReadLimits:
    """Budgets a recording may use while it is read; anything beyond is refused.

    Attributes
    ----------
    max_bytes : int
        Bytes of the data after decompression (the file itself when uncompressed), B; for an
        ``.npz`` the sum over its members. Default 64 GiB.
    max_rows : int
        Data rows (text lines with data; first dimension of an array), count. Default 10**9.
    max_columns : int
        Columns (fields of a text line, array columns, ``.npz`` members), count. Default 4096.
    max_line_bytes : int
        Bytes of one text line, newline excluded, B. Default 1 MiB.
    max_token_bytes : int
        Bytes of one field or number token of a text line wherever a token is examined on its
        own (header, line-by-line parse), B; at most 4300 (Python's ``int()`` digit limit).
        Default 4 KiB.
    max_field_chars : int
        Characters of one header field (``name [unit]``) or array/field name, characters.
        Default 256.
    max_blank_bytes : int
        Bytes of one run of consecutive blank or comment-only lines in the data, newlines
        included, B. Default 256 MiB.
    max_header_bytes : int
        Bytes before the first data line (leading comments, blanks, the header), B; a ``.npy``
        header is in any case at most 64 KiB. Default 64 MiB.
    """

    max_bytes: int = 64 << 30
    max_rows: int = 10**9
    max_columns: int = 4096
    max_line_bytes: int = 1 << 20
    max_token_bytes: int = 4 << 10
    max_field_chars: int = 256
    max_blank_bytes: int = 256 << 20
    max_header_bytes: int = 64 << 20

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise InputError(f"ReadLimits.{f.name} must be an integer >= 1, got {value!r}")
        if self.max_token_bytes > _INT_DIGITS:
            raise InputError(f"ReadLimits.max_token_bytes must be <= {_INT_DIGITS} (Python's "
                             f"int() digit limit), got {self.max_token_bytes}")


#: The command-line budgets (see :class:`ReadLimits`).
DEFAULT_LIMITS: ReadLimits = ReadLimits()


def format_bytes(n: int) -> str:
    """``n`` bytes for a message: ``"64 MiB"``, ``"1.5 KiB"``, ``"100 bytes"``."""
    for shift, unit in ((30, "GiB"), (20, "MiB"), (10, "KiB")):
        if n >= 1 << shift:
            return f"{n / (1 << shift):.4g} {unit}"
    return f"{n} bytes"


def refuse(label: str, what: str, limit: str, value: int, line: int | None = None,
           word: str = "line") -> LimitExceededError:
    """The error for a passed budget: ``"{label} line {line}: {what} (limit {limit}={value})"``."""
    where = f"{label} {word} {line}" if line is not None else label
    return LimitExceededError(f"{where}: {what} (limit {limit}={value})")


class BudgetStream:
    """A binary stream that counts the bytes it delivers and refuses more than ``budget``.

    Reads never ask the wrapped stream for more than one byte past the budget, so a
    decompression bomb is stopped after ``budget + 1`` decompressed bytes.

    Parameters
    ----------
    stream : binary file object
        The source (a file, a :class:`gzip.GzipFile`, a zip member); closed by :meth:`close`.
    budget : int
        Bytes that may be read, B.
    label : str
        File label for the message.
    limit : str
        Name of the limit in the message (``"max_bytes"``).
    """

    def __init__(self, stream: BinaryIO, budget: int, label: str,
                 limit: str = "max_bytes") -> None:
        self._stream = stream
        self.budget = budget
        self.count = 0
        self._label = label
        self._limit = limit

    def _take(self, n: int) -> None:
        self.count += n
        if self.count > self.budget:
            raise refuse(self._label, f"more than {format_bytes(self.budget)} of decompressed "
                         "data", self._limit, self.budget)

    def _cap(self, size: int) -> int:
        room = self.budget - self.count + 1
        return room if size is None or size < 0 else min(size, room)

    def read(self, size: int = -1) -> bytes:
        """Up to ``size`` bytes (all up to the budget when negative)."""
        data = self._stream.read(self._cap(size))
        self._take(len(data))
        return data

    def readline(self, size: int = -1) -> bytes:
        """One line, at most ``size`` bytes (see :meth:`io.IOBase.readline`)."""
        data = self._stream.readline(self._cap(size))
        self._take(len(data))
        return data

    def readinto(self, buffer: memoryview) -> int:
        """Fill ``buffer`` (at most ``len(buffer)`` bytes); the number of bytes read."""
        n = self._cap(len(buffer))
        got = self._stream.readinto(buffer[:n])  # type: ignore[attr-defined]
        self._take(got)
        return int(got)

    def close(self) -> None:
        """Close the wrapped stream."""
        self._stream.close()
