"""Stability of periodic gaits: Poincaré return maps of the closed loop and their multipliers."""
