"""The compiled plain-number parser: correctly rounded (against Python's ``float``, i.e.
``strtod``) wherever it answers, and it declines (None) whatever it cannot read exactly."""

from __future__ import annotations

import numpy as np
import pytest

from imunoise.recording.fastparse import parse_block


def test_values_are_correctly_rounded() -> None:
    rng = np.random.default_rng(7)
    # magnitudes 1e-7 … 1e9: 15 digits keep the decimal exponent within ±22 (the exact path)
    x = (rng.uniform(1.0, 10.0, 20000) * rng.choice([-1.0, 1.0], 20000)
         * 10.0 ** rng.integers(-7, 9, 20000))
    for digits in (1, 6, 12, 15):
        cells = [f"{v:.{digits}g}" for v in x]
        text = "".join(f"{a},{b}\n" for a, b in zip(cells[::2], cells[1::2], strict=True))
        got = parse_block(text.encode(), 2, ",")
        assert got is not None
        want = np.array([float(c) for c in cells]).reshape(-1, 2)
        assert np.array_equal(got, want)  # bit for bit, -0.0 included


@pytest.mark.parametrize(("text", "delim", "want"), [
    (b"1 2\n3\t 4\n", None, [[1.0, 2.0], [3.0, 4.0]]),
    (b" 1.0 ,2\r\n.5,5.\n", ",", [[1.0, 2.0], [0.5, 5.0]]),
    (b"-0.0;+1e-3", ";", [[-0.0, 0.001]]),
])
def test_plain_blocks(text: bytes, delim: str | None, want: list[list[float]]) -> None:
    got = parse_block(text, 2, delim)
    assert got is not None and np.array_equal(got, np.array(want))
    assert np.array_equal(np.signbit(got), np.signbit(np.array(want)))


@pytest.mark.parametrize("text", [
    b"1.5-2\n",               # no blank between two numbers
    b"1,2,\n", b"1\n", b"1,2,3\n",  # wrong field counts
    b"nan,1\n", b"inf,1\n", b"1e400,1\n", b"1e-30,1\n",  # outside the exact fast path
    b"1234567890123456,1\n",  # 16 significant digits
    b"1,2\n\n3,4\n",          # a blank line
    b"1,2 # note\n", b'"1",2\n', b"1,x\n", b"1,e5\n", b"1,2e\n",
])
def test_declines_what_it_cannot_read_exactly(text: bytes) -> None:
    assert parse_block(text, 2, None if text.startswith(b"1.5-") else ",") is None
