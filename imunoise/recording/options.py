"""Loader options given as text, parsed the same way by the CLI and the web service.

``--units gyro_x=deg/s,ax=mg`` on the command line and the ``units`` form field (or query
parameter) of ``POST /recordings`` are the same text: :func:`parse_pairs` reads it, and
:func:`parse_columns` / :func:`index_or_name` read ``--columns`` / ``--time-column``.

The parsers split with ``str.split`` / ``str.partition`` only (no regular expression), so they
take time linear in the text; each name and value is at most :data:`MAX_FIELD` characters and a
text at most :data:`MAX_ITEMS` entries. Errors are :class:`~imunoise.errors.InputError` (a
``ValueError``) naming the option, the entry (its start only, when long) and what was expected.
"""

from __future__ import annotations

from imunoise.errors import InputError

__all__ = ["MAX_FIELD", "MAX_ITEMS", "index_or_name", "parse_columns", "parse_pairs"]

#: The longest name or value in an option text, characters.
MAX_FIELD: int = 256
#: The most entries (pairs or columns) in one option text.
MAX_ITEMS: int = 4096
_ASCII_DIGITS = frozenset("0123456789")


def _show(text: str, limit: int = 40) -> str:
    """``repr`` of ``text``, cut to ``limit`` characters (never echo a huge field back)."""
    return repr(text) if len(text) <= limit else f"{text[:limit]!r}... ({len(text)} characters)"


def _check_text(text: object, option: str) -> str:
    if not isinstance(text, str):
        raise InputError(f"{option}: expected text, got {type(text).__name__}")
    bad = next((c for c in text if ord(c) < 32 or ord(c) == 127), None)
    if bad is not None:
        raise InputError(f"{option}: control character U+{ord(bad):04X} in {_show(text)}")
    return text


def _field(value: str, option: str, what: str, entry: str) -> str:
    value = value.strip()
    if not value:
        raise InputError(f"{option}: empty {what} in {_show(entry)}; expected NAME=VALUE "
                         "pairs separated by commas, e.g. gyro_x=deg/s,ax=mg")
    if len(value) > MAX_FIELD:
        raise InputError(f"{option}: {what} {value[:40]!r}... is too long: {len(value)} "
                         f"characters, at most {MAX_FIELD}")
    return value


def _entries(text: str, option: str) -> list[str]:
    parts = [p for p in (part.strip() for part in text.split(",")) if p]
    if len(parts) > MAX_ITEMS:
        raise InputError(f"{option}: {len(parts)} entries, at most {MAX_ITEMS}")
    return parts


def parse_pairs(text: str | None, option: str) -> dict[str, str]:
    """``"NAME=VALUE,NAME=VALUE"`` → ``{NAME: VALUE}``.

    Parameters
    ----------
    text : str or None
        The option text. Entries are separated by ``,``; empty entries (a trailing comma) are
        skipped; the first ``=`` of an entry separates its name from its value; spaces around
        names and values are dropped. None or an empty text gives ``{}``.
    option : str
        The option's name as the user wrote it (``"--units"``, ``"units"``), for messages.

    Returns
    -------
    dict of str to str
        In the order given.

    Raises
    ------
    InputError
        An entry without ``=``, an empty name or value, a name given twice, a name or value
        longer than :data:`MAX_FIELD`, more than :data:`MAX_ITEMS` entries, a control
        character, or a text that is not a ``str``; the message names ``option``.
    """
    if text is None:
        return {}
    out: dict[str, str] = {}
    for entry in _entries(_check_text(text, option), option):
        name, eq, value = entry.partition("=")
        if not eq:
            raise InputError(f"{option}: expected NAME=VALUE pairs separated by commas (e.g. "
                             f"gyro_x=deg/s,ax=mg), got {_show(entry)} without '='")
        name = _field(name, option, "name", entry)
        value = _field(value, option, "value", entry)
        if name in out:
            raise InputError(f"{option}: {_show(name)} is given twice ({_show(out[name])} and "
                             f"{_show(value)}); give each name once")
        out[name] = value
    return out


def index_or_name(text: str, option: str = "column") -> str | int:
    """A column given as a 0-based index (ASCII digits only: ``"²"`` is a name) or by name."""
    text = _check_text(text, option).strip()
    if not text:
        raise InputError(f"{option}: empty column name")
    if len(text) > MAX_FIELD:
        raise InputError(f"{option}: {text[:40]!r}... is too long: {len(text)} characters, "
                         f"at most {MAX_FIELD}")
    return int(text) if set(text) <= _ASCII_DIGITS else text


def parse_columns(text: str | None, option: str) -> list[str | int] | None:
    """``"NAME,NAME,3"`` → ``["NAME", "NAME", 3]`` (None or an empty list of names: None)."""
    if text is None:
        return None
    cols = [index_or_name(c, option) for c in _entries(_check_text(text, option), option)]
    return cols or None
