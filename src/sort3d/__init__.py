"""sort3d: zero-shot 3D referential grounding for robots."""

__version__ = "0.1.0"
