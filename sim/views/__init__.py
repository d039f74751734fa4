"""How things look: offscreen frames, the browser viewer, surface meshes and plots."""
