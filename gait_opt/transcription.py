"""The four-domain hybrid gait problem, transcribed onto Drake's MathematicalProgram.

Trapezoidal direct collocation with N knots per domain. Per knot: a configuration (a tangent
displacement dq from a reference configuration, q = q_ref ⊕ dq), v, a, u and the wrench of each
stance sole. Knots on either side of a switch share their configuration; across a lift-off they
also share their velocity, and the cycle closes with the same velocity it starts with.

Stance soles are held at position, velocity and acceleration level at every knot. Trapezoidal
collocation of q and v would then over-determine the contact directions at second order, so
both collocation equations get a relaxation along the contact normals (J_cᵀ γ, as in DIRCON,
Posa et al. 2016); its slack is driven to zero by the cost.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
from pydrake.solvers import MathematicalProgram

from exotools.conventions import StateConverter
from gait_opt.cone import wrench_cone_matrix
from gait_opt.drake_glue import block_evaluator, scalar_cost_evaluator
from gait_opt.hybrid import CYCLE, transition
from gait_opt.knot_functions import KnotFunctions, SoleGeometry
from gait_opt.trajectory import DomainTrajectory, GaitTrajectory, knot_counts

ARG0, ARG1 = pin.ArgumentPosition.ARG0, pin.ArgumentPosition.ARG1
GRAVITY = 9.81


@dataclass
class Knot:
    """Indices of one knot's variables."""

    domain: int
    k: int
    config: int
    velocity: int
    a: np.ndarray = field(default=None)
    u: np.ndarray = field(default=None)
    w: dict[str, np.ndarray] = field(default_factory=dict)


@dataclass(frozen=True)
class ContactModel:
    """Sole frames and sole rectangle of the robot, and the friction coefficient."""

    frames: dict[str, int]
    half_length: float
    half_width: float
    friction: float


class GaitProblem:
    """One periodic walking gait at a target forward velocity, ready to solve.

    `reference` provides both the initial guess and the chart of each knot's configuration.
    """

    def __init__(
        self,
        model: pin.Model,
        contact: ContactModel,
        options: dict,
        velocity: float,
        reference: GaitTrajectory,
    ):
        """Declare variables, constraints and costs."""
        self.model, self.contact, self.options, self.velocity = (
            model,
            contact,
            options,
            float(velocity),
        )
        self.kf = KnotFunctions(
            model, SoleGeometry(contact.frames, contact.half_length, contact.half_width)
        )
        self.nv, self.nu = model.nv, model.nv - 6
        self.weight = sum(i.mass for i in model.inertias) * GRAVITY
        self.mass = self.weight / GRAVITY
        self.u_scale = float(options["cost"]["torque_scale_nm"])
        self.counts = knot_counts(options)
        self.prog = MathematicalProgram()
        self._probe_rng = np.random.default_rng(0)
        self._declare_variables(reference)
        self._add_bounds()
        self._add_dynamics()
        self._add_stance()
        self._add_collocation()
        self._add_transitions()
        self._add_periodicity()
        self._add_swing_and_torso()
        self._add_costs()
        self._set_initial_guess(reference)

    # ------------------------------------------------------------------ variables
    def _declare_variables(self, ref: GaitTrajectory) -> None:
        prog = self.prog
        self.T = prog.NewContinuousVariables(4, "T")
        self.anchor = prog.NewContinuousVariables(4, "anchor")  # xL, yL, xR, yR
        self.q_ref: list[np.ndarray] = []
        self.dq: list[np.ndarray] = []
        self.v: list[np.ndarray] = []
        self.knots: list[list[Knot]] = []
        for d, (dom, n) in enumerate(zip(CYCLE, self.counts, strict=True)):
            knots = []
            for k in range(n):
                if k == 0 and d > 0:
                    config = self.knots[d - 1][-1].config
                else:
                    config = self._new_config(ref.domains[d].q[k])
                liftoff_in = d > 0 and transition(d - 1)[0] == "liftoff"
                if k == 0 and liftoff_in:
                    velocity = self.knots[d - 1][-1].velocity
                elif k == 0 and d == 0:
                    velocity = -1  # the cycle's last velocity, set below
                else:
                    velocity = len(self.v)
                    self.v.append(prog.NewContinuousVariables(self.nv, f"v{d}_{k}"))
                knot = Knot(d, k, config, velocity)
                knot.a = prog.NewContinuousVariables(self.nv, f"a{d}_{k}")
                knot.u = prog.NewContinuousVariables(self.nu, f"u{d}_{k}")
                for side in dom.stance:
                    knot.w[side] = prog.NewContinuousVariables(6, f"w{side[0]}{d}_{k}")
                knots.append(knot)
            self.knots.append(knots)
        # the cycle ends with a lift-off into its own start: same velocity variable
        self.knots[0][0].velocity = self.knots[-1][-1].velocity
        self.impulse = {
            d: prog.NewContinuousVariables(12, f"impulse{d}")
            for d in range(4)
            if transition(d)[0] == "impact"
        }
        # one step-length variable per interval, chained equal: keeps each collocation
        # constraint local, so the KKT factorization does not fill in along T
        self.h = {
            (d, k): prog.NewContinuousVariables(1, f"h{d}_{k}")
            for d in range(4)
            for k in range(self.counts[d] - 1)
        }
        self.slack = {}
        for d, dom in enumerate(CYCLE):
            nc = 6 * len(dom.stance)
            for k in range(self.counts[d] - 1):
                self.slack[d, k] = (
                    prog.NewContinuousVariables(nc, f"gq{d}_{k}"),
                    prog.NewContinuousVariables(nc, f"gv{d}_{k}"),
                )
        # constant relaxation directions: the stance Jacobians at the reference
        self.relax = {}
        for d, dom in enumerate(CYCLE):
            for k in range(self.counts[d] - 1):
                q = ref.domains[d].q[k]
                self.relax[d, k] = np.hstack([self._sole_jacobian(q, s).T for s in dom.stance])

    def _new_config(self, q_ref: np.ndarray) -> int:
        self.q_ref.append(np.array(q_ref, dtype=float))
        self.dq.append(self.prog.NewContinuousVariables(self.nv, f"dq{len(self.dq)}"))
        return len(self.dq) - 1

    def _sole_jacobian(self, q: np.ndarray, side: str) -> np.ndarray:
        data = self.kf.data
        pin.computeJointJacobians(self.model, data, q)
        pin.updateFramePlacements(self.model, data)
        return self.kf.sole_jacobian(side)

    # ------------------------------------------------------------------ helpers
    def config(self, c: int, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Configuration c at displacement dq, and the chart's Jacobian d(q_ref ⊕ dq)/d dq."""
        q = pin.integrate(self.model, self.q_ref[c], dq)
        return q, pin.dIntegrate(self.model, self.q_ref[c], dq, ARG1)

    def _constraint(self, fn, lb, ub, blocks, name: str) -> None:
        sizes = [len(b) for b in blocks]
        binding = self.prog.AddConstraint(
            block_evaluator(fn, sizes),
            np.asarray(lb, float),
            np.asarray(ub, float),
            np.concatenate(blocks),
        )
        binding.evaluator().set_description(name)
        binding.evaluator().SetGradientSparsityPattern(self._sparsity(fn, sizes))

    def _sparsity(self, fn, sizes: list[int]) -> list[tuple[int, int]]:
        """Entries of the block Jacobian that are non-zero at either of two random points.

        Telling IPOPT which entries can be non-zero keeps its KKT system sparse; the blocks'
        structural zeros (another leg, a diagonal collocation term) are exact zeros.
        """
        pattern = None
        for _ in range(2):
            parts = [self._probe_rng.uniform(0.1, 0.9, n) for n in sizes]
            _, blocks = fn(parts, True)
            nonzero = np.hstack(blocks) != 0.0
            pattern = nonzero if pattern is None else pattern | nonzero
        rows, cols = np.nonzero(pattern)
        return list(zip(rows.tolist(), cols.tolist(), strict=True))

    def _all_knots(self):
        for knots in self.knots:
            yield from knots

    # ------------------------------------------------------------------ bounds
    def _add_bounds(self) -> None:
        prog, model, tr = self.prog, self.model, self.options["transcription"]
        for d, dom in enumerate(CYCLE):
            lo, hi = tr["single_support_duration_s" if dom.single else "double_support_duration_s"]
            prog.AddBoundingBoxConstraint(lo, hi, self.T[d])
        for d in range(4):
            n = self.counts[d]
            prog.AddLinearEqualityConstraint(self.T[d] - (n - 1) * self.h[d, 0][0], 0.0)
            for k in range(n - 2):
                prog.AddLinearEqualityConstraint(self.h[d, k][0] - self.h[d, k + 1][0], 0.0)
        if tr["symmetric_durations"]:
            prog.AddLinearEqualityConstraint(self.T[0] - self.T[2], 0.0)
            prog.AddLinearEqualityConstraint(self.T[1] - self.T[3], 0.0)
        prog.AddBoundingBoxConstraint(0.0, 0.0, self.anchor[0])  # the left sole starts at x = 0
        prog.AddLinearEqualityConstraint(self.anchor[1] + self.anchor[3], 0.0)  # centred in y
        lo_q, hi_q = model.lowerPositionLimit[7:], model.upperPositionLimit[7:]
        for c, dq in enumerate(self.dq):
            prog.AddBoundingBoxConstraint(
                lo_q - self.q_ref[c][7:], hi_q - self.q_ref[c][7:], dq[6:]
            )
        vmax = model.velocityLimit[6:]
        for v in self.v:
            prog.AddBoundingBoxConstraint(-vmax, vmax, v[6:])
        effort = model.effortLimit[6:] / self.u_scale
        margin = self.options["contact"]["zmp_margin_m"]
        cone = wrench_cone_matrix(
            self.contact.friction,
            self.contact.half_length - margin,
            self.contact.half_width - margin,
        )
        for knot in self._all_knots():
            prog.AddBoundingBoxConstraint(-effort, effort, knot.u)
            for w in knot.w.values():
                prog.AddLinearConstraint(cone, np.full(len(cone), -np.inf), np.zeros(len(cone)), w)
        for d in range(4):
            kind, side = transition(d)
            if kind == "liftoff":  # the lifting sole's wrench ends at zero
                prog.AddBoundingBoxConstraint(0.0, 0.0, self.knots[d][-1].w[side])

    # ------------------------------------------------------------------ dynamics
    def _add_dynamics(self) -> None:
        for knot in self._all_knots():
            sides = list(knot.w)
            c = knot.config

            def fn(parts, jac, c=c, sides=sides):
                dq, v, a, u = parts[:4]
                w = {s: parts[4 + i] * self.weight for i, s in enumerate(sides)}
                q, Jc = self.config(c, dq)
                r, J = self.kf.dynamics(q, v, a, u * self.u_scale, w, jac)
                r = r / self.weight
                if not jac:
                    return r, None
                blocks = [J["q"] @ Jc / self.weight, J["v"] / self.weight, J["a"] / self.weight]
                blocks.append(J["u"] * self.u_scale / self.weight)
                blocks += [J[s] for s in sides]
                return r, blocks

            blocks = [self.dq[c], self.v[knot.velocity], knot.a, knot.u, *knot.w.values()]
            zero = np.zeros(self.nv)
            self._constraint(fn, zero, zero, blocks, f"dynamics[{knot.domain},{knot.k}]")

    # ------------------------------------------------------------------ stance soles
    def _anchor_of(self, d: int, side: str) -> tuple[int, bool]:
        """Index of the anchor x variable and whether it is shifted by one stride."""
        return (0 if side == "left" else 2), (side == "left" and d == 3)

    def _add_stance(self) -> None:
        done_pos, done_vel = set(), set()
        first = self.knots[0][0]
        for knot in self._all_knots():
            dom = CYCLE[knot.domain]
            for side in dom.stance:
                periodic_image = knot is first  # fixed by periodicity and the last knot
                key = (knot.config, side)
                if key not in done_pos and not periodic_image:
                    done_pos.add(key)
                    self._add_sole_position(knot, side)
                key = (knot.config, knot.velocity, side)
                if key not in done_vel and not periodic_image:
                    done_vel.add(key)
                    self._add_sole_velocity(knot, side)
                self._add_sole_acceleration(knot, side)

    def _add_sole_position(self, knot: Knot, side: str) -> None:
        ax, shifted = self._anchor_of(knot.domain, side)
        c, vd = knot.config, self.velocity

        def fn(parts, jac):
            dq, anchor = parts[0], parts[1]
            q, Jc = self.config(c, dq)
            pose, J = self.kf.sole_pose(q, side, jac)
            target = np.zeros(6)
            target[:2] = anchor
            if shifted:
                target[0] += vd * np.sum(parts[2])
            r = pose - target
            if not jac:
                return r, None
            blocks = [J["q"] @ Jc, -np.eye(6)[:, :2]]
            if shifted:
                dT = np.zeros((6, 4))
                dT[0] = -vd
                blocks.append(dT)
            return r, blocks

        blocks = [self.dq[c], self.anchor[ax : ax + 2]] + ([self.T] if shifted else [])
        self._constraint(
            fn, np.zeros(6), np.zeros(6), blocks, f"sole_position[{knot.domain},{knot.k},{side}]"
        )

    def _add_sole_velocity(self, knot: Knot, side: str) -> None:
        c = knot.config

        def fn(parts, jac):
            dq, v = parts
            q, Jc = self.config(c, dq)
            r, J = self.kf.sole_velocity(q, v, side, jac)
            return r, ([J["q"] @ Jc, J["v"]] if jac else None)

        self._constraint(
            fn,
            np.zeros(6),
            np.zeros(6),
            [self.dq[c], self.v[knot.velocity]],
            f"sole_velocity[{knot.domain},{knot.k},{side}]",
        )

    def _add_sole_acceleration(self, knot: Knot, side: str) -> None:
        c = knot.config

        def fn(parts, jac):
            dq, v, a = parts
            q, Jc = self.config(c, dq)
            r, J = self.kf.sole_acceleration(q, v, a, side, jac)
            return r, ([J["q"] @ Jc, J["v"], J["a"]] if jac else None)

        self._constraint(
            fn,
            np.zeros(6),
            np.zeros(6),
            [self.dq[c], self.v[knot.velocity], knot.a],
            f"sole_acceleration[{knot.domain},{knot.k},{side}]",
        )

    # ------------------------------------------------------------------ collocation
    def _add_collocation(self) -> None:
        for d in range(4):
            n = self.counts[d]
            for k in range(n - 1):
                k0, k1 = self.knots[d][k], self.knots[d][k + 1]
                P = self.relax[d, k]
                gq, gv = self.slack[d, k]
                c0, c1 = k0.config, k1.config

                def fq(parts, jac, c0=c0, c1=c1, P=P):
                    dq0, dq1, v0, v1, g, h = parts
                    q0, J0 = self.config(c0, dq0)
                    q1, J1 = self.config(c1, dq1)
                    h = h[0]
                    r = pin.difference(self.model, q0, q1) - 0.5 * h * (v0 + v1) - P @ g
                    if not jac:
                        return r, None
                    D0 = pin.dDifference(self.model, q0, q1, ARG0)
                    D1 = pin.dDifference(self.model, q0, q1, ARG1)
                    eye = np.eye(self.nv)
                    dh = (-0.5 * (v0 + v1))[:, None]
                    return r, [D0 @ J0, D1 @ J1, -0.5 * h * eye, -0.5 * h * eye, -P, dh]

                def fv(parts, jac, P=P):
                    v0, v1, a0, a1, g, h = parts
                    h = h[0]
                    r = v1 - v0 - 0.5 * h * (a0 + a1) - P @ g
                    if not jac:
                        return r, None
                    eye = np.eye(self.nv)
                    dh = (-0.5 * (a0 + a1))[:, None]
                    return r, [-eye, eye, -0.5 * h * eye, -0.5 * h * eye, -P, dh]

                zero = np.zeros(self.nv)
                v0, v1 = self.v[k0.velocity], self.v[k1.velocity]
                h = self.h[d, k]
                self._constraint(
                    fq,
                    zero,
                    zero,
                    [self.dq[c0], self.dq[c1], v0, v1, gq, h],
                    f"collocation_q[{d},{k}]",
                )
                self._constraint(
                    fv, zero, zero, [v0, v1, k0.a, k1.a, gv, h], f"collocation_v[{d},{k}]"
                )

    # ------------------------------------------------------------------ switches
    def _add_transitions(self) -> None:
        swing = self.options["swing"]
        for d in range(3):  # the last switch closes the cycle (periodicity)
            kind, side = transition(d)
            if kind != "impact":
                continue
            pre, post = self.knots[d][-1], self.knots[d + 1][0]
            c = pre.config
            stance = CYCLE[d + 1].stance

            def fimpact(parts, jac, c=c, stance=stance):
                dq, vm, vp, lam = parts
                q, Jc = self.config(c, dq)
                scale = self.mass  # impulses in units of mass × 1 m/s
                r, J = self.kf.impact(q, vm, vp, lam * scale, stance, jac)
                if not jac:
                    return r / scale, None
                return r / scale, [
                    J["q"] @ Jc / scale,
                    J["v_minus"] / scale,
                    J["v_plus"] / scale,
                    J["impulse"],
                ]

            zero = np.zeros(self.nv)
            self._constraint(
                fimpact,
                zero,
                zero,
                [self.dq[c], self.v[pre.velocity], self.v[post.velocity], self.impulse[d]],
                f"impact[{d}]",
            )

            def fspeed(parts, jac, c=c, side=side):
                dq, v = parts
                q, Jc = self.config(c, dq)
                r, J = self.kf.sole_vertical_velocity(q, v, side, jac)
                return r, ([J["q"] @ Jc, J["v"]] if jac else None)

            self._constraint(
                fspeed,
                [-swing["max_impact_speed_m_s"]],
                [0.0],
                [self.dq[c], self.v[pre.velocity]],
                f"impact_speed[{d}]",
            )

    def _add_periodicity(self) -> None:
        first, last = self.knots[0][0], self.knots[-1][-1]
        c0, c1, vd = first.config, last.config, self.velocity

        def fn(parts, jac):
            dq0, dq1, T = parts
            q0, J0 = self.config(c0, dq0)
            q1, J1 = self.config(c1, dq1)
            shifted = q0.copy()
            shifted[0] += vd * np.sum(T)
            r = pin.difference(self.model, shifted, q1)
            if not jac:
                return r, None
            D0 = pin.dDifference(self.model, shifted, q1, ARG0)
            D1 = pin.dDifference(self.model, shifted, q1, ARG1)
            # a world-x shift of the base, seen in the base frame
            tangent = np.zeros(self.nv)
            tangent[:3] = StateConverter.base_rotation(shifted).T @ np.array([1.0, 0.0, 0.0])
            dT = np.repeat((D0 @ tangent * vd)[:, None], 4, axis=1)
            return r, [D0 @ J0, D1 @ J1, dT]

        zero = np.zeros(self.nv)
        self._constraint(fn, zero, zero, [self.dq[c0], self.dq[c1], self.T], "periodicity")

    # ------------------------------------------------------------------ swing and torso
    def _add_swing_and_torso(self) -> None:
        torso, swing = self.options["torso"], self.options["swing"]
        bound = np.radians([torso["max_roll_deg"], torso["max_pitch_deg"], torso["max_yaw_deg"]])
        first = self.knots[0][0].config
        for c in range(len(self.dq)):
            if c == first:
                continue

            def frpy(parts, jac, c=c):
                q, Jc = self.config(c, parts[0])
                r, J = self.kf.base_rpy(q, jac)
                return r, ([J["q"] @ Jc] if jac else None)

            self._constraint(frpy, -bound, bound, [self.dq[c]], f"torso[{c}]")
        for d, dom in enumerate(CYCLE):
            if not dom.single:
                continue
            n = self.counts[d]
            for k in range(1, n - 1):
                tau = k / (n - 1)
                hmin = swing["min_height_peak_m"] * np.sin(np.pi * tau) ** 2
                hmax = swing["max_height_peak_m"] * np.sin(np.pi * tau) + 0.005
                c, side = self.knots[d][k].config, dom.swing

                def fswing(parts, jac, c=c, side=side):
                    q, Jc = self.config(c, parts[0])
                    corners, Jcorner = self.kf.corner_heights(q, side, jac)
                    pose, Jpose = self.kf.sole_pose(q, side, jac)
                    gap, Jgap = self.kf.sole_lateral_gap(q, jac)
                    r = np.concatenate([corners, pose[2:3], gap])
                    if not jac:
                        return r, None
                    J = np.vstack([Jcorner["q"], Jpose["q"][2:3], Jgap["q"]])
                    return r, [J @ Jc]

                lb = [hmin] * 4 + [-np.inf, swing["min_lateral_gap_m"]]
                ub = [np.inf] * 4 + [hmax, swing["max_lateral_gap_m"]]
                self._constraint(fswing, lb, ub, [self.dq[c]], f"swing[{d},{k}]")

    # ------------------------------------------------------------------ costs
    def _add_costs(self) -> None:
        """Mean over the cycle of ||u/u_scale||² (+ small ||a||²), and the relaxation slack.

        Dividing the integral by the period keeps the optimizer from shrinking the steps just
        to shorten the integral; it then weighs torques, not time.
        """
        cost = self.options["cost"]
        wu, wa = cost["torque_weight"], cost["acceleration_weight"]
        for knot in self._all_knots():
            n = self.counts[knot.domain]
            edge = 0.5 if knot.k in (0, n - 1) else 1.0
            d = knot.domain
            h = self.h[d, min(knot.k, n - 2)]

            def fn(parts, jac, edge=edge, d=d):
                u, a, h, T = parts
                period = np.sum(T)
                value = edge * (wu * u @ u + wa * a @ a)
                r = np.array([h[0] * value / period])
                if not jac:
                    return r, None
                scale = h[0] / period
                return r, [
                    2 * scale * edge * wu * u[None, :],
                    2 * scale * edge * wa * a[None, :],
                    np.array([[value / period]]),
                    np.full((1, 4), -r[0] / period),
                ]

            blocks = [knot.u, knot.a, h, self.T]
            self.prog.AddCost(
                scalar_cost_evaluator(fn, [len(b) for b in blocks]), np.concatenate(blocks)
            )
        slack = np.concatenate([np.concatenate(pair) for pair in self.slack.values()])
        self.prog.AddQuadraticCost(
            cost["slack_weight"] * np.eye(len(slack)), np.zeros(len(slack)), slack, is_convex=True
        )

    # ------------------------------------------------------------------ guess and answer
    def _set_initial_guess(self, ref: GaitTrajectory) -> None:
        prog = self.prog
        prog.SetInitialGuess(self.T, [d.duration for d in ref.domains])
        for (d, _), h in self.h.items():
            prog.SetInitialGuess(h, [ref.domains[d].duration / (self.counts[d] - 1)])
        for dq in self.dq:
            prog.SetInitialGuess(dq, np.zeros(self.nv))
        left0 = ref.domains[0].q[0]
        data = self.kf.data
        pin.framesForwardKinematics(self.model, data, left0)
        pl = data.oMf[self.contact.frames["left"]].translation
        q1 = ref.domains[1].q[0]
        pin.framesForwardKinematics(self.model, data, q1)
        pr = data.oMf[self.contact.frames["right"]].translation
        prog.SetInitialGuess(self.anchor, [0.0, pl[1], pr[0] - pl[0], pr[1]])
        for knot in self._all_knots():
            dom = ref.domains[knot.domain]
            prog.SetInitialGuess(self.v[knot.velocity], dom.v[knot.k])
            prog.SetInitialGuess(knot.a, dom.a[knot.k])
            prog.SetInitialGuess(knot.u, dom.u[knot.k] / self.u_scale)
            for side, w in knot.w.items():
                prog.SetInitialGuess(w, dom.wrench[side][knot.k] / self.weight)
        for d, lam in self.impulse.items():
            prog.SetInitialGuess(lam, ref.impulses.get(d, np.zeros(12)) / self.mass)
        for gq, gv in self.slack.values():
            prog.SetInitialGuess(gq, np.zeros(len(gq)))
            prog.SetInitialGuess(gv, np.zeros(len(gv)))

    def trajectory(self, x: np.ndarray) -> GaitTrajectory:
        """The gait held by a decision vector (e.g. a solver's answer)."""
        prog = self.prog

        def val(var):
            return np.asarray(x)[prog.FindDecisionVariableIndices(np.atleast_1d(var))]

        T = val(self.T)
        domains = []
        t0 = 0.0
        for d, dom in enumerate(CYCLE):
            n = self.counts[d]
            qs, vs, as_, us, ws = [], [], [], [], {s: [] for s in dom.stance}
            for knot in self.knots[d]:
                qs.append(
                    pin.integrate(self.model, self.q_ref[knot.config], val(self.dq[knot.config]))
                )
                vs.append(val(self.v[knot.velocity]))
                as_.append(val(knot.a))
                us.append(val(knot.u) * self.u_scale)
                for s in dom.stance:
                    ws[s].append(val(knot.w[s]) * self.weight)
            domains.append(
                DomainTrajectory(
                    dom.name,
                    dom.stance,
                    float(T[d]),
                    t0 + np.linspace(0, T[d], n),
                    np.array(qs),
                    np.array(vs),
                    np.array(as_),
                    np.array(us),
                    {s: np.array(w) for s, w in ws.items()},
                )
            )
            t0 += float(T[d])
        impulses = {d: val(lam) * self.mass for d, lam in self.impulse.items()}
        return GaitTrajectory(self.velocity, domains, impulses)
