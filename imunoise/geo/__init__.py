"""Foundation: WGS84 geodesy, attitude conventions, GPS/UTC time (pure functions, SI).

Conventions: see :mod:`imunoise`.
"""
