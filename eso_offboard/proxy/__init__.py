"""``eso-offboard proxy``: the ESO controller behind a MAVLink endpoint that looks like the autopilot."""
