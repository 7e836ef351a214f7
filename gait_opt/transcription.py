"""The four-domain hybrid gait problem, assembled on Drake's MathematicalProgram.

Trapezoidal direct collocation with N knots per domain. Per knot: a configuration (a tangent
displacement dq from a reference configuration, q = q_ref ⊕ dq), v, a, u and the wrench of each
stance sole. Knots on either side of a switch share their configuration; across a lift-off they
also share their velocity, and the cycle closes with the same velocity it starts with.

The virtual constraints are decision variables, as in FROST: each domain's Bezier coefficients
α, with every knot's joint angles equal to y_d(τ_k, α) (linear constraints), so the stored
curves are the optimized trajectory itself.

Stance soles are held at position, velocity and acceleration level at every knot. Trapezoidal
collocation of q and v would then over-determine the contact directions at second order, so
both collocation equations get a relaxation along the contact normals (J_cᵀ γ, as in DIRCON,
Posa et al. 2016); its slack is driven to zero by the cost.

The variables are declared by `gait_opt.knot_layout` (which also reads a gait back from a
solution), the nonlinear families live in `gait_opt.constraints`; this module binds each family
instance to its blocks, and adds the costs and the initial guess.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from pydrake.solvers import MathematicalProgram

from exotools.constants import GRAVITY
from exotools.errors import ExotoolsError
from exotools.gait import bezier
from exotools.gait.cone import wrench_cone_matrix
from exotools.gait.swing_profile import swing_ceiling, swing_floor
from gait_opt import constraints as cf
from gait_opt.drake_glue import block_evaluator, scalar_cost_evaluator
from gait_opt.ensemble import Ensemble, Member
from gait_opt.hybrid import CYCLE, transition
from gait_opt.knot_functions import KnotFunctions, SoleGeometry
from gait_opt.knot_layout import KnotLayout
from gait_opt.mirror import SWAP, Mirror
from gait_opt.options import GaitOptions
from gait_opt.trajectory import GaitTrajectory, knot_counts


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
    `dynamics` replaces the Pinocchio dynamics residual (e.g. Drake's, see
    `gait_opt.drake_dynamics`); it has the signature of `KnotFunctions.dynamics`.
    """

    def __init__(
        self,
        model: pin.Model,
        contact: ContactModel,
        options: GaitOptions,
        velocity: float,
        reference: GaitTrajectory,
        dynamics: cf.DynamicsFunction | None = None,
        variants: Sequence[Member] = (),
    ):
        """Declare variables, constraints and costs; with `variants`, the robust library's
        ensemble (gait_opt.ensemble) on the same motion."""
        self.model, self.contact, self.options = model, contact, options
        self.velocity = float(velocity)
        self.kf = KnotFunctions(
            model, SoleGeometry(contact.frames, contact.half_length, contact.half_width)
        )
        self.dynamics_function = dynamics if dynamics is not None else self.kf.dynamics
        self.nv, self.nu = model.nv, model.nv - 6
        self.weight = sum(i.mass for i in model.inertias) * GRAVITY
        self.mass = self.weight / GRAVITY
        self.u_scale = options.cost.torque_scale_nm
        self.mirror = self._mirror_if_symmetric()
        self.domains = CYCLE[:2] if self.mirror is not None else CYCLE
        self.counts = knot_counts(options)[: len(self.domains)]
        if self.hermite_simpson and any(n % 2 == 0 for n in self.counts):
            raise ExotoolsError(
                "gait option transcription.method = 'hermite_simpson' needs an odd number of "
                f"knots per domain (pairs of intervals), got {self.counts}"
            )
        self.degrees = [min(options.bezier.degree, n - 1) for n in self.counts]
        self.prog = MathematicalProgram()
        self._probe_rng = np.random.default_rng(0)
        self.layout = KnotLayout(
            self.prog,
            model,
            self.domains,
            self.counts,
            self.degrees,
            self.hermite_simpson,
            self.mirror is None,
            reference,
            self._sole_jacobian,
        )
        self._add_bounds()
        self._add_virtual_constraints()
        self._add_curves_follow_knots()
        self._add_knot_rates_on_curves()
        self._declare_curve_samples()
        self._add_dynamics()
        self._add_stance()
        self._add_collocation()
        self._add_transitions()
        if self.mirror is None:
            self._add_periodicity()
        else:
            self._add_mirror_periodicity()
        self._add_swing_and_torso()
        self._add_costs()
        self._set_initial_guess(reference)
        self.ensemble = Ensemble(self, list(variants)) if variants else None

    def _mirror_if_symmetric(self) -> Mirror | None:
        """The left/right mirror, when the options ask for a half cycle and the model is its
        own mirror image (else the whole cycle is transcribed)."""
        if not self.options.transcription.half_cycle:
            return None
        try:
            mirror = Mirror(self.model)
        except ValueError:
            return None
        return mirror if mirror.holds(self.contact.frames, np.random.default_rng(0)) else None

    @property
    def hermite_simpson(self) -> bool:
        """Whether the transcription is Hermite–Simpson (else trapezoidal)."""
        return self.options.transcription.method == "hermite_simpson"

    def _sole_jacobian(self, q: np.ndarray, side: str) -> np.ndarray:
        data = self.kf.data
        pin.computeJointJacobians(self.model, data, q)
        pin.updateFramePlacements(self.model, data)
        return self.kf.sole_jacobian(side)

    # ------------------------------------------------------------------ binding helpers
    def _bind(self, fn: cf.GaitFunction, lb, ub, blocks: list[np.ndarray], index) -> None:
        sizes = [len(b) for b in blocks]
        binding = self.prog.AddConstraint(
            block_evaluator(fn, sizes),
            np.asarray(lb, float),
            np.asarray(ub, float),
            np.concatenate(blocks),
        )
        binding.evaluator().set_description(f"{fn.name}[{index}]")
        binding.evaluator().SetGradientSparsityPattern(self._sparsity(fn, sizes))

    def bind_equal(self, fn: cf.GaitFunction, size: int, blocks, index) -> None:
        """Bind `fn`(blocks) = 0, named `fn.name[index]`."""
        self._bind(fn, np.zeros(size), np.zeros(size), blocks, index)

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

    def cone(self) -> np.ndarray:
        """The wrench-cone rows A (A w ≤ 0), centre of pressure kept the margin inside, with
        the friction pyramid inscribed in Coulomb's cone (μ/√2: its corners lie on the cone)."""
        margin = self.options.contact.zmp_margin_m
        return wrench_cone_matrix(
            self.contact.friction / np.sqrt(2.0),
            self.contact.half_length - margin,
            self.contact.half_width - margin,
        )

    # ------------------------------------------------------------------ bounds
    def effort_reserve(self) -> np.ndarray:
        """Per actuated joint, the share of its limit `[effort]` keeps out of the plan."""
        return self.options.effort.for_joints(list(self.model.names[2:]))

    def _add_bounds(self) -> None:
        prog, model, tr = self.prog, self.model, self.options.transcription
        for d, dom in enumerate(self.domains):
            lo, hi = tr.single_support_duration_s if dom.single else tr.double_support_duration_s
            prog.AddBoundingBoxConstraint(lo, hi, self.layout.T[d])
        for d, n in enumerate(self.counts):
            prog.AddLinearEqualityConstraint(
                self.layout.T[d] - (n - 1) * self.layout.h[d, 0][0], 0.0
            )
            for k in range(n - 2):
                prog.AddLinearEqualityConstraint(
                    self.layout.h[d, k][0] - self.layout.h[d, k + 1][0], 0.0
                )
        if tr.symmetric_durations and self.mirror is None:  # the mirror makes them so
            prog.AddLinearEqualityConstraint(self.layout.T[0] - self.layout.T[2], 0.0)
            prog.AddLinearEqualityConstraint(self.layout.T[1] - self.layout.T[3], 0.0)
        prog.AddBoundingBoxConstraint(
            0.0, 0.0, self.layout.anchor[0]
        )  # the left sole starts at x = 0
        prog.AddLinearEqualityConstraint(
            self.layout.anchor[1] + self.layout.anchor[3], 0.0
        )  # centred in y
        lo_q, hi_q = model.lowerPositionLimit[7:], model.upperPositionLimit[7:]
        for chart, dq in zip(self.layout.charts, self.layout.dq, strict=True):
            prog.AddBoundingBoxConstraint(lo_q - chart.q_ref[7:], hi_q - chart.q_ref[7:], dq[6:])
        vmax = model.velocityLimit[6:]
        for v in self.layout.v:
            prog.AddBoundingBoxConstraint(-vmax, vmax, v[6:])
        effort = model.effortLimit[6:] * (1.0 - self.effort_reserve()) / self.u_scale
        cone = self.cone()
        below = np.full(len(cone), -np.inf)
        for knot in self.layout.all_knots():
            prog.AddBoundingBoxConstraint(-effort, effort, knot.u)
            for w in knot.w.values():
                prog.AddLinearConstraint(cone, below, np.zeros(len(cone)), w)
        for d, lam in self.layout.impulse.items():
            # the ground can only push: each sole's impact impulse lies in its own cone
            for i, _ in enumerate(CYCLE[(d + 1) % 4].stance):
                binding = prog.AddLinearConstraint(
                    cone, below, np.zeros(len(cone)), lam[6 * i : 6 * i + 6]
                )
                binding.evaluator().set_description(f"impulse_cone[{d},{i}]")
        for d in range(len(self.domains)):
            kind, side = transition(d)
            if kind == "liftoff":  # the lifting sole's wrench ends at zero
                prog.AddBoundingBoxConstraint(0.0, 0.0, self.layout.knots[d][-1].w[side])
                self._add_weight_transfer(d, side)

    def _add_weight_transfer(self, d: int, lifting: str) -> None:
        """With `[contact] even_transfer`: at knot k of the double support d, the leading sole
        carries k / (n − 1) of the two soles' normal load, give or take
        `transfer_band_intervals` of one interval's share. Linear in the wrenches."""
        c = self.options.contact
        if not c.even_transfer:
            return
        knots = self.layout.knots[d]
        n = len(knots)
        band = c.transfer_band_intervals / (n - 1)
        leading = SWAP[lifting]
        for knot in knots:
            share = knot.k / (n - 1)
            lead, trail = knot.w[leading][2], knot.w[lifting][2]  # normal forces
            for bound, sense in ((min(share + band, 1.0), 1.0), (max(share - band, 0.0), -1.0)):
                # sense (lead − bound (lead + trail)) ≤ 0
                binding = self.prog.AddLinearConstraint(
                    sense * np.array([[1.0 - bound, -bound]]),
                    [-np.inf],
                    [0.0],
                    [lead, trail],
                )
                binding.evaluator().set_description(f"weight_transfer[{d},{knot.k}]")

    def _add_virtual_constraints(self) -> None:
        """Every knot's joint angles equal its domain's Bezier outputs: q_j = B(τ_k) α.

        Linear in (α, dq): the joints' part of q_ref ⊕ dq is q_ref + dq.
        """
        for d, knots in enumerate(self.layout.knots):
            n, alpha = len(knots), self.layout.alpha[d]
            basis = bezier.bernstein(self.degrees[d], np.linspace(0.0, 1.0, n))
            flat = alpha.reshape(-1)  # row-major: joint i's coefficients are contiguous
            for knot in knots:
                A = np.hstack([np.kron(np.eye(self.nu), basis[knot.k]), -np.eye(self.nu)])
                binding = self.prog.AddLinearEqualityConstraint(
                    A,
                    self.layout.charts[knot.config].q_ref[7:],
                    np.concatenate([flat, self.layout.dq[knot.config][6:]]),
                )
                binding.evaluator().set_description(f"virtual_constraint[{d},{knot.k}]")

    def _add_knot_rates_on_curves(self) -> None:
        """Every knot's joint rates within `[bezier] max_rate_gap_rad_s` of its domain's
        Bezier rates (what the controller tracks; 0: free), and within
        `max_rate_gap_at_liftoff_rad_s` at a lift-off, where both domains share the knot: the
        tracked rate is continuous there to twice that bound, as the physical velocity is."""
        bezier_options = self.options.bezier
        for d, knots in enumerate(self.layout.knots):
            n = len(knots)
            liftoff_in = transition((d - 1) % len(CYCLE))[0] == "liftoff"
            liftoff_out = transition(d)[0] == "liftoff"
            for knot in knots:
                at_liftoff = (knot.k == 0 and liftoff_in) or (knot.k == n - 1 and liftoff_out)
                bound = (
                    bezier_options.max_rate_gap_at_liftoff_rad_s
                    if at_liftoff
                    else bezier_options.max_rate_gap_rad_s
                )
                if bound == 0.0:
                    continue  # off
                fn = cf.KnotRatesOnCurve(self.degrees[d], knot.k / (n - 1), self.nu, n - 1)
                h = self.layout.h[d, min(knot.k, n - 2)]
                blocks = [self.layout.v[knot.velocity][6:], self.layout.alpha[d].reshape(-1), h]
                lb, ub = np.full(self.nu, -bound), np.full(self.nu, bound)
                self._bind(fn, lb, ub, blocks, f"{d},{knot.k}")

    def _add_curves_follow_knots(self) -> None:
        """At every mid-interval, each curve within `[bezier] max_between_knots_rad` of the
        cubic Hermite through the knots' angles and rates (the check's `bezier_between`)."""
        bound = self.options.bezier.max_between_knots_rad
        for d, knots in enumerate(self.layout.knots):
            n = len(knots)
            for k in range(n - 1):
                fn = cf.CurveFollowsKnots(self.degrees[d], k / (n - 1), (k + 1) / (n - 1), self.nu)
                v0, v1 = (
                    self.layout.v[knots[k].velocity][6:],
                    self.layout.v[knots[k + 1].velocity][6:],
                )
                blocks = [self.layout.alpha[d].reshape(-1), v0, v1, self.layout.h[d, k]]
                self._bind(
                    fn, np.full(self.nu, -bound), np.full(self.nu, bound), blocks, f"{d},{k}"
                )

    # ------------------------------------------------------------------ dynamics
    def _add_dynamics(self) -> None:
        for knot in self.layout.all_knots():
            sides = list(knot.w)
            fn = cf.Dynamics(
                self.layout.charts[knot.config],
                self.dynamics_function,
                sides,
                self.weight,
                self.u_scale,
            )
            blocks = [self.layout.dq[knot.config], self.layout.v[knot.velocity], knot.a, knot.u]
            self.bind_equal(fn, self.nv, blocks + list(knot.w.values()), f"{knot.domain},{knot.k}")

    # ------------------------------------------------------------------ stance soles
    def _add_stance(self) -> None:
        done_pos, done_vel = set(), set()
        first = self.layout.knots[0][0]
        for knot in self.layout.all_knots():
            dom = self.domains[knot.domain]
            chart, dq, v = (
                self.layout.charts[knot.config],
                self.layout.dq[knot.config],
                self.layout.v[knot.velocity],
            )
            index = f"{knot.domain},{knot.k},"
            for side in dom.stance:
                periodic_image = knot is first  # fixed by periodicity and the last knot
                if (knot.config, side) not in done_pos and not periodic_image:
                    done_pos.add((knot.config, side))
                    ax = 0 if side == "left" else 2
                    shifted = side == "left" and knot.domain == 3  # next stride's left sole
                    fn = cf.SolePosition(chart, self.kf, side, self.velocity if shifted else None)
                    blocks = [dq, self.layout.anchor[ax : ax + 2]] + (
                        [self.layout.T] if shifted else []
                    )
                    self.bind_equal(fn, 6, blocks, index + side)
                key = (knot.config, knot.velocity, side)
                if key not in done_vel and not periodic_image:
                    done_vel.add(key)
                    self.bind_equal(cf.SoleVelocity(chart, self.kf, side), 6, [dq, v], index + side)
                self.bind_equal(
                    cf.SoleAcceleration(chart, self.kf, side), 6, [dq, v, knot.a], index + side
                )

    # ------------------------------------------------------------------ collocation
    def _add_collocation(self) -> None:
        for d in range(len(self.domains)):
            for k in self.layout.segments(d):
                P = self.layout.relax[d, k]
                gq, gv = self.layout.slack[d, k]
                h = self.layout.h[d, k]
                if self.hermite_simpson:
                    k0, kc, k1 = self.layout.knots[d][k : k + 3]
                    charts = [self.layout.charts[x.config] for x in (k0, kc, k1)]
                    dqs = [self.layout.dq[x.config] for x in (k0, kc, k1)]
                    vs = [self.layout.v[x.velocity] for x in (k0, kc, k1)]
                    fq = cf.HermiteSimpsonConfiguration(*charts, P)
                    self.bind_equal(fq, 2 * self.nv, [*dqs, *vs, gq, h], f"{d},{k}")
                    fv = cf.HermiteSimpsonVelocity(P)
                    accelerations = [k0.a, kc.a, k1.a]
                    self.bind_equal(fv, 2 * self.nv, [*vs, *accelerations, gv, h], f"{d},{k}")
                    continue
                k0, k1 = self.layout.knots[d][k], self.layout.knots[d][k + 1]
                v0, v1 = self.layout.v[k0.velocity], self.layout.v[k1.velocity]
                fq = cf.ConfigurationCollocation(
                    self.layout.charts[k0.config], self.layout.charts[k1.config], P
                )
                blocks = [self.layout.dq[k0.config], self.layout.dq[k1.config], v0, v1, gq, h]
                self.bind_equal(fq, self.nv, blocks, f"{d},{k}")
                fv = cf.VelocityCollocation(P)
                self.bind_equal(fv, self.nv, [v0, v1, k0.a, k1.a, gv, h], f"{d},{k}")

    # ------------------------------------------------------------------ switches
    def _add_transitions(self) -> None:
        swing = self.options.swing
        for d in range(len(self.domains) - 1):  # the last switch closes the cycle
            kind, side = transition(d)
            if kind != "impact":
                continue
            pre, post = self.layout.knots[d][-1], self.layout.knots[d + 1][0]
            chart, dq = self.layout.charts[pre.config], self.layout.dq[pre.config]
            vm, vp = self.layout.v[pre.velocity], self.layout.v[post.velocity]
            fn = cf.Impact(chart, self.kf, CYCLE[d + 1].stance, self.mass)
            self.bind_equal(fn, self.nv, [dq, vm, vp, self.layout.impulse[d]], d)
            self._bind(
                cf.TouchdownSpeed(chart, self.kf, side),
                [-swing.max_impact_speed_m_s],
                [0.0],
                [dq, vm],
                d,
            )

    def _add_periodicity(self) -> None:
        first, last = self.layout.knots[0][0].config, self.layout.knots[-1][-1].config
        fn = cf.Periodicity(self.layout.charts[first], self.layout.charts[last], self.velocity)
        self.bind_equal(
            fn, self.nv, [self.layout.dq[first], self.layout.dq[last], self.layout.T], "cycle"
        )

    def _add_mirror_periodicity(self) -> None:
        """The first step's end is its start mirrored and shifted by one step, in q and v."""
        first, last = self.layout.knots[0][0], self.layout.knots[-1][-1]
        fn = cf.Periodicity(
            self.layout.charts[first.config],
            self.layout.charts[last.config],
            self.velocity,
            self.mirror,
        )
        blocks = [self.layout.dq[first.config], self.layout.dq[last.config], self.layout.T]
        self.bind_equal(fn, self.nv, blocks, "half_cycle")
        A = np.hstack([self.mirror.tangent_matrix(), -np.eye(self.nv)])
        binding = self.prog.AddLinearEqualityConstraint(
            A,
            np.zeros(self.nv),
            np.concatenate([self.layout.v[first.velocity], self.layout.v[last.velocity]]),
        )
        binding.evaluator().set_description("half_cycle_velocity")
        # the start's stance sole is the image of the end's right sole: one step ahead of the
        # left anchor (the rest of its placement follows from the mirror)
        self.prog.AddLinearEqualityConstraint(
            self.layout.anchor[2] - self.velocity * sum(self.layout.T), 0.0
        ).evaluator().set_description("half_cycle_step")

    # ------------------------------------------------------------------ swing and torso
    def _add_swing_and_torso(self) -> None:
        torso = self.options.torso
        bound = np.radians([torso.max_roll_deg, torso.max_pitch_deg, torso.max_yaw_deg])
        first = self.layout.knots[0][0].config
        for c, chart in enumerate(self.layout.charts):
            if c != first:
                self._bind(cf.TorsoAttitude(chart, self.kf), -bound, bound, [self.layout.dq[c]], c)
        for d in range(len(self.domains)):
            self._add_curve_geometry(d)

    def _add_curve_geometry(self, d: int) -> None:
        """Along domain d's curves, at every knot and at the samples between: the swing sole
        above h_min(τ) and below h_max(τ), the soles' centres apart laterally within bounds,
        and every corner of the other sole beyond the reference sole's edge by the minimum
        gap. Each sample's joint angles are variables tied to the curves by linear rows, so
        no constraint row spans a whole domain's coefficients."""
        swing, dom = self.options.swing, self.domains[d]
        knots = self.layout.knots[d]
        n = len(knots)
        edge = self.contact.half_width + swing.min_sole_gap_m
        q_base = self.layout.charts[knots[0].config].q_ref
        zero = np.zeros(self.nu)
        per = self.between(d) + 1
        for i in range((n - 1) * per + 1):
            t = i / ((n - 1) * per)
            lb, ub = [], []
            if dom.single:
                inside = 0.0 < t < 1.0  # at the ends the sole is a stance sole, flat
                lb += [swing_floor(swing.min_height_peak_m, t) if inside else -np.inf] * 4 + [
                    -np.inf
                ]
                ub += [np.inf] * 4 + [
                    swing_ceiling(swing.max_height_peak_m, t) if inside else np.inf
                ]
            lb += [swing.min_lateral_gap_m] + [edge] * 4
            ub += [swing.max_lateral_gap_m] + [np.inf] * 4
            if i % per == 0:  # a knot: its own joint angles
                c = knots[i // per].config
                block, offset = self.layout.dq[c][6:], self.layout.charts[c].q_ref[7:]
            else:
                block, offset = self.samples[d, i], zero
            fn = cf.SolesOnCurve(self.kf, q_base, offset, dom.stance[0], dom.single)
            self._bind(fn, lb, ub, [block], f"{d},{i}")

    def between(self, d: int) -> int:
        """Curve samples inside each knot interval of domain d: `[swing]
        samples_between_knots` in single support; none in double support, where both soles
        are held flat at every knot and the curves barely move them between."""
        return self.options.swing.samples_between_knots if self.domains[d].single else 0

    def _declare_curve_samples(self) -> None:
        """Joint-angle variables at the curve samples between the knots, y = B(τ) α."""
        self.samples: dict[tuple[int, int], np.ndarray] = {}
        for d, n in enumerate(self.counts):
            flat = self.layout.alpha[d].reshape(-1)
            per = self.between(d) + 1
            for i in range((n - 1) * per + 1):
                if i % per == 0:
                    continue  # a knot
                y = self.prog.NewContinuousVariables(self.nu, f"y{d}_{i}")
                A = np.hstack([np.kron(np.eye(self.nu), self.sample_basis(d, i)), -np.eye(self.nu)])
                self.prog.AddLinearEqualityConstraint(
                    A, np.zeros(self.nu), np.concatenate([flat, y])
                ).evaluator().set_description(f"curve_sample[{d},{i}]")
                self.samples[d, i] = y

    def sample_basis(self, d: int, i: int) -> np.ndarray:
        """Bernstein row of domain d's curve sample i (of (n − 1)(samples + 1) + 1 phases)."""
        t = i / ((self.counts[d] - 1) * (self.between(d) + 1))
        return bezier.bernstein(self.degrees[d], np.array([t]))[0]

    # ------------------------------------------------------------------ costs
    def _add_costs(self) -> None:
        """Mean over the cycle of ||u/u_scale||² (+ small ||a||²), and the relaxation slack."""
        cost = self.options.cost
        for knot in self.layout.all_knots():
            n = self.counts[knot.domain]
            edge = self._quadrature_weight(knot.k, n)
            h = self.layout.h[knot.domain, min(knot.k, n - 2)]
            fn = cf.KnotEffort(cost.torque_weight, cost.acceleration_weight, edge)
            blocks = [knot.u, knot.a, h, self.layout.T]
            binding = self.prog.AddCost(
                scalar_cost_evaluator(fn, [len(b) for b in blocks]), np.concatenate(blocks)
            )
            binding.evaluator().set_description(f"{fn.name}[{knot.domain},{knot.k}]")
        slack = np.concatenate([np.concatenate(pair) for pair in self.layout.slack.values()])
        self.prog.AddQuadraticCost(
            cost.slack_weight * np.eye(len(slack)), np.zeros(len(slack)), slack, is_convex=True
        )

    def _quadrature_weight(self, k: int, n: int) -> float:
        """Weight of knot k of n in the domain's quadrature, in units of the knot spacing:
        the trapezoid rule, or Simpson's on each pair of intervals."""
        if not self.hermite_simpson:
            return 0.5 if k in (0, n - 1) else 1.0
        if k % 2:
            return 4.0 / 3.0
        return 1.0 / 3.0 if k in (0, n - 1) else 2.0 / 3.0

    # ------------------------------------------------------------------ guess and answer
    def _set_initial_guess(self, ref: GaitTrajectory) -> None:
        prog = self.prog
        nd = len(self.domains)
        prog.SetInitialGuess(self.layout.T, [d.duration for d in ref.domains[:nd]])
        for (d, _), h in self.layout.h.items():
            prog.SetInitialGuess(h, [ref.domains[d].duration / (self.counts[d] - 1)])
        for dq in self.layout.dq:
            prog.SetInitialGuess(dq, np.zeros(self.nv))
        data = self.kf.data
        pin.framesForwardKinematics(self.model, data, ref.domains[0].q[0])
        pl = data.oMf[self.contact.frames["left"]].translation
        pin.framesForwardKinematics(self.model, data, ref.domains[1].q[0])
        pr = data.oMf[self.contact.frames["right"]].translation
        prog.SetInitialGuess(self.layout.anchor, [0.0, pl[1], pr[0] - pl[0], pr[1]])
        for knot in self.layout.all_knots():
            dom = ref.domains[knot.domain]
            prog.SetInitialGuess(self.layout.v[knot.velocity], dom.v[knot.k])
            prog.SetInitialGuess(knot.a, dom.a[knot.k])
            prog.SetInitialGuess(knot.u, dom.u[knot.k] / self.u_scale)
            for side, w in knot.w.items():
                prog.SetInitialGuess(w, dom.wrench[side][knot.k] / self.weight)
        for d, lam in self.layout.impulse.items():
            guess = ref.impulses.get(d)
            if guess is None:
                guess = self._impulse_of(ref, d)
            prog.SetInitialGuess(lam, guess / self.mass)
        for d, dom in enumerate(ref.domains[:nd]):
            tau = np.linspace(0.0, 1.0, self.counts[d])
            coeffs, _ = bezier.fit(tau, dom.q[:, 7:], self.degrees[d])
            prog.SetInitialGuess(self.layout.alpha[d], coeffs)
        for (d, i), y in self.samples.items():
            prog.SetInitialGuess(
                y, prog.GetInitialGuess(self.layout.alpha[d]) @ self.sample_basis(d, i)
            )
        for gq, gv in self.layout.slack.values():
            prog.SetInitialGuess(gq, np.zeros(len(gq)))
            prog.SetInitialGuess(gv, np.zeros(len(gv)))

    def _impulse_of(self, ref: GaitTrajectory, d: int) -> np.ndarray:
        """The impulses that explain the reference's velocity jump at the impact out of d."""
        q = ref.domains[d + 1].q[0]
        jump = ref.domains[d + 1].v[0] - ref.domains[d].v[-1]
        r, J = self.kf.impact(q, np.zeros(self.nv), jump, np.zeros(12), CYCLE[d + 1].stance)
        lam, *_ = np.linalg.lstsq(-J["impulse"], r, rcond=None)
        return lam

    def trajectory(self, x: np.ndarray) -> GaitTrajectory:
        """The gait held by a decision vector (e.g. a solver's answer)."""
        return self.layout.trajectory(
            x, self.u_scale, self.weight, self.mass, self.mirror, self.velocity
        )
