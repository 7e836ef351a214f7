"""The heuristic foot-placement regulator (paper, eq. for δq_x, δq_y; docs/simulation.md).

Once per step, at the lift-off that starts a single support, it measures the forward velocity
averaged over the step that just ended and the lateral velocity averaged over the last two steps
(one stride: the side-to-side sway cancels, so a straight gait reads zero), and computes

    δq_x[k] = Kpx (v_x^d − v_x[k]) + Kdx (v_x[k] − v_x[k−1])     (swing hip sagittal)
    δq_y[k] = Kpy (v_y^d − v_y[k]) + Kdy (v_y[k] − v_y[k−1])     (swing sole sideways)

During each single support the swing hip's offsets move from the values they held to the new
ones along a smooth step, and in double support they are held, so the desired trajectories
never jump. The stance hip either keeps its offset (`stance_offset = "hold"`) or returns to its
nominal trajectory over that single support (`"release"`). The forward part switches on at
`forward_on_at_s`.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

# discrete state layout; offsets are ordered (left sagittal, right sagittal, left lateral,
# right lateral)
HELD, START, TARGET = slice(0, 4), slice(4, 8), slice(8, 12)
VX, VX_PREV, VY, VY_PREV = 12, 13, 14, 15
SUM_VX, N_VX, SUM_VY, N_VY = 16, 17, 18, 19
LAST_DOMAIN, STEP, SWING, LAST_TAU, PSI_X, PSI_Y = 20, 21, 22, 23, 24, 25
PREV_SUM_VY, PREV_N_VY = 26, 27
STATE_SIZE = 28


def smoothstep(s: float) -> float:
    """0 → 1 with zero slope at both ends."""
    s = min(max(s, 0.0), 1.0)
    return s * s * (3.0 - 2.0 * s)


class FootPlacementRegulator(LeafSystem):
    """Offsets δq on the swing hip's sagittal and frontal joints from step-averaged velocities.

    Input ports: `phase` (from the controller), `velocity` (pelvis velocity in the world frame;
    ground truth or the estimator, behind the same port), `torso` (roll, pitch). Output ports:
    `joint_offsets` (12, file joint order) and `regulator` (dq_x, dq_y, v_x[k], v_y[k], Ψ_x, Ψ_y,
    step, |Ŵ_x|, |Ŵ_y|).
    """

    def __init__(
        self,
        joint_names: list[str],
        target_velocity: tuple[float, float],
        gains: dict,
        period: float,
        extra_state: np.ndarray | None = None,
    ):
        """Declare ports and the discrete state (plus the `extra_state` of subclasses)."""
        super().__init__()
        self._vd = np.asarray(target_velocity, dtype=float)
        g = gains
        self._kp = np.array([g["kp_x"], g["kp_y"]], dtype=float)
        self._kd = np.array([g["kd_x"], g["kd_y"]], dtype=float)
        self._max = float(g["max_offset"])
        self._on = np.array([g["forward_on_at_s"], g["lateral_on_at_s"]], dtype=float)
        if g["stance_offset"] not in ("hold", "release"):
            raise ValueError("foot_placement.stance_offset must be 'hold' or 'release'")
        self._hold = g["stance_offset"] == "hold"
        self._sag = [joint_names.index(f"{s}_hip_sagittal") for s in ("left", "right")]
        self._front = [joint_names.index(f"{s}_hip_frontal") for s in ("left", "right")]
        self._nj = len(joint_names)
        self.phase_port = self.DeclareVectorInputPort("phase", 4)
        self.velocity_port = self.DeclareVectorInputPort("velocity", 3)
        self.torso_port = self.DeclareVectorInputPort("torso", 2)
        extra = np.zeros(0) if extra_state is None else np.asarray(extra_state, dtype=float)
        initial = np.concatenate([np.zeros(STATE_SIZE), extra])
        initial[LAST_DOMAIN] = -1.0
        self._state = self.DeclareDiscreteState(initial)
        self._extra = slice(STATE_SIZE, STATE_SIZE + len(extra))
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        only_state_and_phase = {self.discrete_state_ticket(self._state), self.phase_port.ticket()}
        self.offsets_port = self.DeclareVectorOutputPort(
            "joint_offsets",
            self._nj,
            self._calc_offsets,
            prerequisites_of_calc=only_state_and_phase,
        )
        self.regulator_port = self.DeclareVectorOutputPort(
            "regulator",
            9,
            self._calc_info,
            prerequisites_of_calc={self.discrete_state_ticket(self._state)},
        )

    # -------------------------------------------------------------- hooks for the adaptive one
    def correction(self, s: np.ndarray, error: np.ndarray, context) -> np.ndarray:
        """Extra offset (Ψ_x, Ψ_y) added at each step; the heuristic regulator adds none."""
        return np.zeros(2)

    def weight_norms(self, s: np.ndarray) -> np.ndarray:
        """Norms of any learned weights (none here)."""
        return np.zeros(2)

    def state_vector(self, context) -> np.ndarray:
        """The regulator's whole discrete state in a (root or own) context."""
        return self.GetMyContextFromRoot(context).get_discrete_state(self._state).get_value().copy()

    # -------------------------------------------------------------- per-step logic
    def _update(self, context, discrete_state) -> EventStatus:
        s = context.get_discrete_state(self._state).get_value().copy()
        domain, tau, _, swing = self.phase_port.Eval(context)
        v = self.velocity_port.Eval(context)
        s[SUM_VX] += v[0]
        s[N_VX] += 1.0
        s[SUM_VY] += v[1]
        s[N_VY] += 1.0
        if domain != s[LAST_DOMAIN]:
            if s[SWING] != 0.0:  # a single support just ended: hold where the blends got to
                s[HELD] = s[START] + (s[TARGET] - s[START]) * smoothstep(s[LAST_TAU])
                s[SWING] = 0.0
            if swing != 0.0 and s[LAST_DOMAIN] >= 0:  # lift-off: a new step starts
                self._new_step(s, swing, context)
            s[LAST_DOMAIN] = domain
        s[LAST_TAU] = tau
        discrete_state.get_mutable_vector(self._state).SetFromVector(s)
        return EventStatus.Succeeded()

    def _new_step(self, s: np.ndarray, swing: float, context) -> None:
        t = context.get_time()
        s[VX_PREV], s[VY_PREV] = s[VX], s[VY]
        s[VX] = s[SUM_VX] / max(s[N_VX], 1.0)
        s[VY] = (s[SUM_VY] + s[PREV_SUM_VY]) / max(s[N_VY] + s[PREV_N_VY], 1.0)
        s[PREV_SUM_VY], s[PREV_N_VY] = s[SUM_VY], s[N_VY]
        s[SUM_VX] = s[N_VX] = s[SUM_VY] = s[N_VY] = 0.0
        s[STEP] += 1.0
        v = np.array([s[VX], s[VY]])
        v_prev = np.array([s[VX_PREV], s[VY_PREV]])
        error = self._vd - v
        derivative = (v - v_prev) if s[STEP] >= 2 else np.zeros(2)
        delta = self._kp * error + self._kd * derivative
        psi = self.correction(s, error, context)
        active = t >= self._on
        delta = np.where(active, np.clip(delta + psi, -self._max, self._max), 0.0)
        s[PSI_X], s[PSI_Y] = np.where(active, psi, 0.0)
        side = 0 if swing > 0 else 1
        # the stance hip keeps its offset ("hold") or returns to its nominal trajectory
        target = s[HELD].copy() if self._hold else np.zeros(4)
        target[[side, 2 + side]] = delta
        s[START] = s[HELD]
        s[TARGET] = target
        s[SWING] = swing

    # -------------------------------------------------------------- outputs
    def offsets(self, s: np.ndarray, tau: float) -> np.ndarray:
        """Joint offsets (file order) for state `s` at phase τ."""
        current = s[HELD]
        if s[SWING] != 0.0:
            current = s[START] + (s[TARGET] - s[START]) * smoothstep(tau)
        out = np.zeros(self._nj)
        out[self._sag] = current[:2]
        out[self._front] = current[2:] * np.array([1.0, -1.0])  # abduct left / adduct right = left
        return out

    def _calc_offsets(self, context, output: BasicVector) -> None:
        s = context.get_discrete_state(self._state).get_value()
        output.SetFromVector(self.offsets(s, float(self.phase_port.Eval(context)[1])))

    def _calc_info(self, context, output: BasicVector) -> None:
        s = context.get_discrete_state(self._state).get_value()
        swing = 0 if s[SWING] >= 0 else 1
        targets = s[TARGET][[swing, 2 + swing]]
        norms = self.weight_norms(s)
        output.SetFromVector([*targets, s[VX], s[VY], s[PSI_X], s[PSI_Y], s[STEP], *norms])
