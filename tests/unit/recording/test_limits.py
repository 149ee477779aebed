"""Read budgets of the recording readers (issue 12): bombs, lying headers, super-linear text.

Each attack is built here, small on disk and in this process's memory (decompression bombs are
concatenated gzip members or repeated DEFLATE blocks of one compressed MiB), and must be refused
with a :class:`LimitExceededError` / :class:`RecordingError` naming the problem and the limit,
in under :data:`SECONDS` and :data:`PEAK_BYTES` of traced allocations (``tracemalloc``, which
numpy's data buffers report to). Ordinary files load as before under tight limits too.
"""

from __future__ import annotations

import gzip
import random
import re
import struct
import time
import tracemalloc
import zlib
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest

from imunoise.errors import InputError, LimitExceededError, RecordingError
from imunoise.recording import DEFAULT_LIMITS, ReadLimits, load
from imunoise.recording import text as _textio
from imunoise.recording.limits import format_bytes
from imunoise.recording.npyformat import parse_header

#: Time budget of one refused attack, s.
SECONDS = 1.0
#: Memory budget of one refused attack (tracemalloc peak), bytes.
PEAK_BYTES = 64 << 20
MiB = 1 << 20
GiB = 1 << 30
#: What a server would pass.
SERVICE = ReadLimits(max_bytes=64 * MiB, max_rows=10**7, max_columns=256,
                     max_line_bytes=64 << 10, max_blank_bytes=1 * MiB, max_header_bytes=1 * MiB)
ROWS = "t [s],gx [deg/s],ax [g]\n" + "".join(f"{i / 100},0.1,1.0\n" for i in range(20))
OPTS = {"gyro_unit": "deg/s", "accel_unit": "g", "rate": 100.0}
pytestmark = pytest.mark.filterwarnings("ignore::imunoise.recording.RecordingWarning")


def _budget(fn: Callable[[], object]) -> tuple[BaseException | None, float, int]:
    """Run ``fn`` twice: (exception or None, seconds of a plain run, tracemalloc peak bytes of
    a traced run; tracing slows Python code down, so it is not timed)."""
    errors: list[BaseException | None] = []
    seconds = 0.0
    for traced in (False, True):
        if traced:
            tracemalloc.start()
        t0 = time.perf_counter()
        try:
            fn()
            errors.append(None)
        except Exception as exc:
            errors.append(exc)
        if not traced:
            seconds = time.perf_counter() - t0
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert type(errors[0]) is type(errors[1]), errors
    return errors[0], seconds, peak


def _refused(path: Path, pattern: str, limits: ReadLimits | None = SERVICE,
             cls: type[BaseException] = LimitExceededError, **opts: object) -> str:
    """Assert that loading ``path`` raises ``cls`` matching ``pattern`` within the budgets."""
    error, seconds, peak = _budget(lambda: load(path, limits=limits, **{**OPTS, **opts}))
    assert isinstance(error, cls), f"expected {cls.__name__}, got {error!r}"
    message = str(error)
    assert re.search(pattern, message), message
    assert seconds < SECONDS, f"{path.name}: refused after {seconds:.3f} s (budget {SECONDS} s)"
    assert peak < PEAK_BYTES, (f"{path.name}: peak {peak / MiB:.1f} MiB of allocations "
                               f"(budget {PEAK_BYTES / MiB:.0f} MiB) in {seconds:.3f} s")
    assert "Traceback" not in message and " object at 0x" not in message, message
    assert str(path.parent) not in message, message
    return message


@pytest.fixture(scope="module", autouse=True)
def _warm(tmp_path_factory: pytest.TempPathFactory) -> None:
    """Compile the numba kernels once, outside the timed sections."""
    path = tmp_path_factory.mktemp("warm") / "w.csv"
    path.write_text(ROWS + "# c\n\n" + "0.2,0.1,1.0\n".replace("0.2", "0.20"))
    load(path, **OPTS)


def _gz_members(first: bytes, block: bytes, count: int) -> Iterator[bytes]:
    """A gzip file of ``first`` + ``count`` x ``block`` as concatenated members (one
    compressed copy of ``block``, so building the file costs nothing)."""
    yield gzip.compress(first)
    member = gzip.compress(block, compresslevel=9)
    for _ in range(count):
        yield member


def _write(path: Path, pieces: Iterator[bytes] | bytes) -> Path:
    with open(path, "wb") as fh:
        if isinstance(pieces, bytes):
            fh.write(pieces)
        else:
            for p in pieces:
                fh.write(p)
    return path


def _npy_header(shape: str, descr: str = "'<f8'", version: int = 1) -> bytes:
    text = f"{{'descr': {descr}, 'fortran_order': False, 'shape': {shape}, }}".encode()
    prefix = 10 if version == 1 else 12
    text += b" " * (-(prefix + len(text) + 1) % 64) + b"\n"
    size = struct.pack("<H" if version == 1 else "<I", len(text))
    return b"\x93NUMPY" + bytes([version, 0]) + size + text


def _deflate_zeros(first: bytes, mib: int) -> tuple[bytes, int, int]:
    """A raw DEFLATE stream of ``first`` + ``mib`` MiB of zeros: (stream, size, crc32)."""
    block = bytes(MiB)
    comp = zlib.compressobj(9, zlib.DEFLATED, -15)
    head = comp.compress(first) + comp.flush(zlib.Z_FULL_FLUSH)
    piece = comp.compress(block) + comp.flush(zlib.Z_FULL_FLUSH)  # the same after a full flush
    crc = zlib.crc32(first)
    for _ in range(mib):
        crc = zlib.crc32(block, crc)
    return head + piece * mib + comp.flush(), len(first) + mib * MiB, crc


def _zip(name: str, stream: bytes, size: int, crc: int, declared: int | None = None) -> bytes:
    """A one-member DEFLATE zip; ``declared``: the (lying) uncompressed size in its headers."""
    usize = size if declared is None else declared
    fname = name.encode()
    local = struct.pack("<IHHHHHIIIHH", 0x04034B50, 20, 0, 8, 0, 0x21, crc, len(stream), usize,
                        len(fname), 0) + fname
    central = struct.pack("<IHHHHHHIIIHHHHHII", 0x02014B50, 20, 20, 0, 8, 0, 0x21, crc,
                          len(stream), usize, len(fname), 0, 0, 0, 0, 0, 0) + fname
    offset = len(local) + len(stream)
    end = struct.pack("<IHHHHIIH", 0x06054B50, 0, 0, 1, 1, len(central), offset, 0)
    return local + stream + central + end


# --------------------------------------------------------------------- decompression bombs


def test_gzip_bomb_of_one_endless_line(tmp_path: Path) -> None:
    path = _write(tmp_path / "zeros.csv.gz", _gz_members(ROWS.encode(), b"0" * MiB, 1024))
    assert path.stat().st_size < 2 * MiB
    _refused(path, r"zeros.csv.gz line 22: a line longer than 64 KiB \(limit "
                   r"max_line_bytes=65536\)")
    _refused(path, r"line 22: a line longer than 1 MiB \(limit max_line_bytes=1048576\)",
             limits=None)


@pytest.mark.parametrize("extra", ["", "# a comment\n"])
def test_long_line_inside_a_block(tmp_path: Path, extra: str) -> None:
    """A 2 MiB line of leading zeros (a valid number) read inside one block: the compiled
    parser's block (``extra`` empty) and the general one (a comment in the block)."""
    text = ROWS + extra + "0" * (2 * MiB) + "0.2,0.1,1.0\n" + "0.21,0.1,1.0\n"
    path = _write(tmp_path / "long.csv", text.encode())
    _refused(path, rf"long.csv line {22 + len(extra) // 12}: a line longer than 1 MiB \(limit "
                   r"max_line_bytes=1048576\)", limits=None)
    assert load(path, **OPTS, limits=ReadLimits(max_line_bytes=3 * MiB)).n_samples == 22


def test_gzip_bomb_of_blank_lines(tmp_path: Path) -> None:
    path = _write(tmp_path / "blank.csv.gz", _gz_members(ROWS.encode(), b"\n" * MiB, 1024))
    _refused(path, r"blank.csv.gz line \d+: more than 1 MiB of consecutive blank or comment "
                   r"lines \(limit max_blank_bytes=1048576\)")


def test_gzip_bomb_of_data_passes_max_bytes(tmp_path: Path) -> None:
    rows = "".join(f"{i / 100},0.1,1.0\n" for i in range(20, 20 + 40_000)).encode()  # ~ 0.6 MiB
    path = _write(tmp_path / "upload.csv.gz", _gz_members(ROWS.encode(), rows, 200))
    message = _refused(path, r"upload.csv.gz: more than 4 MiB of decompressed data \(limit "
                             r"max_bytes=4194304\)", limits=ReadLimits(max_bytes=4 * MiB))
    _refused(path, r"upload.csv.gz line 100002: more than 100000 data rows \(limit "
                   r"max_rows=100000\)", limits=ReadLimits(max_rows=10**5))
    assert "line" not in message.split(":")[0]


def test_blank_lines_after_the_data(tmp_path: Path) -> None:
    path = tmp_path / "blank24.csv"
    _write(path, iter([ROWS.encode()] + [b"\n" * MiB] * 24))
    _refused(path, r"blank24.csv line 1048598: more than 1 MiB of consecutive blank")
    error, seconds, peak = _budget(lambda: load(path, **OPTS))  # the CLI's budget allows it
    assert error is None, error
    assert seconds < SECONDS, f"24 MiB of blank lines read in {seconds:.3f} s"
    assert peak < PEAK_BYTES, f"peak {peak / MiB:.1f} MiB reading 24 MiB of blank lines"


def test_blank_run_spanning_blocks(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(_textio, "CHUNK_BYTES", 4096)
    monkeypatch.setattr(_textio, "HEAD_BYTES", 1024)
    text = ROWS + "# x\n" * 3000 + "0.2,0.1,1.0\n"  # 12 000 bytes over several blocks
    path = _write(tmp_path / "c.csv", text.encode())
    _refused(path, r"c.csv line \d+: more than 10 KiB of consecutive blank or comment lines",
             limits=ReadLimits(max_blank_bytes=10 << 10))
    assert load(path, **OPTS, limits=ReadLimits(max_blank_bytes=12 << 10)).n_samples == 21


def test_npy_gz_bomb(tmp_path: Path) -> None:
    head = _npy_header("(44739242, 3)")
    path = _write(tmp_path / "big.npy.gz", _gz_members(head, bytes(MiB), 1024))
    _refused(path, r"big.npy.gz: the .npy header declares shape \(44739242, 3\) of <f8 values, "
                   r"(1 GiB|1024 MiB); more than 64 MiB of data \(limit max_bytes=67108864\)")


def test_npy_gz_whose_data_do_not_stop(tmp_path: Path) -> None:
    head = _npy_header("(8, 3)")  # a small header, then a GiB of trailing bytes: never read
    path = _write(tmp_path / "tail.npy.gz", _gz_members(head + bytes(192), bytes(MiB), 1024))
    error, seconds, peak = _budget(lambda: load(path, **OPTS, limits=SERVICE, min_samples=2))
    assert error is None and seconds < SECONDS and peak < PEAK_BYTES, (error, seconds, peak)


def test_npz_bomb(tmp_path: Path) -> None:
    stream, size, crc = _deflate_zeros(_npy_header("(134217728,)"), 1024)
    path = _write(tmp_path / "big.npz", _zip("gx.npy", stream, size, crc))
    assert path.stat().st_size < 2 * MiB
    _refused(path, r"big.npz: the archive directory declares 1 GiB of decompressed data, more "
                   r"than 64 MiB \(limit max_bytes=67108864\)")
    # the directory lies (1 KiB): the member's own header is checked before its data
    path = _write(tmp_path / "liar.npz", _zip("gx.npy", stream, size, crc, declared=MiB))
    _refused(path, r"liar.npz member 'gx': the .npy header declares shape \(134217728,\) .*"
                   r"(1 GiB|1024 MiB); more than 64 MiB of data \(limit max_bytes=67108864\)")


# ---------------------------------------------------------------------- lying .npy headers


def test_npy_header_claiming_1e11_rows(tmp_path: Path) -> None:
    path = _write(tmp_path / "lie.npy", _npy_header("(100000000000, 3)") + bytes(1000))
    _refused(path, r"lie.npy: the .npy header declares shape \(100000000000, 3\) of <f8 values"
                   r", 2235 GiB; more than 64 GiB of data \(limit max_bytes=68719476736\)",
             limits=None)
    path = _write(tmp_path / "short.npy", _npy_header("(1000000000, 3)") + bytes(1000))
    _refused(path, r"short.npy: truncated .npy file: the header declares shape \(1000000000, 3\)"
                   r" \(24000000000 bytes of data\) but the file holds 1000", limits=None,
             cls=RecordingError)
    path = _write(tmp_path / "rows.npy", _npy_header("(20000000, 1)") + bytes(1000))
    _refused(path, r"rows.npy: 20000000 rows declared, more than 10000000 \(limit "
                   r"max_rows=10000000\)", limits=ReadLimits(max_rows=10**7))


@pytest.mark.parametrize("shape,descr,why", [
    ("(1+1, 3)", "'<f8'", "unexpected text"),
    ("(2, 3)", "__import__('os')", "unexpected text"),
    ("(2, 3)", "{'a': 1}", "'descr' must be a dtype string"),
    ("(10000000000000000000000000000, 3)", "'<f8'", "below 2\\*\\*63"),
    ("(" * 5000 + ")" * 5000, "'<f8'", "'shape' must be a tuple"),
    ("(1, 1, 1, 1, 1, 1, 1, 1, 1)", "'<f8'", "at most 8 dimensions"),
    ("(2, 3)", "[('a', '<f8'), ('b', ('<f8', (2,)))]", "must be a \\(name string"),
    ("(2, 3)", "'<f8\\x00'", "unexpected text"),
    ("(2, 3)", "'|V8'", "not a plain numeric"),
])
def test_npy_headers_that_are_not_plain_literals(tmp_path: Path, shape: str, descr: str,
                                                 why: str) -> None:
    path = _write(tmp_path / "expr.npy", _npy_header(shape, descr) + bytes(48))
    message = _refused(path, why, limits=None, cls=RecordingError)
    assert "<ast" not in message


def test_npy_header_parser_accepts_what_numpy_writes(tmp_path: Path) -> None:
    for arr in (np.zeros((3, 2)), np.zeros(4, dtype=">i4"), np.zeros((2, 3), order="F"),
                np.zeros(3, dtype=[("t", "<f8"), ("gx", "<f4")]), np.array(["a", "bc"]),
                np.zeros((0, 5), dtype="u1"), np.zeros((2, 2), dtype="?")):
        path = tmp_path / "a.npy"
        np.save(path, arr)
        raw = path.read_bytes()
        n = int.from_bytes(raw[8:10], "little")
        head = parse_header(raw[10:10 + n].decode("latin-1"), "a.npy", 10 + n)
        assert (head.dtype, head.shape, head.header_bytes) == (arr.dtype, arr.shape, 10 + n)
        assert head.fortran_order == (arr.ndim > 1 and arr.flags.f_contiguous
                                      and not arr.flags.c_contiguous)


def test_npy_versions_2_and_3(tmp_path: Path) -> None:
    data = np.arange(60.0).reshape(20, 3)
    for version in (2, 3):
        path = _write(tmp_path / f"v{version}.npy",
                      _npy_header("(20, 3)", version=version) + data.tobytes())
        rec = load(path, time_column=0, gyro_unit="rad/s", kinds={"c1": "gyro", "c2": "gyro"},
                   min_samples=2, limits=SERVICE)
        np.testing.assert_array_equal(rec.data, data[:, 1:])


# ------------------------------------------------------------------ super-linear user text


def test_header_unit_with_60000_open_parens(tmp_path: Path) -> None:
    path = _write(tmp_path / "p.csv", ("t,gx [deg/s" + "(" * 60_000 + "\n" + ROWS[24:]).encode())
    for limits in (SERVICE, None):
        _refused(path, r"p.csv line 1: the header of column 1 \(0-based\), 'gx \[deg/s\(+\.\.\.', "
                       r"has 60009 characters, more than 256 \(limit max_field_chars=256\)",
                 limits=limits)


def test_header_of_a_name_and_20000_space_parens(tmp_path: Path) -> None:
    path = _write(tmp_path / "s.csv", ("t,gx" + " (" * 20_000 + "\n" + ROWS[24:]).encode())
    _refused(path, r"s.csv line 1: the header of column 1 .*40002 characters.*max_field_chars",
             limits=None)
    blank = _write(tmp_path / "w.csv", ("t gx" + " (" * 20_000 + "\n"
                                        + ROWS[24:].replace(",", " ")).encode())
    error, seconds, peak = _budget(lambda: load(blank, **OPTS, limits=SERVICE))
    assert seconds < SECONDS and peak < PEAK_BYTES, (error, seconds, peak)


def test_a_30000_digit_token(tmp_path: Path) -> None:
    digits = "1" * 30_000
    bad = _write(tmp_path / "d.csv", (ROWS + f"0.2,{digits}x,1.0\n").encode())
    _refused(bad, r"d.csv line 22, column 'gx': a field of 30001 bytes, more than 4096 \(limit "
                  r"max_token_bytes=4096\)", limits=None)
    first = _write(tmp_path / "h.csv", (f"{digits}x,2,3\n" + ROWS[24:]).encode())
    _refused(first, r"h.csv line 1, column 'c0': a field of 30001 bytes, more than 4096",
             limits=None)
    assert not _textio.is_number(digits + "x") and not _textio.is_number(digits * 2)
    t0 = time.perf_counter()
    assert _textio.is_number(digits[:4000]) and not _textio.is_number(digits[:4000] + "x")
    assert time.perf_counter() - t0 < 0.1


def test_header_scan_and_columns_limits(tmp_path: Path) -> None:
    path = _write(tmp_path / "c.csv", (("# " + "x" * 998 + "\n") * 1200 + ROWS).encode())
    _refused(path, r"c.csv line \d+: no data line in the first 1 MiB .*\(limit "
                   r"max_header_bytes=1048576\)")
    assert load(path, **OPTS).n_samples == 20
    wide = ",".join(f"c{j}" for j in range(300)) + "\n" + ("1," * 299 + "1\n") * 20
    _refused(_write(tmp_path / "w.csv", wide.encode()), r"w.csv line 1: 300 columns, more than "
                                                        r"256 \(limit max_columns=256\)")
    rows = _write(tmp_path / "r.csv", ROWS.encode())
    _refused(rows, r"r.csv line 12: more than 10 data rows \(limit max_rows=10\)",
             limits=ReadLimits(max_rows=10), min_samples=2)


# ----------------------------------------------------------- ordinary files: as before


def test_ordinary_files_load_the_same_under_tight_limits(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    table = np.column_stack([np.arange(500) / 100, rng.standard_normal((500, 2))])
    text = "t [s],gx [deg/s],ax [g]\n" + "\n".join(
        ",".join(repr(float(v)) for v in row) for row in table) + "\n"
    files = [_write(tmp_path / "a.csv", text.encode()),
             _write(tmp_path / "a.csv.gz", gzip.compress(text.encode())),
             _write(tmp_path / "w.txt", text.replace(",", "  ").encode())]
    np.save(tmp_path / "a.npy", table)
    np.savez(tmp_path / "a.npz", data=table, names=np.array(["t", "gx", "ax"]),
             units=np.array(["s", "deg/s", "g"]))
    np.savez_compressed(tmp_path / "b.npz", t=table[:, 0], gx=table[:, 1], ax=table[:, 2])
    _write(tmp_path / "a.npy.gz", gzip.compress((tmp_path / "a.npy").read_bytes()))
    files += [tmp_path / n for n in ("a.npy", "a.npz", "b.npz", "a.npy.gz")]
    for path in files:
        kw: dict[str, object] = {"gyro_unit": "deg/s", "accel_unit": "g"}
        if path.name.startswith(("a.npy", "b.npz")):
            kw = {**kw, "time_column": 0, "kinds": {"c1": "gyro", "c2": "accel"}}
            if path.name == "b.npz":
                kw["kinds"] = {"gx": "gyro", "ax": "accel"}
        if path.name == "a.npz":
            kw = {}
        plain = load(path, **kw)  # type: ignore[arg-type]
        tight = load(path, limits=SERVICE, **kw)  # type: ignore[arg-type]
        np.testing.assert_array_equal(plain.data, tight.data)
        np.testing.assert_allclose(plain.data[:, 0], table[:, 1] * np.pi / 180, rtol=1e-15)
        assert plain.names == tight.names and plain.units == tight.units


def test_read_limits_are_checked() -> None:
    assert DEFAULT_LIMITS == ReadLimits() and DEFAULT_LIMITS.max_bytes == 64 * GiB
    with pytest.raises(InputError, match=r"ReadLimits\.max_rows must be an integer >= 1"):
        ReadLimits(max_rows=0)
    with pytest.raises(InputError, match="max_token_bytes must be <= 4300"):
        ReadLimits(max_token_bytes=5000)
    with pytest.raises(RecordingError, match="limits must be a ReadLimits"):
        load("x.csv", limits={"max_bytes": 1})  # type: ignore[arg-type]
    assert format_bytes(64 * MiB) == "64 MiB" and format_bytes(100) == "100 bytes"
    with pytest.raises(AttributeError):
        DEFAULT_LIMITS.max_bytes = 1  # type: ignore[misc]


# ------------------------------------------ the linear parsers match the former patterns

_OLD_WS = re.compile(r"[^\s\[(]+(?:\s*[\[(][^\])]*[\])])?|[\[(][^\])]*[\])]")
_OLD_UNIT = re.compile(r"^(.*?)\s*[\[(]\s*([^\])]*?)\s*[\])]\s*$")
_OLD_NUMBER = re.compile(r"[+-]?(?:(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|nan|inf|infinity)",
                         re.I)


def _old_split(fields: list[str]) -> list[tuple[str, str | None]]:
    out: list[tuple[str, str | None]] = []
    for f in fields:
        m = _OLD_UNIT.match(f)
        if m and m.group(1).strip():
            out.append((m.group(1).strip(), m.group(2).strip() or None))
        else:
            out.append((f.strip(), None))
    return out


def test_linear_parsers_agree_with_the_former_regexes() -> None:
    rnd = random.Random(12)
    alphabet = "ab _[]() \t1.e+-#"
    for _ in range(20_000):
        text = "".join(rnd.choice(alphabet) for _ in range(rnd.randint(0, 14)))
        assert _textio._header_words(text) == _OLD_WS.findall(text), repr(text)
        assert _textio._name_unit(text) == _old_split([text])[0], repr(text)
        assert _textio.is_number(text.strip()) == bool(_OLD_NUMBER.fullmatch(text.strip()))
