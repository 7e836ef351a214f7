"""Physical acceptance check of a gait library: is every gait a real hybrid walking solution?

The robot is rebuilt with Pinocchio from the library's embedded URDF, and every knot is checked
against the rigid-body dynamics, the stance constraints, the contact wrench cone, the limits,
the swing clearance, the impact map, periodicity, the target velocity and the Bezier fit, and,
along the Bezier curves between the knots (what the controller tracks), the swing sole above
the ground and the two soles apart, with the tolerances of `TOLERANCES` below. They are those of an independent
checker the project was built against, so a library passes here exactly when it passes there.

A robust library (its options hold `robust`: exotools.model.variants) is checked for each
variant as well, where its forces are the motion's alone: at every single-support knot the
variant's unique joint torques and stance wrench, from its own inverse dynamics, within its
drive limits and its wrench cone less the CoP margin the library was built with (`variant_*`,
this project's own checks: what a robust library promises beyond a plain one).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from exotools.constants import GRAVITY, SIDES
from exotools.gait.bezier import derivative_coefficients
from exotools.gait.bezier import evaluate as bezier_evaluate
from exotools.gait.cone import cone_violation
from exotools.gait.gait_types import Gait
from exotools.gait.library import GaitLibrary
from exotools.gait.library_model import library_model
from exotools.model.variants import (
    check_same_kinematics,
    single_support_forces,
    variant_model,
    variant_specs,
)

#: phases at which the curves are followed between the knots (as the independent checker does)
CURVE_SAMPLES = 60

TOLERANCES = {
    "dynamics": 2e-3,  # residual / weight
    "cone": 1e-3,  # violation / weight
    "stance_height": 2e-4,  # m
    "stance_flat": 2e-3,  # rad
    "stance_velocity": 5e-3,  # m/s, rad/s
    "stance_drift": 2e-4,  # m
    "stance_yaw_drift": 2e-3,  # rad
    "swing_above_ground": 2e-4,  # m below the ground, at a sole corner
    "swing_above_ground_between": 2e-4,  # the same along the curves, relative to the stance sole
    "sole_gap": -5e-3,  # minus the soles' smallest distance (m): they stay 5 mm apart
    "joint_limits": 1e-4,  # fraction of the range
    "torque_limits": 1e-4,  # fraction of the effort limit
    "bezier_fit": 5e-3,  # rad
    "continuity_q": 1e-4,
    "continuity_v": 1e-3,
    "impact_map": 5e-3,  # momentum residual / (weight × 1 s)
    "impact_post_velocity": 5e-3,
    "impulse_cone": 1e-3,  # impact impulse outside a sole's wrench cone / (weight × 1 s)
    "bezier_between": 1e-2,  # rad, Bezier vs cubic Hermite through the knots, at mid-intervals
    "periodic_q": 2e-3,
    "periodic_v": 5e-3,
    "lateral_drift": 2e-3,
    "velocity": 2e-3,  # m/s
    "period": 1e-6,  # s
    "time_grid": 1e-6,  # s
    "variant_torque_limits": 1e-4,  # a robust library's variant: fraction of its effort limit
    "variant_cone": 1e-3,  # a robust library's variant: violation / its weight
}


@dataclass
class GaitCheck:
    """Worst value of every check for one gait."""

    velocity: float
    worst: dict[str, float] = field(default_factory=dict)

    def record(self, name: str, value: float) -> None:
        """Keep the worst value seen for check `name` (NaN counts as the worst possible)."""
        value = float(value)
        if np.isnan(value):
            value = np.inf
        self.worst[name] = max(self.worst.get(name, -np.inf), value)

    @property
    def failures(self) -> dict[str, float]:
        """Checks whose worst value exceeds its tolerance."""
        return {k: v for k, v in self.worst.items() if v > TOLERANCES[k]}

    @property
    def ok(self) -> bool:
        """True when every check holds."""
        return not self.failures

    def line(self) -> str:
        """One status line."""
        if self.ok:
            return f"ok   v={self.velocity:.3f} m/s  all checks hold"
        bad = ", ".join(f"{k}={v:.3g}>{TOLERANCES[k]:.3g}" for k, v in self.failures.items())
        return f"FAIL v={self.velocity:.3f} m/s  {bad}"


class LibraryChecker:
    """Checks the gaits of one library against its own embedded model."""

    def __init__(self, library: GaitLibrary):
        """The embedded model, with the file's joint order mapped onto it."""
        own = library_model(library)
        self.model, self.data = own.model, own.model.createData()
        self.qi, self.vi, self.frames = own.q_index, own.v_index, own.sole_frames
        self.mu, self.X, self.Y = own.friction, own.sole_half_length, own.sole_half_width
        self.weight = own.weight_n
        self.corners = own.sole_corners
        # the sole's rectangle, its corners in order around it
        self.outline = self.corners[[0, 2, 3, 1]]
        self.variants = []  # (model, data, weight, margin) of each variant of a robust library
        robust = library.options.get("robust")
        for spec in [] if robust is None else variant_specs(robust):
            model = variant_model(spec)
            check_same_kinematics(self.model, model, spec.name)
            weight = sum(i.mass for i in model.inertias) * GRAVITY
            margin = spec.zmp_margin_m
            if margin is None:
                margin = float(library.options["contact"]["zmp_margin_m"])
            self.variants.append((model, model.createData(), weight, margin))

    def q_pin(self, q: np.ndarray) -> np.ndarray:
        """A configuration from the file's column order into Pinocchio's."""
        out = np.empty(self.model.nq)
        out[:7], out[self.qi] = q[:7], q[7:]
        return out

    def v_pin(self, v: np.ndarray) -> np.ndarray:
        """A velocity (or acceleration) from the file's column order into Pinocchio's."""
        out = np.empty(self.model.nv)
        out[:6], out[self.vi] = v[:6], v[6:]
        return out

    def check(self, gait: Gait) -> GaitCheck:
        """All checks of one gait."""
        m, d = self.model, self.data
        rep = GaitCheck(gait.velocity)
        lo, hi = m.lowerPositionLimit[7:], m.upperPositionLimit[7:]
        effort = m.effortLimit[self.vi]
        t_total, previous = 0.0, None
        for dom in gait.domains:
            k = dom.knots
            n = len(k["t"])
            rep.record("time_grid", 0.0 if np.all(np.diff(k["t"]) > 0) else 1.0)
            rep.record("time_grid", abs(k["t"][-1] - k["t"][0] - dom.duration))
            t_total += dom.duration
            anchors = {}
            for i in range(n):
                q, v, a = self.q_pin(k["q"][i]), self.v_pin(k["v"][i]), self.v_pin(k["a"][i])
                pin.forwardKinematics(m, d, q, v)
                pin.updateFramePlacements(m, d)
                pin.computeJointJacobians(m, d, q)
                residual = pin.rnea(m, d, q, v, a).copy()
                residual[self.vi] -= k["u"][i]
                for side in dom.stance:
                    fid = self.frames[side]
                    w = k["wrench"][side][i]
                    residual -= pin.getFrameJacobian(m, d, fid, pin.LOCAL).T @ w
                    rep.record("cone", cone_violation(w, self.mu, self.X, self.Y) / self.weight)
                    placement = d.oMf[fid]
                    roll, pitch, yaw = pin.rpy.matrixToRpy(placement.rotation)
                    rep.record("stance_height", abs(placement.translation[2]))
                    rep.record("stance_flat", max(abs(roll), abs(pitch)))
                    twist = pin.getFrameVelocity(m, d, fid, pin.LOCAL).vector
                    rep.record("stance_velocity", np.max(np.abs(twist)))
                    p0, yaw0 = anchors.setdefault(side, (placement.translation.copy(), yaw))
                    rep.record("stance_drift", np.linalg.norm(placement.translation[:2] - p0[:2]))
                    rep.record("stance_yaw_drift", abs(yaw - yaw0))
                rep.record("dynamics", np.max(np.abs(residual)) / self.weight)
                for side in SIDES:
                    if side not in dom.stance:
                        placement = d.oMf[self.frames[side]]
                        lowest = min(placement.act(c)[2] for c in self.corners)
                        rep.record("swing_above_ground", -lowest)
                joints = q[7:]
                rep.record("joint_limits", np.max(np.maximum(lo - joints, joints - hi) / (hi - lo)))
                rep.record("torque_limits", np.max((np.abs(k["u"][i]) - effort) / effort))
                if len(dom.stance) == 1:
                    self._check_variants(rep, self.frames[dom.stance[0]], q, v, a)
            tau = (k["t"] - k["t"][0]) / dom.duration
            rep.record(
                "bezier_fit", np.max(np.abs(bezier_evaluate(dom.bezier, tau) - k["q"][:, 7:]))
            )
            rep.record("bezier_between", bezier_between(dom.bezier, k["t"], k["q"], k["v"]))
            self._check_curves(rep, dom)
            q0, v0 = self.q_pin(k["q"][0]), self.v_pin(k["v"][0])
            if previous is not None:
                q_end, v_end, stance_before = previous
                rep.record("continuity_q", np.max(np.abs(pin.difference(m, q_end, q0))))
                if set(dom.stance) - set(stance_before):
                    self._check_impact(rep, q0, v_end, v0, dom.stance)
                else:
                    rep.record("continuity_v", np.max(np.abs(v0 - v_end)))
            previous = (self.q_pin(k["q"][-1]), self.v_pin(k["v"][-1]), dom.stance)
        first = gait.domains[0].knots
        q_first, v_first = self.q_pin(first["q"][0]), self.v_pin(first["v"][0])
        q_last, v_last = previous[0].copy(), previous[1]
        stride = q_last[0] - q_first[0]
        q_last[0] -= stride
        rep.record("periodic_q", np.max(np.abs(pin.difference(m, q_first, q_last))))
        rep.record("periodic_v", np.max(np.abs(v_first - v_last)))
        rep.record("lateral_drift", abs(q_last[1] - q_first[1]))
        rep.record("velocity", abs(stride / t_total - gait.velocity))
        rep.record("period", abs(t_total - gait.period))
        return rep

    def _check_variants(self, rep: GaitCheck, frame: int, q, v, a) -> None:
        """Each variant's unique single-support forces at one knot: within its limits, and in
        its cone with the centre of pressure its margin inside the sole."""
        for model, data, weight, margin in self.variants:
            u, w = single_support_forces(model, data, frame, q, v, a)
            effort = model.effortLimit[6:]
            rep.record("variant_torque_limits", np.max((np.abs(u) - effort) / effort))
            inside = cone_violation(w, self.mu, self.X - margin, self.Y - margin)
            rep.record("variant_cone", inside / weight)

    def other_sole_on_curves(self, dom, tau: np.ndarray) -> list[np.ndarray]:
        """The other sole's rectangle (4 × 3, corners in order) at each phase τ of the
        domain's Bezier curves, in the frame of its first stance sole: what only the joints
        decide, the base pose drops out."""
        m, d = self.model, self.data
        ref = dom.stance[0]
        other = "right" if ref == "left" else "left"
        q = self.q_pin(np.asarray(dom.knots["q"][0]))
        polygons = []
        for joints in bezier_evaluate(dom.bezier, tau):
            q[self.qi] = joints
            pin.framesForwardKinematics(m, d, q)
            relative = d.oMf[self.frames[ref]].actInv(d.oMf[self.frames[other]])
            polygons.append(self.outline @ relative.rotation.T + relative.translation)
        return polygons

    def _check_curves(self, rep: GaitCheck, dom, samples: int = CURVE_SAMPLES) -> None:
        """Along the domain's Bezier curves (`samples` phases), the other sole placed relative
        to the first stance sole: its corners above the ground when it swings, and the two
        soles' rectangles apart."""
        polygons = self.other_sole_on_curves(dom, np.linspace(0.0, 1.0, samples))
        if len(dom.stance) == 1:
            rep.record("swing_above_ground_between", -min(float(np.min(p[:, 2])) for p in polygons))
        closest = min(polygon_gap(self.outline[:, :2], p[:, :2]) for p in polygons)
        rep.record("sole_gap", -closest)

    def _check_impact(self, rep: GaitCheck, q, v_minus, v_plus, stance) -> None:
        """M (v⁺ − v⁻) must be a contact impulse J_cᵀ Λ, and J_c v⁺ = 0."""
        m, d = self.model, self.data
        pin.computeJointJacobians(m, d, q)
        pin.updateFramePlacements(m, d)
        Jc = np.vstack([pin.getFrameJacobian(m, d, self.frames[s], pin.LOCAL) for s in stance])
        M = pin.crba(m, d, q)
        M = np.triu(M) + np.triu(M, 1).T
        jump = M @ (v_plus - v_minus)
        impulse, *_ = np.linalg.lstsq(Jc.T, jump, rcond=None)
        rep.record("impact_map", np.max(np.abs(Jc.T @ impulse - jump)) / self.weight)
        for i, _ in enumerate(stance):  # the ground can only push
            sole = impulse[6 * i : 6 * i + 6]
            rep.record("impulse_cone", cone_violation(sole, self.mu, self.X, self.Y) / self.weight)
        rep.record("impact_post_velocity", np.max(np.abs(Jc @ v_plus)))


def _point_segment(x: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """Distance from point x to segment ab (2D)."""
    d = b - a
    t = np.clip(np.dot(x - a, d) / max(np.dot(d, d), 1e-18), 0.0, 1.0)
    return float(np.linalg.norm(x - (a + t * d)))


def _inside(x: np.ndarray, polygon: np.ndarray) -> bool:
    """Whether x lies in a convex polygon (its vertices in order, either way round)."""
    edges = np.roll(polygon, -1, axis=0) - polygon
    rel = x - polygon
    cross = edges[:, 0] * rel[:, 1] - edges[:, 1] * rel[:, 0]
    return bool(np.all(cross >= 0) or np.all(cross <= 0))


def polygon_gap(a: np.ndarray, b: np.ndarray) -> float:
    """Distance between two convex polygons in the plane (their vertices in order), −1 when
    they overlap."""
    if any(_inside(x, b) for x in a) or any(_inside(x, a) for x in b):
        return -1.0
    na, nb = len(a), len(b)
    return min(
        min(
            _point_segment(a[i], b[j], b[(j + 1) % nb]),
            _point_segment(b[j], a[i], a[(i + 1) % na]),
        )
        for i in range(na)
        for j in range(nb)
    )


def bezier_between(coeffs: np.ndarray, t: np.ndarray, q: np.ndarray, v: np.ndarray) -> float:
    """Largest gap (rad) at mid-intervals between a domain's Bezier curves and the cubic Hermite
    through its knots' joint angles and rates: the curves must follow the knots between them."""
    t, q, v = np.asarray(t), np.asarray(q)[:, 7:], np.asarray(v)[:, 6:]
    h = np.diff(t)
    hermite = 0.5 * (q[:-1] + q[1:]) + (h / 8.0)[:, None] * (v[:-1] - v[1:])
    tau = (t - t[0]) / (t[-1] - t[0])
    middle = bezier_evaluate(np.asarray(coeffs), 0.5 * (tau[:-1] + tau[1:]))
    return float(np.max(np.abs(middle - hermite)))


def check_library(library: GaitLibrary) -> list[GaitCheck]:
    """Check every gait of a library."""
    checker = LibraryChecker(library)
    return [checker.check(g) for g in library.gaits]


def tracked_rate_gaps(gait: Gait) -> tuple[float, float]:
    """How far the rates the controller tracks, ẏ_d = y'(τ)/T, are from the optimized joint
    rates at the knots (rad/s), and their largest jump at a lift-off, where the physical
    velocity is continuous (rad/s)."""
    worst, rates = 0.0, []
    for dom in gait.domains:
        t = np.asarray(dom.knots["t"])
        tau = (t - t[0]) / dom.duration
        coeffs = np.asarray(dom.bezier)
        curve = bezier_evaluate(derivative_coefficients(coeffs), tau) / dom.duration
        worst = max(worst, float(np.max(np.abs(curve - np.asarray(dom.knots["v"])[:, 6:]))))
        rates.append(curve)
    jump = 0.0
    for d, dom in enumerate(gait.domains):
        after = gait.domains[(d + 1) % len(gait.domains)]
        if len(dom.stance) == 2 and len(after.stance) == 1:  # a lift-off
            jump = max(jump, float(np.max(np.abs(rates[(d + 1) % len(rates)][0] - rates[d][-1]))))
    return worst, jump
