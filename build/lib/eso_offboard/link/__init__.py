"""The link to the vehicle: connection strings, asyncio transports, MAVLink 2 (pymavlink) and the
MAVSDK backend. The only package that imports pymavlink or mavsdk."""
