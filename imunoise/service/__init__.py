"""The imunoise web service (FastAPI adapter over the library).

Filled by a later issue; the package exists now so that the layout is complete.
"""
