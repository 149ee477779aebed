"""Navigation: geodesy (:mod:`imunoise.nav.earth`), time, attitude, mechanization and the filter."""
