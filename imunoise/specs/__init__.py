"""Characterization: datasheet quantity strings to SI, the bundled datasheet library, and the
noise-model sources (datasheet, spec TOML, analysis JSON).
"""
