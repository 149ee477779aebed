"""Adapter: the self-contained interactive HTML reports (Plotly).

:func:`render` (one recording, :mod:`imunoise.report.html`) and :func:`render_comparison`
(several recordings, :mod:`imunoise.report.compare_html`) are importable from here.
"""

from imunoise.report.compare_html import render_comparison
from imunoise.report.html import *  # noqa: F403
from imunoise.report.html import __all__ as _html_all

__all__ = [*_html_all, "render_comparison"]
