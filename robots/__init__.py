"""Bundled robot models (URDF files); see each folder\x27s README."""
