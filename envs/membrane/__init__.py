"""The Membrane robot: its MuJoCo simulation (``sim``), the gymnasium tasks (``target``,
``stack``), the state-drawn pictures (``drawing``), and the hardware side."""
