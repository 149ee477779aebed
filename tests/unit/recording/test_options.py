"""The NAME=VALUE option parser shared by the CLI (--units, --kinds) and the service (the
``units`` / ``kinds`` form fields and query parameters), and the column-list parser."""

from __future__ import annotations

import ast
import inspect

import pytest
from hypothesis import given
from hypothesis import strategies as st

from imunoise.errors import InputError
from imunoise.recording import options
from imunoise.recording.options import (
    MAX_FIELD,
    MAX_ITEMS,
    index_or_name,
    parse_columns,
    parse_pairs,
)


@pytest.mark.parametrize(("text", "want"), [
    ("gyro_x=deg/s", {"gyro_x": "deg/s"}),
    ("gyro_x=deg/s,ax=mg", {"gyro_x": "deg/s", "ax": "mg"}),
    (" gyro_x = deg/s , ax=mg ,", {"gyro_x": "deg/s", "ax": "mg"}),  # spaces, trailing comma
    (",,a=1,,", {"a": "1"}),
    ("t [s]=ms", {"t [s]": "ms"}),  # a header field as the name
    ("a=b=c", {"a": "b=c"}),  # the first '=' splits
    ("gyro 1/2=°/s", {"gyro 1/2": "°/s"}),
    ("", {}),
    ("  ", {}),
    (None, {}),
])
def test_parse_pairs(text: str | None, want: dict[str, str]) -> None:
    got = parse_pairs(text, "--units")
    assert got == want and list(got) == list(want)  # order kept


@pytest.mark.parametrize(("text", "words"), [
    ("gyro_x", ("--units", "NAME=VALUE", "'gyro_x'", "without '='")),
    ("a=1,b", ("--units", "'b'", "without '='")),
    ("=deg/s", ("--units", "empty name")),
    ("gx=", ("--units", "empty value", "'gx='")),
    ("gx = ", ("--units", "empty value")),
    ("a=1,a=2", ("--units", "'a'", "given twice", "'1'", "'2'")),
    ("a=1, a =1", ("given twice",)),
    ("gx=" + "u" * (MAX_FIELD + 1), ("--units", "value", "too long", f"{MAX_FIELD + 1}",
                                     f"at most {MAX_FIELD}")),
    ("n" * (MAX_FIELD + 1) + "=deg/s", ("name", "too long")),
    ("gx=deg/s\n", ("--units", "control character U+000A")),
    ("gx=deg/s\x00", ("control character U+0000",)),
])
def test_parse_pairs_errors_name_the_option(text: str, words: tuple[str, ...]) -> None:
    with pytest.raises(InputError) as err:
        parse_pairs(text, "--units")
    msg = str(err.value)
    assert all(w in msg for w in words), msg
    assert msg.startswith("--units: ")
    assert isinstance(err.value, ValueError)


def test_long_fields_are_not_echoed_back_whole() -> None:
    for text in ("x" * 100_000, "gx=" + "u" * 100_000, "a=1,a=" + "v" * 100_000):
        with pytest.raises(InputError) as err:
            parse_pairs(text, "units")
        assert len(str(err.value)) < 400, str(err.value)


def test_bounded_number_of_entries() -> None:
    ok = ",".join(f"c{i}=g" for i in range(MAX_ITEMS))
    assert len(parse_pairs(ok, "kinds")) == MAX_ITEMS
    with pytest.raises(InputError, match=f"kinds: {MAX_ITEMS + 1} entries, at most {MAX_ITEMS}"):
        parse_pairs(ok + ",x=g", "kinds")


def test_hostile_inputs_finish() -> None:
    """Inputs that make a backtracking pattern blow up: here one linear pass each (they end
    with an error or a value; a quadratic parser would not finish on 2 MB)."""
    with pytest.raises(InputError, match="500000 entries"):
        parse_pairs("a=1," * 500_000, "units")
    with pytest.raises(InputError, match="given twice"):
        parse_pairs("a=1," * 4000, "units")
    with pytest.raises(InputError, match="entries"):
        parse_pairs("a," * 1_000_000, "units")
    with pytest.raises(InputError, match="empty name"):
        parse_pairs("=" * 2_000_000, "units")
    with pytest.raises(InputError, match=r"value .* is too long: 1999999 characters"):
        parse_pairs("a" + "=" * 2_000_000, "units")
    with pytest.raises(InputError, match="without '='"):
        parse_pairs(" " * 2_000_000 + "x", "units")


def test_the_parsers_use_no_regular_expression() -> None:
    """Linear time by construction: str.split / str.partition only, no ``re``."""
    tree = ast.parse(inspect.getsource(options))
    imported = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    imported |= {n.module or "" for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    assert not imported & {"re", "regex"}, imported


def test_non_text_is_refused() -> None:
    with pytest.raises(InputError, match="units: expected text, got int"):
        parse_pairs(3, "units")  # type: ignore[arg-type]


@given(st.dictionaries(
    st.text(st.characters(blacklist_characters=",=", blacklist_categories=("Cc", "Cs")),
            min_size=1, max_size=20).map(str.strip).filter(bool),
    st.text(st.characters(blacklist_characters=",", blacklist_categories=("Cc", "Cs")),
            min_size=1, max_size=20).map(str.strip).filter(bool),
    max_size=8))
def test_round_trip_property(pairs: dict[str, str]) -> None:
    text = ",".join(f"{k}={v}" for k, v in pairs.items())
    assert parse_pairs(text, "units") == pairs


# -- columns ----------------------------------------------------------------------------------

def test_index_or_name() -> None:
    assert index_or_name(" 3 ") == 3
    assert index_or_name("03") == 3
    assert index_or_name("gyro_x") == "gyro_x"
    assert index_or_name("-1") == "-1"  # not an index
    assert index_or_name("\u00b2") == "\u00b2"  # '²'.isdigit() is True, int('²') fails
    assert index_or_name("\u0663") == "\u0663"  # an Arabic-Indic digit
    with pytest.raises(InputError, match="--time-column: empty"):
        index_or_name("  ", "--time-column")
    with pytest.raises(InputError, match="too long"):
        index_or_name("9" * 5000, "--time-column")


def test_parse_columns() -> None:
    assert parse_columns("gyro_x, 2 ,,az", "--columns") == ["gyro_x", 2, "az"]
    assert parse_columns(None, "--columns") is None
    assert parse_columns(" , ", "--columns") is None
    with pytest.raises(InputError, match="columns: control character"):
        parse_columns("a,b\x00", "columns")
