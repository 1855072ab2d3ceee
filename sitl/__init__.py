"""A MAVLink-speaking mock multirotor with PX4 and ArduPilot behaviour.

Independent of :mod:`eso_offboard`'s math and conversions on purpose: a frame or sign error on
either side must show up as a failed flight.
"""
