"""eso-offboard: Hölder-continuous finite-time ESO offboard control for PX4 and ArduPilot."""

__version__ = "0.1.0"
