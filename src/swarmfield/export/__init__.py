"""A run turned into something outside Python: waypoint missions for ground stations
(`missions`), sent to a vehicle and read back over MAVLink (`upload`), and the self-contained
browser replay (`replay`)."""
