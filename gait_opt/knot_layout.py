"""The decision variables of a gait problem and how to read a gait back from them.

`KnotLayout` declares every variable of the transcription on a MathematicalProgram, in a fixed
order: per domain the durations T, the stance anchors, each knot's configuration (a tangent
displacement dq from a reference configuration, shared by the knots on either side of a switch),
velocity (shared across a lift-off, and by the cycle's end and start), acceleration, torque and
stance wrenches; the impact impulses, the Bezier coefficients α, one step length per interval
and the collocation slacks along constant relaxation directions (the stance Jacobians at the
reference). `trajectory` reads a decision vector back as a gait.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
from pydrake.solvers import MathematicalProgram

from gait_opt import constraints as cf
from gait_opt.hybrid import CYCLE, CycleDomain, transition
from gait_opt.mirror import SWAP, Mirror
from gait_opt.trajectory import DomainTrajectory, GaitTrajectory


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


class KnotLayout:
    """Every decision variable of one gait problem (see the module docstring)."""

    def __init__(
        self,
        prog: MathematicalProgram,
        model: pin.Model,
        domains: Sequence[CycleDomain],
        counts: Sequence[int],
        degrees: Sequence[int],
        hermite_simpson: bool,
        whole_cycle: bool,
        ref: GaitTrajectory,
        sole_jacobian: Callable[[np.ndarray, str], np.ndarray],
    ):
        """Declare the variables; `ref` gives each configuration's chart and the relaxation
        directions, `whole_cycle` (no mirror) closes the cycle on its own start velocity."""
        self.prog, self.model = prog, model
        self.domains, self.counts, self.degrees = list(domains), list(counts), list(degrees)
        self.hermite_simpson = hermite_simpson
        self.nv, self.nu = model.nv, model.nv - 6
        nd = len(self.domains)
        self.T = prog.NewContinuousVariables(nd, "T")
        self.anchor = prog.NewContinuousVariables(4, "anchor")  # xL, yL, xR, yR
        self.charts: list[cf.Chart] = []
        self.dq: list[np.ndarray] = []
        self.v: list[np.ndarray] = []
        self.knots: list[list[Knot]] = []
        for d, (dom, n) in enumerate(zip(self.domains, self.counts, strict=True)):
            knots = []
            for k in range(n):
                if k == 0 and d > 0:
                    config = self.knots[d - 1][-1].config
                else:
                    config = self._new_config(ref.domains[d].q[k])
                liftoff_in = d > 0 and transition(d - 1)[0] == "liftoff"
                if k == 0 and liftoff_in:
                    velocity = self.knots[d - 1][-1].velocity
                elif k == 0 and d == 0 and whole_cycle:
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
        if whole_cycle:
            # the cycle ends with a lift-off into its own start: same velocity variable
            self.knots[0][0].velocity = self.knots[-1][-1].velocity
        self.impulse = {
            d: prog.NewContinuousVariables(12, f"impulse{d}")
            for d in range(nd)
            if transition(d)[0] == "impact"
        }
        self.alpha = [
            prog.NewContinuousVariables(self.nu, m + 1, f"alpha{d}")
            for d, m in enumerate(self.degrees)
        ]
        # one step-length variable per interval, chained equal: keeps each collocation
        # constraint local, so the KKT factorization does not fill in along T
        self.h = {
            (d, k): prog.NewContinuousVariables(1, f"h{d}_{k}")
            for d in range(nd)
            for k in range(self.counts[d] - 1)
        }
        self.slack = {}
        for d, dom in enumerate(self.domains):
            nc = 6 * len(dom.stance) * (2 if self.hermite_simpson else 1)
            for k in self.segments(d):
                self.slack[d, k] = (
                    prog.NewContinuousVariables(nc, f"gq{d}_{k}"),
                    prog.NewContinuousVariables(nc, f"gv{d}_{k}"),
                )
        # constant relaxation directions: the stance Jacobians at the reference
        self.relax = {}
        for d, dom in enumerate(self.domains):
            for k in self.segments(d):
                q = ref.domains[d].q[k]
                self.relax[d, k] = np.hstack([sole_jacobian(q, s).T for s in dom.stance])

    def segments(self, d: int) -> range:
        """First knots of domain d's collocation segments: every interval (trapezoidal), or
        every pair of intervals, whose middle knot is the Hermite–Simpson midpoint."""
        return range(0, self.counts[d] - 1, 2 if self.hermite_simpson else 1)

    def _new_config(self, q_ref: np.ndarray) -> int:
        self.charts.append(cf.Chart(self.model, np.array(q_ref, dtype=float)))
        self.dq.append(self.prog.NewContinuousVariables(self.nv, f"dq{len(self.dq)}"))
        return len(self.dq) - 1

    def config(self, c: int, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Configuration c at displacement dq, and the chart's Jacobian d(q_ref ⊕ dq)/d dq."""
        return self.charts[c](dq)

    def all_knots(self) -> Iterator[Knot]:
        """Every knot, domain by domain."""
        for knots in self.knots:
            yield from knots

    # ------------------------------------------------------------------ reading a gait back
    def trajectory(
        self,
        x: np.ndarray,
        u_scale: float,
        weight: float,
        mass: float,
        mirror: Mirror | None,
        velocity: float,
    ) -> GaitTrajectory:
        """The gait held by a decision vector (e.g. a solver's answer): torques scaled by
        `u_scale`, wrenches by the robot's `weight`, impulses by its `mass`; with a `mirror`,
        the second step is the first one mirrored, a stride ahead."""
        prog = self.prog

        def val(var):
            return np.asarray(x)[prog.FindDecisionVariableIndices(np.atleast_1d(var).ravel())]

        T = val(self.T)
        domains = []
        t0 = 0.0
        for d, dom in enumerate(self.domains):
            n = self.counts[d]
            qs, vs, as_, us, ws = [], [], [], [], {s: [] for s in dom.stance}
            for knot in self.knots[d]:
                qs.append(self.charts[knot.config](val(self.dq[knot.config]))[0])
                vs.append(val(self.v[knot.velocity]))
                as_.append(val(knot.a))
                us.append(val(knot.u) * u_scale)
                for s in dom.stance:
                    ws[s].append(val(knot.w[s]) * weight)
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
                    val(self.alpha[d]).reshape(self.alpha[d].shape),
                )
            )
            t0 += float(T[d])
        impulses = {d: val(lam) * mass for d, lam in self.impulse.items()}
        if mirror is not None:
            step = velocity * float(np.sum(T))
            for d in range(len(self.domains)):
                domains.append(_mirrored(mirror, domains[d], CYCLE[d + 2], step, t0))
                if d in impulses:
                    impulses[d + 2] = _mirrored_impulse(mirror, impulses[d], CYCLE[d + 1].stance)
        return GaitTrajectory(velocity, domains, impulses)


def _mirrored(m: Mirror, dom: DomainTrajectory, target, step: float, dt: float):
    """Domain `target` of the second step: `dom` mirrored, `step` ahead and `dt` later."""
    q = np.array([m.configuration(qk) for qk in dom.q])
    q[:, 0] += step
    wrench = {side: m.wrench(dom.wrench[SWAP[side]]) for side in target.stance}
    return DomainTrajectory(
        target.name,
        target.stance,
        dom.duration,
        dom.t + dt,
        q,
        m.tangent(dom.v),
        m.tangent(dom.a),
        m.joints(dom.u),
        wrench,
        m.joints(dom.bezier.T).T,
    )


def _mirrored_impulse(m: Mirror, impulse: np.ndarray, stance: tuple[str, ...]) -> np.ndarray:
    """Stacked per-sole impulses of an impact, mirrored (the soles swap places)."""
    per_sole = dict(zip(stance, np.split(impulse, len(stance)), strict=True))
    return np.concatenate([m.wrench(per_sole[SWAP[s]]) for s in stance])
