"""Private helpers of :mod:`imunoise.recording`: fast line-aware text parsing, the text source
reader and the source dispatcher, and header name/unit splitting. The .npy / .npz readers live in
:mod:`imunoise.recording.arrays`, the per-channel sample checks in :mod:`imunoise.recording.checks`.

The data region is cut into newline-aligned blocks of :data:`CHUNK_BYTES`; a block of plain
numbers (no comments, blanks, quotes, nan/inf, ≤ 15 significant digits) is parsed by the
compiled :func:`imunoise.recording.fastparse.parse_block` (correctly rounded, ~10x faster),
any other block by :func:`numpy.loadtxt` (a C tokenizer since NumPy 1.23; measured faster here
than ``np.fromstring`` tricks). Only when a block fails, or its shape or column count is suspicious,
is it re-parsed line by line in Python, which finds and names the first bad line exactly.
Line numbers are 1-based and count every physical line of the file, comments and blanks included.
"""

from __future__ import annotations

import gzip
import io
import itertools
import re
import warnings
import zlib
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from numbers import Integral
from pathlib import Path
from typing import BinaryIO

import numpy as np

from imunoise.errors import RecordingError, UnsupportedFormatError

__all__ = ["CHUNK_BYTES", "LineMap", "Reader", "TextTable", "open_source", "resolve",
           "sniff_binary", "split_name_unit"]

#: Size of one parse block, bytes (blocks always end at a newline).
CHUNK_BYTES: int = 16 << 20
#: First read of the header scan, bytes (doubled while the header and 20 data lines are not in).
HEAD_BYTES: int = 64 << 10
#: Candidate delimiters, tried in this order; none found means "runs of whitespace".
DELIMITERS: tuple[str, ...] = (",", "\t", ";", "|")
_MAGIC: tuple[tuple[bytes, str], ...] = (
    (b"\x89PNG", "a PNG image"),
    (b"\xff\xd8\xff", "a JPEG image"),
    (b"GIF8", "a GIF image"),
    (b"%PDF", "a PDF document"),
    (b"\x89HDF", "an HDF5 file"),
    (b"\x7fELF", "an executable"),
    (b"PK\x03\x04", "a ZIP archive"),
)
_TEXT_CONTROL = frozenset(b"\t\n\r\f\v")
_NUMBER = re.compile(r"[+-]?(?:(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|nan|inf|infinity)", re.I)
_INTEGER = re.compile(rb"[+-]?\d+")
_WS_HEADER = re.compile(r"[^\s\[(]+(?:\s*[\[(][^\])]*[\])])?|[\[(][^\])]*[\])]")
_SKIP_LINE = re.compile(rb"(?m)^[ \t\r\f\v]*(?:#[^\n]*)?$")
_EXACT_INT_LIMIT = 2.0**53
#: Unit suffixes recognised after the last underscore of a name (``wx_dps``, ``time_ns``).
_SUFFIX_UNITS: dict[str, str] = {
    "dps": "deg/s", "mdps": "mdps", "dph": "deg/h", "degps": "deg/s", "rads": "rad/s",
    "radps": "rad/s", "mps2": "m/s^2", "ms2": "m/s^2", "g": "g", "mg": "mg", "ug": "ug",
    "s": "s", "ms": "ms", "us": "us", "ns": "ns",
}
_UNIT_IN_BRACKETS = re.compile(r"^(.*?)\s*[\[(]\s*([^\])]*?)\s*[\])]\s*$")


def split_name_unit(fields: Sequence[str]) -> tuple[list[str], list[str | None]]:
    """Bare names and header units of header fields or array keys."""
    names: list[str] = []
    units: list[str | None] = []
    for f in fields:
        m = _UNIT_IN_BRACKETS.match(f)
        if m and m.group(1).strip():
            names.append(m.group(1).strip())
            units.append(m.group(2).strip() or None)
        else:
            names.append(f.strip())
            units.append(None)
    for i, (nm, un) in enumerate(zip(names, units, strict=True)):
        base, sep, suffix = nm.rpartition("_")
        if un is None and sep and base and suffix.lower() in _SUFFIX_UNITS:
            if base not in names and sum(1 for x in names if x.rpartition("_")[0] == base) == 1:
                names[i], units[i] = base, _SUFFIX_UNITS[suffix.lower()]
    seen: set[str] = set()
    for j, nm in enumerate(names):  # duplicates get their column index appended
        names[j] = f"{nm}_{j}" if nm in seen else nm
        seen.add(nm)
    return names, units


def resolve(ref: str | int, names: list[str], fields: list[str], label: str, what: str) -> int:
    """Column index of a name (bare, header field, or case-insensitive) or an index."""
    if isinstance(ref, Integral) and not isinstance(ref, bool):
        if 0 <= int(ref) < len(names):
            return int(ref)
        raise RecordingError(f"{label}: {what} index {ref} out of range: {len(names)} columns "
                             f"(0..{len(names) - 1})")
    if isinstance(ref, str):
        lower = [n.lower() for n in names]
        for pool, key in ((names, ref), (fields, ref), (lower, ref.lower())):
            if key in pool:
                return pool.index(key)
    raise RecordingError(f"{label}: unknown {what} {ref!r}; available columns: "
                         + ", ".join(repr(n) for n in names))


def is_number(token: str) -> bool:
    """Whether ``token`` (already stripped) is a decimal float literal, nan or inf."""
    return _NUMBER.fullmatch(token) is not None


def sniff_binary(head: bytes, label: str) -> None:
    """Raise :class:`RecordingError` when ``head`` (the first bytes of a file) is not text."""
    for magic, what in _MAGIC:
        if head.startswith(magic):
            raise UnsupportedFormatError(f"{label} is {what}, not a text recording")
    if head.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise UnsupportedFormatError(f"{label} is UTF-16 text; save it as UTF-8 or ASCII")
    sample = head[:65536]
    nul = sample.find(b"\x00")
    control = sum(1 for b in sample if b < 32 and b not in _TEXT_CONTROL)
    if nul >= 0 or control > 0.01 * max(len(sample), 1):
        where = nul if nul >= 0 else next(i for i, b in enumerate(sample) if b < 32 and
                                          b not in _TEXT_CONTROL)
        raise UnsupportedFormatError(
            f"{label} is not a text file: binary byte 0x{sample[where]:02x} at offset {where}; "
            f"expected CSV/TSV/whitespace text, .npy or .npz")


def _decode(raw: bytes) -> str:
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        return raw.decode("latin-1")


def _content(line: bytes) -> bytes:
    """A line without its ``#`` comment and surrounding whitespace."""
    return line.split(b"#", 1)[0].strip()


def _split(text: str, delimiter: str | None, header: bool = False) -> list[str]:
    if delimiter is None:
        parts = _WS_HEADER.findall(text) if header else text.split()
    else:
        parts = text.split(delimiter)
    return [p.strip().strip('"').strip() for p in parts]


class LineMap:
    """Maps 0-based data row indices to 1-based physical line numbers of the file."""

    def __init__(self) -> None:
        self._first_rows: list[int] = []
        self._parts: list[int | np.ndarray] = []
        self.n_rows = 0

    def add(self, lines: int | np.ndarray, n_rows: int) -> None:
        """Append ``n_rows`` rows: on consecutive lines from ``lines`` (int) or on ``lines``."""
        if n_rows:
            self._first_rows.append(self.n_rows)
            self._parts.append(lines)
            self.n_rows += n_rows

    def line(self, row: int) -> int:
        """The 1-based file line number of data row ``row`` (0-based)."""
        i = int(np.searchsorted(self._first_rows, row, side="right")) - 1
        part = self._parts[i]
        offset = row - self._first_rows[i]
        return part + offset if isinstance(part, int) else int(part[offset])


def _assemble(blocks: list[np.ndarray], width: int,
              split_first: bool) -> tuple[np.ndarray | None, np.ndarray]:
    """Stack row blocks into fresh C-contiguous arrays with one copy (big arrays are costly)."""
    n = sum(b.shape[0] for b in blocks)
    first = np.empty(n) if split_first else None
    values = np.empty((n, width - 1 if split_first else width))
    row = 0
    for b in blocks:
        stop = row + b.shape[0]
        if first is not None:
            first[row:stop] = b[:, 0]
            values[row:stop] = b[:, 1:]
        else:
            values[row:stop] = b
        row = stop
    return first, values


@dataclass
class _Block:
    values: np.ndarray
    exact: np.ndarray | None


class TextTable:
    """An open text recording: header analysed, data not yet parsed.

    Parameters
    ----------
    stream : binary file object
        Positioned at the start of the (decompressed) text; the table closes it.
    label : str
        File name used in messages.
    """

    def __init__(self, stream: BinaryIO, label: str) -> None:
        self._stream = stream
        self.label = label
        # The header scan reads small pieces (HEAD_BYTES, doubling): the data region is then
        # read in blocks of block_bytes, so a streaming reader never holds CHUNK_BYTES at once.
        step = HEAD_BYTES
        head = stream.read(step)
        eof = not head
        while not head.strip() and not eof:  # leading blank lines: read on
            step = min(2 * step, CHUNK_BYTES)
            more = stream.read(step)
            eof = not more
            head += more
        if head.startswith(b"\xef\xbb\xbf"):
            head = head[3:]
        if not head.strip():
            raise RecordingError(f"{label} is empty")
        sniff_binary(head, label)
        starts: list[int] = []  # byte offset of each scanned line
        content: list[int] = []  # indices of lines that hold something besides comments
        pos = 0
        while len(content) < 21:  # scan just far enough for the header and a few data lines
            end = head.find(b"\n", pos)
            if end < 0 and not eof:
                step = min(2 * step, CHUNK_BYTES)
                more = stream.read(step)
                eof = not more
                head += more
                continue
            if pos >= len(head):
                break
            stop = len(head) if end < 0 else end
            starts.append(pos)
            if _content(head[pos:stop]):
                content.append(len(starts) - 1)
            pos = stop + 1
        starts.append(pos)
        lines = [head[a:b] for a, b in itertools.pairwise(starts)]
        if not content:
            raise RecordingError(f"{label} contains no data lines (only comments or blanks)")
        sample = [_decode(_content(lines[i])) for i in content[:20]]
        self.delimiter = self._detect_delimiter(sample)
        first = _split(sample[0], self.delimiter, header=True)
        first_i = content[0]
        self.fields: list[str] | None = None
        self.header_line: int | None = None
        data_i = first_i
        if not any(is_number(f) for f in first):
            self.fields, data_i, self.header_line = first, first_i + 1, first_i + 1
        elif all(is_number(f) for f in first):
            self.fields = self._commented_header(lines[:first_i],
                                                 len(_split(sample[0], self.delimiter)))
        if self.fields is not None:
            self.fields = [f if f else f"c{j}" for j, f in enumerate(self.fields)]
        if not [i for i in content if i >= data_i]:
            raise RecordingError(f"{label} has a header but no data rows")
        if self.fields is not None:
            self.n_columns = len(self.fields)
        else:
            self.n_columns = len(_split(sample[0], self.delimiter))
        self._first_line = data_i + 1
        #: Text per parse block (:meth:`iter_blocks`); streaming readers set it smaller.
        self.block_bytes = CHUNK_BYTES
        self._rest = head[starts[data_i]:]

    @staticmethod
    def _detect_delimiter(sample: list[str]) -> str | None:
        """A candidate found equally often on every sampled line, else on most of them."""
        for strict in (True, False):
            for d in DELIMITERS:
                counts = [ln.count(d) for ln in sample]
                mode = max(set(counts), key=counts.count)
                share = counts.count(mode) / len(counts)
                if mode > 0 and (share == 1.0 if strict else share > 0.5):
                    return d
        return None

    def _commented_header(self, before: list[bytes], n: int) -> list[str] | None:
        """A ``# name,name`` header line (as written by ``np.savetxt``) right before the data."""
        for ln in reversed(before):
            text = _decode(ln).strip()
            if not text:
                continue
            if not text.startswith("#"):
                return None
            fields = _split(text.lstrip("#").strip(), self.delimiter, header=True)
            if len(fields) == n and not any(is_number(f) for f in fields):
                return fields
            return None
        return None

    def close(self) -> None:
        """Close the underlying stream."""
        self._stream.close()

    def _chunks(self) -> Iterator[bytes]:
        """Newline-terminated blocks of about CHUNK_BYTES (the last one may lack the newline)."""
        block = self._rest
        self._rest = b""
        try:
            while True:
                if not block:
                    block = self._stream.read(self.block_bytes)
                    if not block:
                        return
                if not block.endswith(b"\n"):
                    block += self._stream.readline()
                if len(block) > 4096 or block.strip():
                    yield block
                block = b""
        except (OSError, EOFError, zlib.error) as exc:
            raise RecordingError(f"{self.label}: cannot read the data: {exc}") from exc

    def read(self, usecols: Sequence[int], exact_col: int | None, colname: Callable[[int], str],
             split_first: bool) -> tuple[np.ndarray | None, np.ndarray, np.ndarray | None,
                                         LineMap]:
        """Parse every data row.

        Parameters
        ----------
        usecols : sequence of int
            File column indices to return, in this order.
        exact_col : int or None
            Position in ``usecols`` of an integer time column to re-read exactly as int64 when
            its values exceed 2**53 (where float64 loses integer resolution).
        colname : callable
            File column index -> name, for messages.
        split_first : bool
            Return the first of ``usecols`` (the time) separately from the others.

        Returns
        -------
        first : ndarray, float64, shape (N,), or None (without ``split_first``)
        values : ndarray, float64, C-contiguous, shape (N, len(usecols) [- 1])
        exact : ndarray of int64, shape (N,), or None
        lines : LineMap
        """
        blocks: list[_Block] = []
        line_map = LineMap()
        for block, rows in self.iter_blocks(usecols, exact_col, colname):
            blocks.append(block)
            line_map.add(rows, block.values.shape[0])
        exact = self._join_exact(blocks, exact_col)
        first, values = _assemble([b.values for b in blocks], len(list(usecols)), split_first)
        return first, values, exact, line_map

    def iter_blocks(self, usecols: Sequence[int], exact_col: int | None,
                    colname: Callable[[int], str]) -> Iterator[tuple[_Block, int | np.ndarray]]:
        """The data rows block by block (about :data:`CHUNK_BYTES` of text each): the parsed
        block (columns ``usecols``) and its rows' 1-based line numbers (the first one, for
        consecutive lines, else one per row). Closes the file at the end."""
        cols = list(usecols)
        everything = cols == list(range(self.n_columns))
        use_sub = self.delimiter is not None and not everything
        kw: dict[str, object] = {"delimiter": self.delimiter, "comments": "#", "ndmin": 2,
                                 "quotechar": '"' if self.delimiter else None}
        line = self._first_line
        for chunk in self._chunks():
            n_newlines = chunk.count(b"\n")
            n_lines = n_newlines + (0 if chunk.endswith(b"\n") else 1)
            block = self._fast(chunk, cols if use_sub else None, kw)
            if block is not None and not use_sub and not everything:
                block = _Block(block.values[:, cols], None)
            if block is not None and use_sub and self.delimiter is not None:
                expected = block.values.shape[0] * (self.n_columns - 1)
                if chunk.count(self.delimiter.encode()) != expected:
                    block = None  # extra or missing columns somewhere, or commas in comments
            rows: int | np.ndarray = line
            if block is not None and block.values.shape[0] != n_lines:
                data_lines = self._data_lines(chunk, n_lines)
                if data_lines.size != block.values.shape[0]:
                    block = None
                rows = data_lines + line
            if block is None:
                block, rows = self._slow(chunk, line, cols, exact_col, colname)
            elif exact_col is not None and block.values.size:
                if np.max(np.abs(block.values[:, exact_col])) >= _EXACT_INT_LIMIT:
                    block.exact = self._exact(chunk, cols[exact_col], kw)
            yield block, rows
            line += n_newlines
        self.close()

    @staticmethod
    def _join_exact(blocks: list[_Block], exact_col: int | None) -> np.ndarray | None:
        """Exact int64 time when some block needed it and every such block has it."""
        if exact_col is None or not any(b.exact is not None for b in blocks):
            return None
        parts = []
        for b in blocks:
            t = b.values[:, exact_col]
            if b.exact is not None:
                parts.append(b.exact)
            elif t.size and not (np.max(np.abs(t)) < _EXACT_INT_LIMIT
                                 and np.array_equal(t, np.round(t))):
                return None  # not all integer literals: keep float64
            else:
                parts.append(t.astype(np.int64))
        return np.concatenate(parts)

    def _fast(self, chunk: bytes, usecols: list[int] | None,
              kw: dict[str, object]) -> _Block | None:
        from imunoise.recording.fastparse import parse_block

        plain = parse_block(chunk, self.n_columns, self.delimiter)
        if plain is not None:  # a plain numeric block: the compiled parser (same values)
            return _Block(plain if usecols is None else plain[:, usecols], None)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            try:
                values = np.loadtxt(io.BytesIO(chunk), dtype=np.float64, usecols=usecols,
                                    **kw)  # type: ignore[call-overload]
            except ValueError:
                return None
        width = len(usecols) if usecols is not None else self.n_columns
        if values.shape[0] == 0:
            return _Block(np.empty((0, width)), None)
        return _Block(values, None) if values.shape[1] == width else None

    @staticmethod
    def _exact(chunk: bytes, col: int, kw: dict[str, object]) -> np.ndarray | None:
        try:
            out = np.loadtxt(io.BytesIO(chunk), dtype=np.int64, usecols=[col],
                             **kw)  # type: ignore[call-overload]
        except (ValueError, OverflowError):
            return None
        return np.asarray(out, dtype=np.int64).reshape(-1)

    @staticmethod
    def _data_lines(chunk: bytes, n_lines: int) -> np.ndarray:
        """0-based indices (within ``chunk``) of the lines that hold data."""
        newlines = np.flatnonzero(np.frombuffer(chunk, dtype=np.uint8) == ord("\n"))
        starts = np.fromiter((m.start() for m in _SKIP_LINE.finditer(chunk)), dtype=np.int64)
        skip = np.searchsorted(newlines, starts)
        return np.setdiff1d(np.arange(n_lines), skip[skip < n_lines])

    def _slow(self, chunk: bytes, first_line: int, cols: list[int], exact_col: int | None,
              colname: Callable[[int], str]) -> tuple[_Block, np.ndarray]:
        """Line-by-line parse of one block; raises on the first bad line."""
        rows: list[list[float]] = []
        ints: list[int] | None = [] if exact_col is not None else None
        lines: list[int] = []
        delim = self.delimiter.encode() if self.delimiter else None
        for i, raw in enumerate(chunk.split(b"\n")):
            text = _content(raw)
            if not text:
                continue
            fields = text.split(delim) if delim else text.split()
            where = f"{self.label} line {first_line + i}"
            if len(fields) != self.n_columns:
                hint = (f" (as in the header on line {self.header_line})"
                        if self.fields is not None and self.header_line else "")
                raise RecordingError(f"{where}: expected {self.n_columns} columns{hint}, "
                                     f"got {len(fields)}")
            row: list[float] = []
            for j in cols:
                tok = fields[j].strip().strip(b'"').strip()
                token = _decode(tok)
                if not is_number(token):
                    hint = (" (decimal commas are not supported)"
                            if self.delimiter == ";" and "," in token else
                            " (an empty field; pick the channels with columns=...)"
                            if not token else "")
                    shown = token if len(token) <= 40 else token[:37] + "..."
                    raise RecordingError(f"{where}, column {colname(j)!r}: expected a number, "
                                         f"got {shown!r}{hint}")
                row.append(float(token))
            if ints is not None and exact_col is not None:
                tok = fields[cols[exact_col]].strip().strip(b'"').strip()
                if _INTEGER.fullmatch(tok):
                    ints.append(int(tok))
                else:
                    ints = None
            rows.append(row)
            lines.append(first_line + i)
        values = np.array(rows, dtype=np.float64).reshape(len(rows), len(cols))
        exact = None
        if ints is not None and exact_col is not None and values.size:
            if np.max(np.abs(values[:, exact_col])) >= _EXACT_INT_LIMIT:
                exact = np.array(ints, dtype=np.int64)
        return _Block(values, exact), np.array(lines, dtype=np.int64)


def open_text(path: Path, label: str, gz: bool) -> TextTable:
    """Open a (possibly gzip-compressed) text recording and analyse its header."""
    stream: BinaryIO = gzip.open(path, "rb") if gz else open(path, "rb")  # type: ignore[assignment]
    try:
        return TextTable(stream, label)
    except (OSError, EOFError, zlib.error) as exc:
        stream.close()
        raise RecordingError(f"{label}: cannot read the compressed data: {exc}") from exc
    except BaseException:
        stream.close()
        raise


class Reader:
    """Column labels of an opened source and a ``read`` returning the chosen columns."""

    fields: list[str]
    has_header: bool
    word: str  # "line" (text, 1-based) or "row" (arrays, 0-based index)

    def read(self, cols: list[int], exact_col: int | None, colname: Callable[[int], str],
             split_first: bool) -> tuple[np.ndarray | None, np.ndarray, np.ndarray | None,
                                         Callable[[int], int]]:
        """Columns ``cols`` as in :meth:`TextTable.read`, and row -> line (or row) number."""
        raise NotImplementedError

    def close(self) -> None:
        """Release the file (no-op for in-memory arrays)."""


class TextReader(Reader):
    word = "line"

    def __init__(self, path: Path, label: str, gz: bool) -> None:
        self._table = open_text(path, label, gz)
        self.has_header = self._table.fields is not None
        self.fields = self._table.fields or [f"c{j}" for j in range(self._table.n_columns)]

    def read(self, cols: list[int], exact_col: int | None, colname: Callable[[int], str],
             split_first: bool) -> tuple[np.ndarray | None, np.ndarray, np.ndarray | None,
                                         Callable[[int], int]]:
        first, values, exact, lines = self._table.read(cols, exact_col, colname, split_first)
        return first, values, exact, lines.line

    def close(self) -> None:
        self._table.close()


def open_source(path: Path, label: str) -> Reader:
    """Open a recording file of any accepted format (chosen by magic bytes, then suffix)."""
    from imunoise.recording import (
        arrays as _arrayio,  # imported here: its ArrayReader subclasses Reader above
    )

    try:
        with open(path, "rb") as fh:
            magic = fh.read(8)
    except FileNotFoundError as exc:
        raise RecordingError(f"{label}: no such file ({path})") from exc
    except OSError as exc:
        raise RecordingError(f"{label}: cannot open: {exc}") from exc
    gz = magic.startswith(b"\x1f\x8b")
    if gz:
        try:
            with gzip.open(path, "rb") as fh:
                magic = fh.read(8)
        except (OSError, EOFError) as exc:
            raise RecordingError(f"{label}: corrupt gzip file: {exc}") from exc
    if magic.startswith((b"\x93NUMPY", b"PK\x03\x04")):
        if gz:
            with gzip.open(path, "rb") as fh:
                return _arrayio.numpy_reader(fh.read(), label)
        return _arrayio.numpy_reader(path.read_bytes(), label)
    if path.suffix.lower() in (".npy", ".npz"):
        raise UnsupportedFormatError(f"{label} is not a NumPy .npy/.npz file (bad magic bytes)")
    return TextReader(path, label, gz)
