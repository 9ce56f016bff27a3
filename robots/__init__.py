"""Bundled robot models (URDF files); see the README in each folder."""
