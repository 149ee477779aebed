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

Every read stays within a :class:`~imunoise.recording.limits.ReadLimits` (``limits=``; the
generous :data:`~imunoise.recording.limits.DEFAULT_LIMITS` when None): the decompressed bytes are
counted as they are read (:class:`~imunoise.recording.limits.BudgetStream`), the header scan stops
at ``max_header_bytes``, each block gets a compiled line census
(:func:`imunoise.recording.fastparse.scan_lines`: line lengths, runs of blank/comment lines, data
lines) before it is parsed, rows are counted per block, and the line that completes a block is
read with a bounded ``readline``, so an endless line is refused after ``max_line_bytes``. Header
fields, units and number sniffing are parsed in linear time (no backtracking regular
expressions), and a header field is at most ``max_field_chars`` characters.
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
from imunoise.recording.limits import DEFAULT_LIMITS, BudgetStream, ReadLimits, format_bytes, refuse

__all__ = ["CHUNK_BYTES", "LineMap", "Reader", "TextTable", "check_fields", "is_number",
           "open_source", "resolve", "sniff_binary", "split_name_unit"]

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
# No two parts can match the same digit (a digit run, then an optional "." + run, then an
# optional exponent): a failing match backtracks O(1) per digit, so the test is linear.
_NUMBER = re.compile(r"[+-]?(?:(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?|nan|inf|infinity)", re.I)
#: Longest token :func:`is_number` examines, characters (Python's int() digit limit).
_MAX_NUMBER_CHARS = 4300
_INTEGER = re.compile(rb"[+-]?\d+")
_BLANKS = re.compile(rb"[ \t\r\f\v]*")
_WORD = re.compile(r"[^\s\[(]+")
_SPACES = re.compile(r"\s*")
_EXACT_INT_LIMIT = 2.0**53
#: Unit suffixes recognised after the last underscore of a name (``wx_dps``, ``time_ns``).
_SUFFIX_UNITS: dict[str, str] = {
    "dps": "deg/s", "mdps": "mdps", "dph": "deg/h", "degps": "deg/s", "rads": "rad/s",
    "radps": "rad/s", "mps2": "m/s^2", "ms2": "m/s^2", "g": "g", "mg": "mg", "ug": "ug",
    "s": "s", "ms": "ms", "us": "us", "ns": "ns",
}


def _name_unit(field: str) -> tuple[str, str | None]:
    """``"gx [deg/s]"`` -> ``("gx", "deg/s")``: the unit is the text between the first ``[`` or
    ``(`` after the last inner ``]``/``)`` and a closing ``]``/``)`` that ends the field; a
    field without one (or with nothing before it) is all name. Linear time (str methods)."""
    text = field.rstrip()
    if not text.endswith(("]", ")")):
        return field.strip(), None
    inner = text[:-1]
    after = max(inner.rfind("]"), inner.rfind(")")) + 1
    opens = [i for i in (inner.find("[", after), inner.find("(", after)) if i >= 0]
    if not opens:
        return field.strip(), None
    name = inner[:min(opens)].strip()
    if not name:
        return field.strip(), None
    return name, inner[min(opens) + 1:].strip() or None


def split_name_unit(fields: Sequence[str]) -> tuple[list[str], list[str | None]]:
    """Bare names and header units of header fields or array keys (linear time)."""
    names: list[str] = []
    units: list[str | None] = []
    for f in fields:
        name, unit = _name_unit(f)
        names.append(name)
        units.append(unit)
    bases: dict[str, int] = {}
    for nm in names:
        b = nm.rpartition("_")[0]
        bases[b] = bases.get(b, 0) + 1
    present = set(names)
    for i, (nm, un) in enumerate(zip(names, units, strict=True)):
        base, sep, suffix = nm.rpartition("_")
        if un is None and sep and base and suffix.lower() in _SUFFIX_UNITS:
            if base not in present and bases.get(base, 0) == 1:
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
    """Whether ``token`` (already stripped) is a decimal float literal, nan or inf (linear
    time; a token longer than 4300 characters is not a number here)."""
    return len(token) <= _MAX_NUMBER_CHARS and _NUMBER.fullmatch(token) is not None


def check_fields(fields: Sequence[str], label: str, limits: ReadLimits,
                 line: int | None = None) -> None:
    """Refuse more than ``max_columns`` fields or a field longer than ``max_field_chars``."""
    where = f"{label} line {line}" if line is not None else label
    if len(fields) > limits.max_columns:
        raise refuse(label, f"{len(fields)} columns, more than {limits.max_columns}",
                     "max_columns", limits.max_columns, line)
    for j, f in enumerate(fields):
        if len(f) > limits.max_field_chars:
            raise refuse(where, f"the header of column {j} (0-based), {f[:16] + '...'!r}, has "
                         f"{len(f)} characters, more than {limits.max_field_chars}",
                         "max_field_chars", limits.max_field_chars)


def _header_words(text: str) -> list[str]:
    r"""Whitespace-separated header fields, a bracketed unit joined to its name
    (``"t [s] gx (deg/s)"`` -> ``["t [s]", "gx (deg/s)"]``), in linear time.

    The same fields as ``re.findall(r"[^\s\[(]+(?:\s*[\[(][^\])]*[\])])?|[\[(][^\])]*[\])]")``
    (the former pattern, quadratic on ``"gx" + " (" * n``): the next closing bracket is looked
    up once per position passed, never re-scanned.
    """
    out: list[str] = []
    n = len(text)
    pos = 0
    closer = -1  # index of the next ']' or ')' at or after pos (n: none), computed lazily

    def next_closer(i: int) -> int:
        nonlocal closer
        if closer < i:
            a, b = text.find("]", i), text.find(")", i)
            closer = min(x for x in (a, b, n) if x >= 0)
        return closer

    while pos < n:
        m = _WORD.match(text, pos)
        if m is not None:  # a word, optionally followed by a bracketed unit
            end = m.end()
            after = _SPACES.match(text, end).end()  # type: ignore[union-attr]
            if after < n and text[after] in "[(":
                c = next_closer(after + 1)
                if c < n:
                    end = c + 1
            out.append(text[pos:end])
            pos = end
        elif text[pos] in "[(":  # a bare bracketed group
            c = next_closer(pos + 1)
            if c < n:
                out.append(text[pos:c + 1])
                pos = c + 1
            else:
                pos += 1
        else:  # whitespace
            pos = _SPACES.match(text, pos).end() or pos + 1  # type: ignore[union-attr]
    return out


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


def _long_line(chunk: bytes, limit: int) -> int | None:
    """Byte offset of the first line of ``chunk`` longer than ``limit`` bytes (newline
    excluded), or None; about 2 x len(chunk) / limit ``rfind`` calls."""
    n = len(chunk)
    pos = 0
    while n - pos > limit:
        nl = chunk.rfind(b"\n", pos, pos + limit + 1)
        if nl < 0:
            return pos
        pos = nl + 1
    return None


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
        parts = _header_words(text) if header else text.split()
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
    limits : ReadLimits, optional
        Read budgets (default :data:`~imunoise.recording.limits.DEFAULT_LIMITS`).
    """

    def __init__(self, stream: BinaryIO, label: str, limits: ReadLimits | None = None) -> None:
        self.limits = lim = limits or DEFAULT_LIMITS
        self._stream: BinaryIO = BudgetStream(stream, lim.max_bytes, label)  # type: ignore[assignment]
        stream = self._stream
        self.label = label
        # The header scan reads small pieces (HEAD_BYTES, doubling): the data region is then
        # read in blocks of block_bytes, so a streaming reader never holds CHUNK_BYTES at once.
        step = HEAD_BYTES
        head = stream.read(step)
        eof = not head
        while not head.strip() and not eof:  # leading blank lines: read on
            if len(head) > lim.max_header_bytes:
                raise refuse(label, f"no data in the first {format_bytes(len(head))} (blank "
                             "lines only)", "max_header_bytes", lim.max_header_bytes)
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
            if pos > lim.max_header_bytes:
                if len(content) >= 2:
                    break  # enough to go on: the header and a data line
                raise refuse(label, f"no data line in the first {format_bytes(pos)} (comments,"
                             " blanks or a header only)", "max_header_bytes",
                             lim.max_header_bytes, len(starts) + 1)
            end = head.find(b"\n", pos)
            if end < 0 and len(head) - pos > lim.max_line_bytes:
                raise refuse(label, f"a line longer than {format_bytes(lim.max_line_bytes)}",
                             "max_line_bytes", lim.max_line_bytes, len(starts) + 1)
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
            first = _BLANKS.match(head, pos, stop).end()  # type: ignore[union-attr]
            if first < stop and head[first] != 0x23:  # something besides blanks or a comment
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
            check_fields(self.fields, label, lim, self.header_line or first_i)
        if not [i for i in content if i >= data_i]:
            raise RecordingError(f"{label} has a header but no data rows")
        if self.fields is not None:
            self.n_columns = len(self.fields)
        else:
            self.n_columns = len(_split(sample[0], self.delimiter))
            check_fields([], label, lim)
            if self.n_columns > lim.max_columns:
                raise refuse(label, f"{self.n_columns} columns, more than {lim.max_columns}",
                             "max_columns", lim.max_columns, first_i + 1)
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

    def _chunks(self) -> Iterator[tuple[bytes, int]]:
        """Newline-terminated blocks of about CHUNK_BYTES (the last one may lack the newline)
        and the number of lines before each. The line completing a block is read with a bounded
        ``readline``: a line longer than ``max_line_bytes`` is refused, not read."""
        block = self._rest
        self._rest = b""
        limit = self.limits.max_line_bytes
        before = self._first_line - 1
        try:
            while True:
                if not block:
                    block = self._stream.read(self.block_bytes)
                    if not block:
                        return
                if not block.endswith(b"\n"):
                    partial = len(block) - (block.rfind(b"\n") + 1)
                    tail = self._stream.readline(max(limit - partial + 1, 1))
                    block += tail
                    if not block.endswith(b"\n") and partial + len(tail) > limit:
                        raise refuse(self.label, "a line longer than "
                                     f"{format_bytes(limit)}", "max_line_bytes", limit,
                                     before + block.count(b"\n") + 1)
                n_newlines = block.count(b"\n")
                if len(block) > 4096 or block.strip():
                    yield block, before
                before += n_newlines
                block = b""
        except (OSError, EOFError, zlib.error) as exc:
            raise RecordingError(f"{self.label}: cannot read the data: "
                                 f"{type(exc).__name__}: {exc}") from exc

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
        from imunoise.recording.fastparse import (
            SCAN_BLANK_RUN,
            SCAN_LONG_LINE,
            SCAN_OK,
            parse_block,
            scan_lines,
        )

        lim = self.limits
        carry = 0  # bytes of the blank/comment run that ended the previous block
        n_rows = 0
        for chunk, before in self._chunks():
            line = before + 1
            plain = parse_block(chunk, self.n_columns, self.delimiter)
            if plain is not None:  # every line a data line: only the line lengths to check
                at = _long_line(chunk, lim.max_line_bytes)
                status = SCAN_LONG_LINE if at is not None else SCAN_OK
                at = chunk.count(b"\n", 0, at) if at is not None else 0
                n_lines = n_data = plain.shape[0]
                run = 0
            else:
                status, at, n_lines, n_data, run, _ = scan_lines(
                    chunk, lim.max_line_bytes, lim.max_blank_bytes, carry)
            if status == SCAN_LONG_LINE:
                raise refuse(self.label, f"a line longer than {format_bytes(lim.max_line_bytes)}",
                             "max_line_bytes", lim.max_line_bytes, line + at)
            if status == SCAN_BLANK_RUN:
                raise refuse(self.label, f"more than {format_bytes(lim.max_blank_bytes)} of "
                             "consecutive blank or comment lines", "max_blank_bytes",
                             lim.max_blank_bytes, line + at)
            carry = run
            if n_rows + n_data > lim.max_rows:
                idx = scan_lines(chunk, lim.max_line_bytes, lim.max_blank_bytes, 0, True)[5]
                assert idx is not None
                raise refuse(self.label, f"more than {lim.max_rows} data rows",
                             "max_rows", lim.max_rows, line + int(idx[lim.max_rows - n_rows]))
            n_rows += n_data
            if n_data == 0:  # only blanks and comments: nothing to parse
                continue
            block = self._fast(chunk, cols if use_sub else None, kw, plain)
            if block is not None and not use_sub and not everything:
                block = _Block(block.values[:, cols], None)
            if block is not None and use_sub and self.delimiter is not None:
                expected = block.values.shape[0] * (self.n_columns - 1)
                if chunk.count(self.delimiter.encode()) != expected:
                    block = None  # extra or missing columns somewhere, or commas in comments
            rows: int | np.ndarray = line
            if block is not None and block.values.shape[0] != n_lines:
                data_lines = self._data_lines(chunk)
                if data_lines.size != block.values.shape[0]:
                    block = None
                rows = data_lines + line
            if block is None:
                block, rows = self._slow(chunk, line, cols, exact_col, colname)
            elif exact_col is not None and block.values.size:
                if np.max(np.abs(block.values[:, exact_col])) >= _EXACT_INT_LIMIT:
                    block.exact = self._exact(chunk, cols[exact_col], kw)
            yield block, rows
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

    def _fast(self, chunk: bytes, usecols: list[int] | None, kw: dict[str, object],
              plain: np.ndarray | None = None) -> _Block | None:
        """The block by the compiled parser (``plain``: its result, when already run), else by
        :func:`numpy.loadtxt`; None when neither reads it whole."""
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

    def _data_lines(self, chunk: bytes) -> np.ndarray:
        """0-based indices (within ``chunk``) of the lines that hold data (compiled, linear)."""
        from imunoise.recording.fastparse import scan_lines

        idx = scan_lines(chunk, len(chunk) + 1, len(chunk) + 1, 0, True)[5]
        assert idx is not None
        return idx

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
                if len(tok) > self.limits.max_token_bytes:
                    raise refuse(f"{where}, column {colname(j)!r}", f"a field of {len(tok)} "
                                 f"bytes, more than {self.limits.max_token_bytes}",
                                 "max_token_bytes", self.limits.max_token_bytes)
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


def open_text(path: Path, label: str, gz: bool, limits: ReadLimits | None = None) -> TextTable:
    """Open a (possibly gzip-compressed) text recording and analyse its header."""
    stream: BinaryIO = gzip.open(path, "rb") if gz else open(path, "rb")  # type: ignore[assignment]
    try:
        return TextTable(stream, label, limits)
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

    def __init__(self, path: Path, label: str, gz: bool, limits: ReadLimits | None = None) -> None:
        self._table = open_text(path, label, gz, limits)
        self.has_header = self._table.fields is not None
        self.fields = self._table.fields or [f"c{j}" for j in range(self._table.n_columns)]

    def read(self, cols: list[int], exact_col: int | None, colname: Callable[[int], str],
             split_first: bool) -> tuple[np.ndarray | None, np.ndarray, np.ndarray | None,
                                         Callable[[int], int]]:
        first, values, exact, lines = self._table.read(cols, exact_col, colname, split_first)
        return first, values, exact, lines.line

    def close(self) -> None:
        self._table.close()


def open_source(path: Path, label: str, limits: ReadLimits | None = None) -> Reader:
    """Open a recording file of any accepted format (chosen by magic bytes, then suffix),
    within ``limits`` (default :data:`~imunoise.recording.limits.DEFAULT_LIMITS`)."""
    from imunoise.recording import (
        arrays as _arrayio,  # imported here: its ArrayReader subclasses Reader above
    )

    limits = limits or DEFAULT_LIMITS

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
    if gz and magic.startswith((b"#ROSBAG", b"\x89MCAP", b"SQLite f")):
        raise UnsupportedFormatError(f"{label} is a gzip-compressed ROS bag; decompress it "
                                     "first (bags are read uncompressed)")
    if magic.startswith((b"\x93NUMPY", b"PK\x03\x04")):
        reader = _arrayio.open_arrays(path, label, gz, magic.startswith(b"PK"), limits)
        check_fields(reader.fields, label, limits)
        return reader
    if path.suffix.lower() in (".npy", ".npz"):
        raise UnsupportedFormatError(f"{label} is not a NumPy .npy/.npz file (bad magic bytes)")
    return TextReader(path, label, gz, limits)
