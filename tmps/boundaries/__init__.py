"""What bounds the water: geometry builders, the inflow, the outflow sinks, the gravel feeder."""
