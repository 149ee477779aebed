"""A strict, linear-time reader of the NumPy ``.npy`` format (private to the recording readers).

NumPy's own reader evaluates the header with :func:`ast.literal_eval` (an expression parser whose
errors leak ``<ast...>`` reprs) and allocates whatever shape the header claims. This one accepts
exactly what :func:`numpy.save` writes and nothing else:

* the magic ``\\x93NUMPY``, version 1.0, 2.0 or 3.0, the header length (at most
  :data:`MAX_HEADER_BYTES`);
* a dict literal with exactly the keys ``descr`` (a plain dtype string such as ``'<f8'``, or a
  list of ``(name, dtype string)`` pairs for a structured array), ``fortran_order``
  (``True``/``False``) and ``shape`` (a tuple of at most :data:`MAX_DIMS` non-negative integer
  literals); anything else (expressions, calls, escapes, huge integers, nesting) is refused;
* no object, void or zero-size dtypes (so never pickles).

:func:`read_npy` then checks the declared size, ``prod(shape) x itemsize`` bytes, against the
budget and, when the caller knows it, against the bytes actually left in the file, *before* it
reads any data, and reads exactly that many bytes (a short file is an error).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import BinaryIO

import numpy as np

from imunoise.errors import RecordingError
from imunoise.recording.limits import ReadLimits, format_bytes, refuse

__all__ = ["MAX_DIMS", "MAX_HEADER_BYTES", "NpyHeader", "check_header", "parse_header",
           "read_header", "read_npy"]

MAGIC: bytes = b"\x93NUMPY"
#: Largest accepted header (the dict text), bytes.
MAX_HEADER_BYTES: int = 65536
#: Most dimensions accepted in ``shape``.
MAX_DIMS: int = 8
_MAX_FIELDS: int = 4096
_TOKEN = re.compile(r"\s*(?:('[^'\\\n]{0,256}'|\"[^\"\\\n]{0,256}\")|(\d{1,20})|(True|False)"
                    r"|([{}()\[\]:,]))")
_DTYPE = re.compile(r"[<>|=]?[a-zA-Z?]\d{0,6}(?:\[[a-zA-Z]{1,3}\])?")


@dataclass(frozen=True)
class NpyHeader:
    """A parsed ``.npy`` header.

    Attributes
    ----------
    dtype : numpy.dtype
        Element type (plain or structured; never object).
    fortran_order : bool
        Whether the data are stored column-major.
    shape : tuple of int
        Array shape.
    header_bytes : int
        Bytes from the start of the file to the first data byte, B.
    """

    dtype: np.dtype
    fortran_order: bool
    shape: tuple[int, ...]
    header_bytes: int

    @property
    def nbytes(self) -> int:
        """Declared size of the data, B (exact Python integer)."""
        return math.prod(self.shape) * self.dtype.itemsize


class _Tokens:
    def __init__(self, text: str, label: str) -> None:
        self.text, self.pos, self.label = text, 0, label

    def bad(self, why: str) -> RecordingError:
        return RecordingError(f"{self.label}: not a valid .npy header: {why} at character "
                              f"{self.pos}; expected {{'descr': ..., 'fortran_order': ..., "
                              f"'shape': (...)}} as written by numpy.save")

    def next(self) -> tuple[str, str]:
        """(kind, text) of the next token: kind is 'str', 'int', 'bool' or 'punct'."""
        m = _TOKEN.match(self.text, self.pos)
        if m is None:
            raise self.bad("unexpected text")
        self.pos = m.end()
        for kind, group in zip(("str", "int", "bool", "punct"), m.groups(), strict=True):
            if group is not None:
                return kind, group
        raise self.bad("unexpected text")  # pragma: no cover - one group always matches

    def expect(self, punct: str) -> None:
        kind, tok = self.next()
        if kind != "punct" or tok != punct:
            raise self.bad(f"expected {punct!r}")


def _dtype(spec: str, label: str, what: str) -> np.dtype:
    if spec.lstrip("<>|=").startswith("O"):
        raise RecordingError(f"{label} contains pickled Python objects (object arrays); "
                             "refusing to load them: save plain numeric arrays instead")
    if not _DTYPE.fullmatch(spec):
        raise RecordingError(f"{label}: .npy header: unsupported {what} {spec!r}")
    try:
        dt = np.dtype(spec)
    except (TypeError, ValueError):
        raise RecordingError(f"{label}: .npy header: unknown {what} {spec!r}") from None
    if dt.kind in "OV" or dt.hasobject or dt.itemsize == 0:
        raise RecordingError(f"{label} contains pickled Python objects (object arrays) or a "
                             f"{what} {spec!r} that is not a plain numeric or string type; "
                             "refusing to load them: save plain numeric arrays instead")
    return dt


def _descr(tok: _Tokens) -> np.dtype:
    kind, text = tok.next()
    if kind == "str":
        return _dtype(text[1:-1], tok.label, "dtype")
    if (kind, text) != ("punct", "["):
        raise tok.bad("'descr' must be a dtype string or a list of (name, dtype) pairs")
    pairs: list[tuple[str, np.dtype]] = []
    while True:
        kind, text = tok.next()
        if (kind, text) == ("punct", "]"):
            break
        if (kind, text) != ("punct", "("):
            raise tok.bad("expected a (name, dtype) pair")
        k1, name = tok.next()
        tok.expect(",")
        k2, spec = tok.next()
        if k1 != "str" or k2 != "str":
            raise tok.bad("a structured field must be a (name string, dtype string) pair")
        tok.expect(")")
        pairs.append((name[1:-1], _dtype(spec[1:-1], tok.label, f"dtype of field {name}")))
        if len(pairs) > _MAX_FIELDS:
            raise tok.bad(f"more than {_MAX_FIELDS} fields")
        kind, text = tok.next()
        if (kind, text) == ("punct", "]"):
            break
        if (kind, text) != ("punct", ","):
            raise tok.bad("expected ',' or ']'")
    if not pairs or len({n for n, _ in pairs}) != len(pairs):
        raise tok.bad("a structured dtype needs unique, non-empty field names")
    try:
        return np.dtype(pairs)
    except (TypeError, ValueError):
        raise tok.bad("invalid structured dtype") from None


def _shape(tok: _Tokens) -> tuple[int, ...]:
    tok.expect("(")
    dims: list[int] = []
    while True:
        kind, text = tok.next()
        if (kind, text) == ("punct", ")"):
            break
        if kind != "int":
            raise tok.bad("'shape' must be a tuple of non-negative integer literals")
        dims.append(int(text))
        if len(dims) > MAX_DIMS or dims[-1] >= 2**63:
            raise tok.bad(f"'shape' must have at most {MAX_DIMS} dimensions below 2**63")
        kind, text = tok.next()
        if (kind, text) == ("punct", ")"):
            break
        if (kind, text) != ("punct", ","):
            raise tok.bad("expected ',' or ')' in 'shape'")
    if len(dims) == 1 and not text == ")":  # pragma: no cover - loop exits on ')'
        raise tok.bad("unterminated 'shape'")
    return tuple(dims)


def parse_header(text: str, label: str, header_bytes: int) -> NpyHeader:
    """Parse the dict text of a ``.npy`` header (see the module docstring); linear time."""
    tok = _Tokens(text, label)
    tok.expect("{")
    got: dict[str, object] = {}
    while True:
        kind, key = tok.next()
        if (kind, key) == ("punct", "}"):
            break
        if kind != "str" or key[1:-1] not in ("descr", "fortran_order", "shape"):
            raise tok.bad("the keys must be exactly 'descr', 'fortran_order' and 'shape'")
        name = key[1:-1]
        if name in got:
            raise tok.bad(f"key {name!r} given twice")
        tok.expect(":")
        if name == "descr":
            got[name] = _descr(tok)
        elif name == "shape":
            got[name] = _shape(tok)
        else:
            kind, value = tok.next()
            if kind != "bool":
                raise tok.bad("'fortran_order' must be True or False")
            got[name] = value == "True"
        kind, sep = tok.next()
        if (kind, sep) == ("punct", "}"):
            break
        if (kind, sep) != ("punct", ","):
            raise tok.bad("expected ',' or '}'")
    if set(got) != {"descr", "fortran_order", "shape"}:
        raise tok.bad("the keys must be exactly 'descr', 'fortran_order' and 'shape'")
    if text[tok.pos:].strip(" \n\x00"):
        raise tok.bad("text after the closing '}'")
    dtype = got["descr"]
    shape = got["shape"]
    assert isinstance(dtype, np.dtype) and isinstance(shape, tuple)
    return NpyHeader(dtype, bool(got["fortran_order"]), shape, header_bytes)


def _read_exactly(stream: BinaryIO, n: int, known: bool = False) -> bytearray:
    """Up to ``n`` bytes (fewer at the end of the stream). ``known``: the stream surely holds
    them (checked file size), so the buffer is allocated at once and filled in place."""
    if known:
        out = bytearray(n)
        view = memoryview(out)
        got = 0
        while got < n:
            k = stream.readinto(view[got:got + (1 << 24)])  # type: ignore[attr-defined]
            if not k:
                break
            got += int(k)
        del view
        if got < n:
            del out[got:]
        return out
    buf = bytearray()  # grows with the bytes actually delivered: a lying header costs nothing
    while len(buf) < n:
        piece = stream.read(min(n - len(buf), 1 << 24))
        if not piece:
            break
        buf += piece
    return buf


def read_header(stream: BinaryIO, label: str) -> NpyHeader:
    """Read and parse the header at the start of ``stream`` (magic bytes included)."""
    start = _read_exactly(stream, 10)
    if len(start) < 10 or not start.startswith(MAGIC):
        raise RecordingError(f"{label}: not a .npy file (bad magic bytes or too short)")
    major, minor = start[6], start[7]
    if (major, minor) not in ((1, 0), (2, 0), (3, 0)):
        raise RecordingError(f"{label}: unsupported .npy format version {major}.{minor} "
                             "(1.0, 2.0 and 3.0 are read)")
    if major == 1:
        length = int.from_bytes(start[8:10], "little")
        prefix = 10
    else:
        more = _read_exactly(stream, 2)
        if len(more) < 2:
            raise RecordingError(f"{label}: truncated .npy header")
        length = int.from_bytes(start[8:10] + more, "little")
        prefix = 12
    if length > MAX_HEADER_BYTES:
        raise refuse(label, f".npy header of {length} bytes, more than "
                     f"{format_bytes(MAX_HEADER_BYTES)}", "MAX_HEADER_BYTES", MAX_HEADER_BYTES)
    raw = _read_exactly(stream, length)
    if len(raw) < length:
        raise RecordingError(f"{label}: truncated .npy header ({len(raw)} of {length} bytes)")
    try:
        text = raw.decode("utf-8" if major == 3 else "latin-1")
    except UnicodeDecodeError:
        raise RecordingError(f"{label}: .npy header is not valid UTF-8") from None
    return parse_header(text, label, prefix + length)


def read_npy(stream: BinaryIO, label: str, limits: ReadLimits, available: int | None = None,
             budget: int | None = None) -> np.ndarray:
    """Read one ``.npy`` array from ``stream`` within ``limits``.

    Parameters
    ----------
    stream : binary file object
        Positioned at the magic bytes.
    label : str
        File (or ``file:member``) label for messages.
    limits : ReadLimits
        ``max_bytes``, ``max_rows`` and ``max_columns`` are checked against the header.
    available : int, optional
        Bytes in the stream from the magic on (an uncompressed file's size), B: a header
        claiming more data than that is refused before reading.
    budget : int, optional
        Bytes of data still allowed, B (default ``limits.max_bytes``).

    Returns
    -------
    ndarray
        The array (backed by the bytes read), of the declared shape and order.
    """
    head = read_header(stream, label)
    check_header(head, label, limits, available, budget)
    nbytes = head.nbytes
    data = _read_exactly(stream, nbytes, known=available is not None)
    if len(data) < nbytes:
        raise RecordingError(f"{label}: truncated .npy data: the header declares shape "
                             f"{head.shape} ({nbytes} bytes) but only {len(data)} follow")
    arr = np.frombuffer(data, dtype=head.dtype, count=math.prod(head.shape))
    return arr.reshape(head.shape, order="F" if head.fortran_order else "C")


def check_header(head: NpyHeader, label: str, limits: ReadLimits, available: int | None = None,
                 budget: int | None = None) -> None:
    """Refuse a header whose declared data pass ``limits`` (bytes, rows, columns) or, when
    ``available`` (bytes of the file from the magic on) is known, the file's size; arguments as
    for :func:`read_npy`. Nothing is read."""
    nbytes = head.nbytes
    room = limits.max_bytes if budget is None else budget
    if nbytes > room:
        raise refuse(label, f"the .npy header declares shape {head.shape} of "
                     f"{head.dtype.str if not head.dtype.names else 'structured'} values, "
                     f"{format_bytes(nbytes)}; more than {format_bytes(room)} of data",
                     "max_bytes", limits.max_bytes)
    if head.shape and head.shape[0] > limits.max_rows:
        raise refuse(label, f"{head.shape[0]} rows declared, more than {limits.max_rows}",
                     "max_rows", limits.max_rows)
    ncols = len(head.dtype.names) if head.dtype.names else (
        head.shape[1] if len(head.shape) > 1 else 1)
    if ncols > limits.max_columns:
        raise refuse(label, f"{ncols} columns declared, more than {limits.max_columns}",
                     "max_columns", limits.max_columns)
    if available is not None and available - head.header_bytes < nbytes:
        raise RecordingError(f"{label}: truncated .npy file: the header declares shape "
                             f"{head.shape} ({nbytes} bytes of data) but the file holds "
                             f"{max(available - head.header_bytes, 0)}")
