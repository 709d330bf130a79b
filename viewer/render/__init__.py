"""Headless rendering: GL context, scene, environment, meshes (moderngl; no Qt)."""
