"""Simulation engines: scenario, block diagram, zero-order hold, fast, batch."""
