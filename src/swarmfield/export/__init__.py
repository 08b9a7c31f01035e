"""A run turned into something outside Python: waypoint missions for ground stations
(`missions`) and the self-contained browser replay (`replay`)."""
