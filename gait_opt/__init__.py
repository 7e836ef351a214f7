"""Hybrid four-domain direct collocation of walking gaits, on Drake's MathematicalProgram with
exact Pinocchio derivatives, and the velocity-indexed gait library built from it."""
