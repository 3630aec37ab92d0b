"""Physics: arm models and reference trajectories."""
