"""The swing sole's clearance profiles over the phase τ of a single support ([swing] options):
what the gait optimization bounds the swing sole by, and what the gait figure draws."""

from __future__ import annotations

import numpy as np


def swing_floor(min_height_peak_m: float, tau):
    """h_min(τ): the lowest a swing-sole corner may be, in the stance sole's frame."""
    return min_height_peak_m * np.sin(np.pi * tau) ** 2


def swing_ceiling(max_height_peak_m: float, tau):
    """h_max(τ): the highest the swing sole's centre may be, in the stance sole's frame."""
    return max_height_peak_m * np.sin(np.pi * tau) + 0.005
