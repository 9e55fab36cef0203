"""One-off studies behind docs/diagnostics.md: the diagnostics of trained runs, the particle figure, the
scripted stack planner, the biped's reference motion. Not installed with the package; run them from the
repository root, e.g. ``python -m research.particle_diagnostics <run dir>``. Their tests carry the
``research`` marker."""
