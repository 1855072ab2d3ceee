"""Pure core: observers, controllers, saturation, setpoint conversion, trajectories.

No I/O, no clocks, no asyncio here: time and ``dt`` are arguments.
"""
