"""Sample a stored gait in time, for animations and plots."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from exotools.gait.bezier import evaluate
from exotools.gait.gait_types import Gait


def sample_gait(model: pin.Model, gait: Gait, cycles: int = 3, rate_hz: float = 30.0):
    """Times (s) and configurations over `cycles` periods: joints from the Bezier virtual
    constraints, the floating base interpolated between knots on the Lie group."""
    stride = gait.domains[-1].knots["q"][-1][0] - gait.domains[0].knots["q"][0][0]
    times, configs = [], []
    for cycle in range(cycles):
        offset_t = cycle * gait.period
        for d in gait.domains:
            t_knots = np.asarray(d.knots["t"])
            q_knots = np.asarray(d.knots["q"])
            n = max(2, int(np.ceil(d.duration * rate_hz)))
            for tau in np.linspace(0.0, 1.0, n, endpoint=False):
                t = t_knots[0] + tau * d.duration
                i = min(int(np.searchsorted(t_knots, t, side="right")) - 1, len(t_knots) - 2)
                s = (t - t_knots[i]) / (t_knots[i + 1] - t_knots[i])
                q = pin.interpolate(model, q_knots[i], q_knots[i + 1], float(s))
                q[7:] = evaluate(d.bezier, tau)[0]
                q[0] += cycle * stride
                times.append(offset_t + t)
                configs.append(q)
    return np.array(times), np.array(configs)
