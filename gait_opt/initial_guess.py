"""A kinematic initial guess: a pelvis moving at the target speed, swing soles on splines.

Each knot's legs come from inverse kinematics of the sole targets relative to the pelvis; v and a
from central differences of that motion; u and the wrenches from contact inverse dynamics.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pinocchio as pin

from exotools.constants import GRAVITY, SIDES
from exotools.errors import ExotoolsError
from exotools.model.contact_dynamics import contact_inverse_dynamics
from exotools.model.standing import standing_configuration
from gait_opt.hybrid import CYCLE
from gait_opt.options import GaitOptions
from gait_opt.trajectory import DomainTrajectory, GaitTrajectory, knot_counts

#: how the guess lowers its pelvis when the steps are out of the legs' reach (fractions of the
#: straight-leg height)
REACH_STEP = 0.025
REACH_LOWEST = 0.9


class StepOutOfReachError(ExotoolsError):
    """The guess's steps are longer than the legs reach."""

    def __init__(self, velocity: float, step: float, step_time: float, shortest: bool):
        """Record the step the guess needed, and whether no shorter step time is allowed."""
        self.velocity, self.step, self.step_time, self.shortest = (
            velocity,
            step,
            step_time,
            shortest,
        )
        why = "even the shortest allowed step time" if shortest else "the initial guess's step time"
        super().__init__(
            f"at {velocity:g} m/s {why} ({step_time:.2f} s) needs {step:.2f} m steps, "
            "beyond the legs' reach"
        )


def _smootherstep(s: np.ndarray | float) -> np.ndarray | float:
    """The quintic 6s⁵ − 15s⁴ + 10s³: 0 → 1 with zero first and second derivatives at both
    ends. Not the controllers' cubic `exotools.constants.smoothstep`: a different curve, the one
    the swing soles' guesses have always followed."""
    return s**3 * (10 - 15 * s + 6 * s**2)


class LegIK:
    """Joint angles of one leg that put its sole at a target placement, the pelvis being fixed."""

    def __init__(self, model: pin.Model, sole_frames: dict[str, int]):
        """Index the joints of each leg."""
        self.model, self.data = model, model.createData()
        self.frames = sole_frames
        self.idx = {
            s: np.array(
                [
                    model.joints[j].idx_v
                    for j in range(2, model.njoints)
                    if model.names[j].startswith(s)
                ]
            )
            for s in SIDES
        }

    def solve(self, q: np.ndarray, side: str, target: pin.SE3, iterations: int = 30) -> np.ndarray:
        """q with the leg's joints moved so its sole sits at `target`."""
        m, d = self.model, self.data
        q = q.copy()
        cols = self.idx[side]
        for _ in range(iterations):
            pin.framesForwardKinematics(m, d, q)
            err = target.actInv(d.oMf[self.frames[side]])
            r = pin.log6(err).vector
            if np.max(np.abs(r)) < 1e-11:
                return q
            pin.computeJointJacobians(m, d, q)
            J = pin.Jlog6(err) @ pin.getFrameJacobian(m, d, self.frames[side], pin.LOCAL)[:, cols]
            step = np.linalg.solve(J.T @ J + 1e-9 * np.eye(6), J.T @ r)
            q[cols + 1] -= step  # leg joints: q index = v index + 1
        raise ExotoolsError(f"initial guess: the {side} sole cannot reach its target")


def initial_guess(
    model: pin.Model, sole_frames: dict[str, int], velocity: float, options: GaitOptions
) -> GaitTrajectory:
    """The default kinematic guess for a gait at `velocity` (m/s).

    Its step time grows with the step length; if a knot's soles are out of the legs' reach it
    lowers the pelvis (down to REACH_LOWEST of the straight-leg height), then falls back to the
    shortest step time the bounds allow, and raises StepOutOfReachError if even those steps are
    too long.
    """
    for fraction in _pelvis_heights(options.guess.pelvis_height_fraction):
        lowered = replace(options, guess=replace(options.guess, pelvis_height_fraction=fraction))
        try:
            return _guess(model, sole_frames, velocity, lowered, shortest=False)
        except StepOutOfReachError:
            continue
    return _guess(model, sole_frames, velocity, options, shortest=True)


def _pelvis_heights(fraction: float) -> list[float]:
    """The guess's pelvis heights to try, as fractions of the straight-leg height: the option's,
    then lower in REACH_STEP steps down to REACH_LOWEST. A long double support moves the pelvis
    far past the trailing sole; a lower pelvis gives the legs the reach."""
    heights = [fraction]
    while heights[-1] - REACH_STEP >= REACH_LOWEST - 1e-9:
        heights.append(round(heights[-1] - REACH_STEP, 6))
    return heights


def _guess(
    model: pin.Model,
    sole_frames: dict[str, int],
    velocity: float,
    options: GaitOptions,
    shortest: bool,
) -> GaitTrajectory:
    g, tr = options.guess, options.transcription
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    leg = -float(data.oMf[sole_frames["left"]].translation[2])
    stand = standing_configuration(
        model, pelvis_height=g.pelvis_height_fraction * leg, check_limits=False
    )
    pin.framesForwardKinematics(model, data, stand)
    half_width = float(data.oMf[sole_frames["left"]].translation[1])
    # durations from a step length that grows with speed, within the bounds
    step = g.step_length_at_zero_m + g.step_length_per_m_s * velocity
    t_step = step / max(velocity, 1e-3)
    ss = np.clip((1 - g.double_support_fraction) * t_step, *tr.single_support_duration_s)
    ds = np.clip(g.double_support_fraction * t_step, *tr.double_support_duration_s)
    if shortest:
        ss, ds = tr.single_support_duration_s[0], tr.double_support_duration_s[0]
    durations = [ss if dom.single else ds for dom in CYCLE]
    period = float(sum(durations))
    stride = velocity * period
    s = stride / 2
    # where each sole is at the start of each domain, and where it ends
    foot_x = {
        "left": [(0.0, 0.0), (0.0, 0.0), (0.0, stride), (stride, stride)],
        "right": [(-s, s), (s, s), (s, s), (s, s)],
    }
    # over (a little ahead of) the left ankle at mid-step
    ankle = model.frames[sole_frames["left"]].parentJoint
    ankle_behind_sole = float(
        data.oMi[ankle].translation[0] - data.oMf[sole_frames["left"]].translation[0]
    )
    pelvis_x0 = ankle_behind_sole + g.pelvis_ahead_of_ankle_m - velocity * durations[0] / 2
    ik = LegIK(model, sole_frames)

    def pose(t: float) -> np.ndarray:
        t_wrapped = t % period
        shift = stride * np.floor(t / period)
        q = stand.copy()
        q[0] = pelvis_x0 + velocity * t
        q[1] = g.lateral_sway_m * np.cos(2 * np.pi * (t_wrapped - durations[0] / 2) / period)
        t0 = 0.0
        for i, dur in enumerate(durations):
            if t_wrapped <= t0 + dur or i == 3:
                tau = np.clip((t_wrapped - t0) / dur, 0.0, 1.0)
                break
            t0 += dur
        for side, y in (("left", half_width), ("right", -half_width)):
            x0, x1 = foot_x[side][i]
            x = x0 + (x1 - x0) * _smootherstep(tau) + shift
            swinging = CYCLE[i].single and CYCLE[i].swing == side
            z = g.swing_height_m * np.sin(np.pi * tau) ** 2 if swinging else 0.0
            q = ik.solve(q, side, pin.SE3(np.eye(3), np.array([x, y, z])))
        return q

    counts = knot_counts(options)
    knot_times = np.concatenate(
        [
            t0 + np.linspace(0.0, dur, n)
            for t0, dur, n in zip(np.cumsum([0.0, *durations[:-1]]), durations, counts, strict=True)
        ]
    )
    try:
        for t in knot_times:
            pose(t)
    except ExotoolsError:
        raise StepOutOfReachError(velocity, stride / 2, period / 2, shortest) from None
    delta = 1e-3
    domains = []
    t0 = 0.0
    for dom, n, dur in zip(CYCLE, counts, durations, strict=True):
        t = t0 + np.linspace(0.0, dur, n)
        qs, vs, accs = [], [], []
        for ti in t:
            # one-sided at the domain edges, so the guess never differences across a switch
            lo = max(ti - delta, t0 + 1e-9) if ti > t0 else ti
            hi = min(ti + delta, t0 + dur - 1e-9) if ti < t0 + dur else ti
            q_lo, q_mid, q_hi = pose(lo), pose(ti), pose(hi)
            vs.append(pin.difference(model, q_lo, q_hi) / (hi - lo))
            accs.append(np.zeros(model.nv))
            qs.append(q_mid)
        q_arr, v_arr = np.array(qs), np.array(vs)
        h = dur / (n - 1)
        a_arr = np.gradient(v_arr, h, axis=0)
        us, wrenches = [], {side: [] for side in dom.stance}
        weight = sum(i.mass for i in model.inertias) * GRAVITY
        for k in range(n):
            prior = None
            if not dom.single:  # hand the load over from the trailing to the leading sole
                trailing = "right" if dom is CYCLE[1] else "left"
                share = 1.0 - k / (n - 1)
                prior = {
                    side: np.array(
                        [0, 0, weight * (share if side == trailing else 1 - share), 0, 0, 0]
                    )
                    for side in dom.stance
                }
            u, w = contact_inverse_dynamics(
                model,
                q_arr[k],
                v_arr[k],
                a_arr[k],
                {s: sole_frames[s] for s in dom.stance},
                prior,
                1e-2,
            )
            us.append(u)
            for side in dom.stance:
                wrenches[side].append(w[side])
        domains.append(
            DomainTrajectory(
                dom.name,
                dom.stance,
                float(dur),
                t,
                q_arr,
                v_arr,
                a_arr,
                np.array(us),
                {side: np.array(ws) for side, ws in wrenches.items()},
            )
        )
        t0 += dur
    return GaitTrajectory(float(velocity), domains)
