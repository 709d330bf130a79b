"""Synthetic curves and the bundled sample panels (the project's own data generators)."""
