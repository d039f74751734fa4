"""How things look: offscreen frames, the browser viewer, surface meshes and plots."""

__all__ = ["render", "viewer", "plot", "mesh", "palette"]
