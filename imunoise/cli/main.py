"""The ``imunoise`` command line (an adapter: parse → library call → table/JSON).

One module per command (:mod:`.allan`, :mod:`.analyze`, :mod:`.units`, :mod:`.datasheets`,
:mod:`.serve`, :mod:`.q`, :mod:`.simulate`, :mod:`.navigate`, :mod:`.compile`), each adding
its subparser; the shared options live in :mod:`._common`. Errors in the input are reported as one
``imunoise: error: ...`` line on stderr with exit status 2, never as a traceback.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from imunoise import __version__
from imunoise.cli import allan, analyze, datasheets, navigate, q, serve, simulate, units
from imunoise.cli import compile as compile_cmd
from imunoise.errors import ImunoiseError

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``imunoise`` command."""
    p = argparse.ArgumentParser(prog="imunoise", description=__doc__.split("\n")[0])
    p.add_argument("--version", action="version", version=f"imunoise {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    for command in (allan, analyze, units, datasheets, serve, q, simulate, navigate,
                    compile_cmd):
        command.add_parser(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args))
    except ImunoiseError as exc:
        print(f"imunoise: error: {exc}", file=sys.stderr)
        return 2
    except FileNotFoundError as exc:
        print(f"imunoise: error: no such file: {exc.filename}", file=sys.stderr)
        return 2
    except (IsADirectoryError, PermissionError) as exc:
        print(f"imunoise: error: cannot read {exc.filename}: {exc.strerror}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into head & co.
        sys.stdout = open(os.devnull, "w")  # silences the flush at exit
        return 0
    except KeyboardInterrupt:
        print("imunoise: interrupted", file=sys.stderr)
        return 130
