"""The application layer: scene loading, the run loop, reports, calibration."""
