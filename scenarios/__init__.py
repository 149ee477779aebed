"""Example drive scenarios (TOML), installed as the package data ``imunoise.scenarios``."""
