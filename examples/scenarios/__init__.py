"""Bundled example scenarios (TOML files)."""
