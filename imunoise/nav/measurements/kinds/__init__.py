"""The built-in measurement kinds, one module each (see :mod:`imunoise.nav.measurements`).

Each module holds the kind's compiled ``predict`` (:data:`~..protocol.PREDICT_SIG`), its
``params`` builder, ``prepare`` and ``UNIT`` (:class:`~..protocol.MeasurementUnit`), and the
Python-side function of the old API that evaluates the same unit.
"""
