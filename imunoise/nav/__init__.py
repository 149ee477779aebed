"""Navigation: geodesy (:mod:`imunoise.geo.earth`), time, attitude, mechanization and the filter."""
