"""The live runner: fixed-rate loop, supervisor state machine, PX4/ArduPilot adapters, flight
record. Monotonic clocks only."""
