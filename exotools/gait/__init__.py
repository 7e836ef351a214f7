"""The gait library: its file format, Bezier virtual constraints, wrench cone, physical check,
playback and figures. Everything downstream of the optimizer reads gaits through here."""
