"""The gait for any velocity within a library's range: the stored one, or between two, the
nearest stored gait re-timed to walk at v. The controller holds one `Retimer`; the library file
holds stored gaits only.

Re-timing runs the same path faster or slower: every time and duration is multiplied by one
factor c = (stride / v) / period. Positions are functions of the phase, so every position
holds as stored (clearance, the soles' gap, stance placements, periodicity, the curves);
rates scale by 1/c and accelerations by 1/c², which keeps the stance soles still and
unaccelerated, the trapezoidal collocation, the impact map (linear in the velocity jump) and the
curves' Hermite gap (h·v is unchanged). Only the torques and wrenches are solved again, from
the dynamics of the re-timed motion: unique in single support; in double support the nearest
to the stored ones, shared as the stored gait shares the normal load, so a sole the stored gait
leaves unloaded (the lifting sole at lift-off) stays unloaded.

A blend of two neighbours would break what each holds: the knots' rates at lift-off and the
closed chain of double support.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from exotools.gait.check import LibraryChecker
from exotools.gait.gait_types import Domain, Gait, GaitReference
from exotools.gait.library import GaitLibrary
from exotools.gait.library_file import GaitLibraryError

LOCAL = pin.ReferenceFrame.LOCAL


class Retimer:
    """A library's gaits at any velocity of its range, re-timed against its embedded model (the
    checker's, built on first use)."""

    def __init__(self, library: GaitLibrary):
        """Keep the library."""
        self.library = library
        self._checker: LibraryChecker | None = None

    @property
    def checker(self) -> LibraryChecker:
        """The library's embedded model, its column order and its sole frames."""
        if self._checker is None:
            self._checker = LibraryChecker(self.library)
        return self._checker

    def at(self, velocity: float, clamp: bool = False) -> GaitReference:
        """What the controller walks at `velocity`: `gait_at(velocity)`'s reference."""
        return self.gait_at(velocity, clamp).reference()

    def gait_at(self, velocity: float, clamp: bool = False) -> Gait:
        """The gait for `velocity`: the stored one there, or between two, the nearest stored
        gait re-timed to walk at `velocity` (`retime`). It passes the same checks as a stored
        gait. Outside the library's range this is an error, unless `clamp` is set: then the
        range's nearest end is used, with a VelocityClampedWarning."""
        velocity = self.library.within_range(velocity, clamp)
        nearest = self.library.nearest(velocity)
        if abs(nearest.velocity - velocity) <= 1e-9:
            return nearest
        return self.retime(nearest, velocity)

    def retime(self, gait: Gait, velocity: float) -> Gait:
        """`gait` re-timed to walk at `velocity` (stride / period = velocity)."""
        if not np.isfinite(velocity) or velocity <= 0.0:
            raise GaitLibraryError(f"cannot re-time a gait to {velocity!r} m/s")
        first, last = gait.domains[0].knots["q"][0], gait.domains[-1].knots["q"][-1]
        stride = float(last[0] - first[0])
        if stride <= 0.0:
            raise GaitLibraryError(
                f"the gait at {gait.velocity:g} m/s does not step forward (stride {stride:.3g} m)"
            )
        factor = (stride / velocity) / gait.period
        domains = [self._domain(dom, factor) for dom in gait.domains]
        solver = {
            "name": "retimed",
            "status": f"the {gait.velocity:g} m/s gait, durations x {factor:.6g}",
        }
        return Gait(float(velocity), gait.period * factor, gait.step_length, solver, domains)

    def _domain(self, dom: Domain, c: float) -> Domain:
        k = dom.knots
        q = np.asarray(k["q"], dtype=float)
        v = np.asarray(k["v"], dtype=float) / c
        a = np.asarray(k["a"], dtype=float) / c**2
        us, wrenches = [], {s: [] for s in dom.stance}
        for i in range(len(q)):
            u, w = self._loads(dom.stance, q[i], v[i], a[i], k["wrench"], i)
            us.append(u)
            for s in dom.stance:
                wrenches[s].append(w[s])
        knots = {
            "t": np.asarray(k["t"], dtype=float) * c,
            "q": q,
            "v": v,
            "a": a,
            "u": np.array(us),
            "wrench": {s: np.array(w) for s, w in wrenches.items()},
        }
        return Domain(dom.name, dom.stance, dom.duration * c, np.asarray(dom.bezier), knots)

    def _loads(self, stance, q, v, a, stored: dict, i: int):
        """Joint torques and stance wrenches that make the dynamics hold at one knot."""
        checker = self.checker
        m, d = checker.model, checker.data
        qp = checker.q_pin(q)
        tau = pin.rnea(m, d, qp, checker.v_pin(v), checker.v_pin(a))
        pin.computeJointJacobians(m, d, qp)
        pin.updateFramePlacements(m, d)
        J = np.vstack([pin.getFrameJacobian(m, d, checker.frames[s], LOCAL) for s in stance])
        base = J[:, :6].T  # the wrenches' share of the floating base's rows
        w0 = np.concatenate([np.asarray(stored[s][i], dtype=float) for s in stance])
        loads = np.array([max(float(stored[s][i][2]), 0.0) for s in stance]) + 1e-9
        share = np.repeat(loads / loads.sum(), 6)
        w = w0 + share * (base.T @ np.linalg.solve((base * share) @ base.T, tau[:6] - base @ w0))
        u = (tau - J.T @ w)[checker.vi]
        return u, {s: w[6 * j : 6 * j + 6] for j, s in enumerate(stance)}
