"""Adapter: the ``imunoise`` command (one module per command group; shared options in
:mod:`._common`)."""

from imunoise.cli.main import build_parser, main

__all__ = ["build_parser", "main"]
