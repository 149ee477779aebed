"""Adapter: the self-contained interactive HTML reports (Plotly)."""

from imunoise.report.html import *  # noqa: F403
from imunoise.report.html import __all__ as __all__
