"""The virtual-constraint PD controller with domain scheduling (paper, section II-C)."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from exotools.gait_library import GaitReference
from gait_opt.bezier import BezierEvaluator, interpolate_rows

DOMAIN, START, STEPS = 0, 1, 2


class VirtualConstraintController(LeafSystem):
    """The joint servo's targets q_d(τ) + δq, q̇_d(τ) on the virtual constraints.

    With `plant_servo` the PD runs in the plant (Drake's PD-controlled actuators, fed by the
    `desired_state` port) and `torque` carries only the feedforward u_ff (zero without
    `feedforward`); otherwise `torque` is the explicit
    u = u_ff(τ) − Kp (q − q_d(τ) − δq) − Kd (q̇ − q̇_d(τ)), saturated at the torque limits.
    u_ff is the gait's optimized torque, interpolated in τ (the paper's controller is the PD
    alone).

    Balance corrections (gains 0 give the paper's pure joint-space virtual constraints): the
    stance hips' frontal and sagittal targets absorb the pelvis roll/pitch error
    (`torso_gain`), and the swing ankle's targets keep the swing sole level despite it
    (`swing_foot_gain`), so the landing sole meets the ground flat.

    q_d(τ) are the Bezier virtual constraints of the gait for the commanded velocity, with
    τ = (t − t_start)/T of the current domain. The domain switches when τ ≥ 1, or from single
    support to double support as soon as the swing sole touches down after
    `early_touchdown_after_tau`. The domain index, its start time and a step counter are the
    system's discrete state.

    Input ports: `joint_state` (q, q̇ of the 12 joints, file order), `contact` (left, right
    flags), `joint_offsets` (δq, 12). Output ports: `torque` (the plant's actuation order),
    `desired_state` (q and q̇ targets, the plant's actuation order) and `phase` (domain index,
    τ, steps, swing side: +1 left, −1 right, 0 none).
    """

    def __init__(
        self,
        gait: GaitReference,
        kp: np.ndarray,
        kd: np.ndarray,
        effort_limit: np.ndarray,
        actuation_order: np.ndarray,
        period: float,
        early_touchdown_after_tau: float,
        feedforward: bool = False,
        joint_names: list[str] | None = None,
        torso_gain: float = 0.0,
        swing_foot_gain: float = 0.0,
        plant_servo: bool = False,
    ):
        """Declare ports and state; gains and limits are per joint, in file order."""
        super().__init__()
        self._domains = gait.domains
        self._bezier = [BezierEvaluator(d.bezier) for d in gait.domains]
        self._swing = [
            0.0 if len(d.stance) == 2 else (-1.0 if d.stance == ("left",) else 1.0)
            for d in gait.domains
        ]
        self._kp, self._kd = np.asarray(kp, float), np.asarray(kd, float)
        self._limit = np.asarray(effort_limit, float)
        self._order = np.asarray(actuation_order)
        self._early = float(early_touchdown_after_tau)
        self._feedforward = bool(feedforward)
        self._torso_gain, self._swing_gain = float(torso_gain), float(swing_foot_gain)
        self._plant_servo = bool(plant_servo)
        names = joint_names or []
        index = {n: i for i, n in enumerate(names)}
        self._legs = {
            side: {
                role: index.get(f"{side}_{role}")
                for role in ("hip_frontal", "hip_sagittal", "ankle_frontal", "ankle_sagittal")
            }
            for side in ("left", "right")
        }
        n = len(kp)
        self._n = n
        self.joint_state_port = self.DeclareVectorInputPort("joint_state", 2 * n)
        self.contact_port = self.DeclareVectorInputPort("contact", 2)
        self.offsets_port = self.DeclareVectorInputPort("joint_offsets", n)
        self.pelvis_orientation_port = self.DeclareVectorInputPort("pelvis_orientation", 2)
        self._state = self.DeclareDiscreteState(3)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._schedule)
        self.torque_port = self.DeclareVectorOutputPort("torque", n, self._calc_torque)
        self.desired_state_port = self.DeclareVectorOutputPort(
            "desired_state", 2 * n, self._calc_desired_state
        )
        self.phase_port = self.DeclareVectorOutputPort(
            "phase",
            4,
            self._calc_phase,
            prerequisites_of_calc={self.time_ticket(), self.discrete_state_ticket(self._state)},
        )

    def _tau(self, context) -> tuple[int, float]:
        s = context.get_discrete_state(self._state).get_value()
        d = int(s[DOMAIN])
        return d, (context.get_time() - s[START]) / self._domains[d].duration

    def _schedule(self, context, discrete_state) -> EventStatus:
        d, tau = self._tau(context)
        swing = self._swing[d]
        touched = False
        if swing != 0.0 and tau >= self._early:
            contact = self.contact_port.Eval(context)
            touched = contact[0 if swing > 0 else 1] > 0.5
        if tau >= 1.0 or touched:
            s = discrete_state.get_mutable_vector(self._state).get_mutable_value()
            s[DOMAIN] = (d + 1) % len(self._domains)
            s[START] = context.get_time()
            s[STEPS] += 1.0 if swing != 0.0 else 0.0
        return EventStatus.Succeeded()

    def desired(self, domain: int, tau: float) -> tuple[np.ndarray, np.ndarray]:
        """q_d and q̇_d of the gait at phase τ of `domain` (τ clipped to [0, 1])."""
        tau = min(max(tau, 0.0), 1.0)
        curve = self._bezier[domain]
        return curve.value(tau), curve.derivative(tau) / self._domains[domain].duration

    def balance_offsets(self, domain: int, tau: float, roll_pitch: np.ndarray) -> np.ndarray:
        """Joint target corrections for a pelvis roll/pitch error (see the class docstring)."""
        dom = self._domains[domain]
        tau = min(max(tau, 0.0), 1.0)
        ref = interpolate_rows(dom.tau_knots, dom.pelvis_rp_knots, tau)
        error = np.asarray(roll_pitch) - ref  # measured minus reference
        out = np.zeros(self._n)
        for side, sign in (("left", 1.0), ("right", -1.0)):
            leg = self._legs[side]
            if side in dom.stance:  # rotate the pelvis back through the stance hip
                out[leg["hip_frontal"]] += sign * self._torso_gain * error[0]
                out[leg["hip_sagittal"]] += self._torso_gain * error[1]
            else:  # keep the swing sole level: undo the pelvis error at the ankle
                out[leg["ankle_frontal"]] -= sign * self._swing_gain * error[0]
                out[leg["ankle_sagittal"]] -= self._swing_gain * error[1]
        return out

    def feedforward(self, domain: int, tau: float) -> np.ndarray:
        """The gait's joint torques at phase τ (linear between knots)."""
        dom = self._domains[domain]
        tau = min(max(tau, 0.0), 1.0)
        return interpolate_rows(dom.tau_knots, dom.torque_knots, tau)

    def _targets(self, context) -> tuple[int, float, np.ndarray, np.ndarray]:
        """Domain, phase, and the servo targets q_d + δq (+ balance), q̇_d (file order)."""
        d, tau = self._tau(context)
        q_d, qd_d = self.desired(d, tau)
        offsets = self.offsets_port.Eval(context)
        if self._torso_gain or self._swing_gain:
            offsets = offsets + self.balance_offsets(
                d, tau, self.pelvis_orientation_port.Eval(context)
            )
        return d, tau, q_d + offsets, qd_d

    def _calc_desired_state(self, context, output: BasicVector) -> None:
        _, _, q_t, qd_t = self._targets(context)
        output.SetFromVector(np.concatenate([q_t[self._order], qd_t[self._order]]))

    def _calc_torque(self, context, output: BasicVector) -> None:
        d, tau = self._tau(context)
        u = self.feedforward(d, tau) if self._feedforward else np.zeros(self._n)
        if not self._plant_servo:  # else the plant's PD does the rest
            _, _, q_t, qd_t = self._targets(context)
            x = self.joint_state_port.Eval(context)
            u += -self._kp * (x[: self._n] - q_t) - self._kd * (x[self._n :] - qd_t)
            u = np.clip(u, -self._limit, self._limit)
        output.SetFromVector(u[self._order])

    def _calc_phase(self, context, output: BasicVector) -> None:
        d, tau = self._tau(context)
        steps = context.get_discrete_state(self._state).get_value()[STEPS]
        output.SetFromVector([d, min(tau, 1.0), steps, self._swing[d]])
