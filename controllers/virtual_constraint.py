"""The virtual-constraint controller with domain scheduling (paper, section II-C)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from pydrake.common.containers import namedview
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from controllers.config import BalanceConfig, SchedulingConfig, ServoConfig
from exotools.gait.bezier import BezierEvaluator, interpolate_rows
from exotools.gait.library import GaitLibrary, GaitReference

#: The `phase` output: domain index, τ in [0, 1], single supports completed, swing side
#: (+1 left, −1 right, 0 none).
Phase = namedview("Phase", ["domain", "tau", "steps", "swing"])
#: The controller's discrete state: current domain and its start time, single supports done,
#: whether it walks yet (a start from rest stands until the command reaches the library), and
#: the velocity of the gait it walks.
Mode = namedview("Mode", ["domain", "start_time", "steps", "walking", "gait_velocity"])


@dataclass(frozen=True)
class _Gait:
    reference: GaitReference
    curves: tuple[BezierEvaluator, ...]


class GaitSelector:
    """The library's gait for a commanded velocity, clamped to its range.

    A pure function of the velocity, memoised at `resolution` m/s so that switching gaits online
    costs one interpolation per distinct speed.
    """

    def __init__(self, library: GaitLibrary, resolution: float = 1e-4):
        """Keep the library; gaits are built on first use."""
        self.library = library
        self.min_velocity = library.velocities[0]
        self.max_velocity = library.velocities[-1]
        self._resolution = resolution
        self._cache: dict[int, _Gait] = {}

    def clamp(self, velocity: float) -> float:
        """`velocity` moved into the library's range."""
        return min(max(float(velocity), self.min_velocity), self.max_velocity)

    def get(self, velocity: float) -> _Gait:
        """The (interpolated) gait at `velocity` and its Bezier evaluators."""
        key = round(self.clamp(velocity) / self._resolution)
        gait = self._cache.get(key)
        if gait is None:
            ref = self.library.at(key * self._resolution, clamp=True)
            gait = _Gait(ref, tuple(BezierEvaluator(d.bezier) for d in ref.domains))
            self._cache[key] = gait
        return gait


class VirtualConstraintController(LeafSystem):
    """The joint servo's targets q_d(τ) + δq, q̇_d(τ) on the gait's virtual constraints.

    q_d(τ) are the Bezier virtual constraints of the library's gait for the commanded
    velocity, with τ = (t − t_start)/T of the current domain. The domain switches when τ ≥ 1, or
    from single to double support when the swing sole touches down after
    `scheduling.early_touchdown_after_tau`. The gait follows the `commanded_velocity` input: a
    new domain starts on the gait for the velocity commanded at that instant.

    With `servo.servo = "plant"` the PD runs in the plant (Drake's PD-controlled actuators, fed
    by `desired_state`) and `torque` carries only the feedforward (zero unless
    `servo.feedforward`); with `"explicit"`, `torque` is u = u_ff − Kp (q − q_d − δq) −
    Kd (q̇ − q̇_d), saturated at the effort limits.

    Balance corrections (gains 0 give the paper's joint-space virtual constraints): the stance
    hips absorb the pelvis roll/pitch error (`balance.torso_gain`), and the swing ankle keeps the
    swing sole level despite it (`balance.swing_foot_gain`).

    `start = "rest"` stands in the last (double-support) domain's initial pose until the
    command reaches the library's slowest gait, then walks from there.

    Input ports: `joint_state` (q, q̇ of the joints, `joint_names` order), `contact` (left,
    right flags), `joint_offsets` (δq), `pelvis_orientation` (roll, pitch; read only with
    balance gains), `commanded_velocity` (m/s). Output ports: `torque` and `desired_state`
    (the plant's actuation order), `phase` (a `Phase`) and `reference_velocity` (the gait's
    pelvis velocity in the world frame at the current phase, zero while standing: what the
    regulators compare the measured velocity with).
    """

    def __init__(
        self,
        *,
        library: GaitLibrary,
        joint_names: Sequence[str],
        actuation_order: np.ndarray,
        effort_limit: np.ndarray,
        servo: ServoConfig,
        balance: BalanceConfig,
        scheduling: SchedulingConfig,
        control_period: float,
        initial_velocity: float,
        start: Literal["orbit", "rest"] = "orbit",
    ):
        """Declare ports and state; limits are per joint, in `joint_names` order."""
        super().__init__()
        if start not in ("orbit", "rest"):
            raise ValueError(f"start must be 'orbit' or 'rest', not {start!r}")
        names = list(joint_names)
        if names != list(library.joint_names):
            raise ValueError("joint_names must be the library's joints, in its order")
        n = len(names)
        self._n = n
        self._gaits = GaitSelector(library)
        domains = self._gaits.get(initial_velocity).reference.domains
        self._swing = [
            0.0 if len(d.stance) == 2 else (-1.0 if d.stance == ("left",) else 1.0) for d in domains
        ]
        self._servo = servo
        self._kp = servo.kp.for_joints(names)
        self._kd = servo.kd.for_joints(names)
        self._limit = np.asarray(effort_limit, float)
        self._order = np.asarray(actuation_order)
        self._early = scheduling.early_touchdown_after_tau
        self._balance = balance
        index = {name: i for i, name in enumerate(names)}
        self._legs = {
            side: {
                role: index[f"{side}_{role}"]
                for role in ("hip_frontal", "hip_sagittal", "ankle_frontal", "ankle_sagittal")
            }
            for side in ("left", "right")
        }
        if start == "rest" and len(domains[-1].stance) != 2:
            raise ValueError("a start from rest needs the gait to end in double support")

        self.joint_state_port = self.DeclareVectorInputPort("joint_state", 2 * n)
        self.contact_port = self.DeclareVectorInputPort("contact", 2)
        self.offsets_port = self.DeclareVectorInputPort("joint_offsets", n)
        self.pelvis_orientation_port = self.DeclareVectorInputPort("pelvis_orientation", 2)
        self.command_port = self.DeclareVectorInputPort("commanded_velocity", 1)

        values = np.zeros(len(Mode.get_fields()))
        initial = Mode(values)
        initial.domain = 0 if start == "orbit" else len(domains) - 1
        initial.walking = 1.0 if start == "orbit" else 0.0
        initial.gait_velocity = self._gaits.clamp(initial_velocity)
        self._mode = self.DeclareDiscreteState(values)
        self.DeclarePeriodicDiscreteUpdateEvent(control_period, 0.0, self._schedule)

        targets_depend_on = {
            self.time_ticket(),
            self.discrete_state_ticket(self._mode),
            self.offsets_port.ticket(),
        }
        if self._uses_balance:
            targets_depend_on.add(self.pelvis_orientation_port.ticket())
        torque_depends_on = {self.time_ticket(), self.discrete_state_ticket(self._mode)}
        if servo.servo == "explicit":
            torque_depends_on |= targets_depend_on | {self.joint_state_port.ticket()}
        self.torque_port = self.DeclareVectorOutputPort(
            "torque", n, self._calc_torque, prerequisites_of_calc=torque_depends_on
        )
        self.desired_state_port = self.DeclareVectorOutputPort(
            "desired_state",
            2 * n,
            self._calc_desired_state,
            prerequisites_of_calc=targets_depend_on,
        )
        on_phase = {self.time_ticket(), self.discrete_state_ticket(self._mode)}
        self.phase_port = self.DeclareVectorOutputPort(
            "phase", len(Phase.get_fields()), self._calc_phase, prerequisites_of_calc=on_phase
        )
        self.reference_velocity_port = self.DeclareVectorOutputPort(
            "reference_velocity", 3, self._calc_reference_velocity, prerequisites_of_calc=on_phase
        )

    @property
    def _uses_balance(self) -> bool:
        return bool(self._balance.torso_gain or self._balance.swing_foot_gain)

    # ------------------------------------------------------------------ mode
    def mode(self, context) -> Mode:
        """The discrete state (a copy) in this system's context."""
        return Mode(context.get_discrete_state(self._mode).get_value().copy())

    def _phase(self, context) -> tuple[Mode, _Gait, float]:
        """Mode, current gait and τ (unclipped; 0 while standing)."""
        m = self.mode(context)
        gait = self._gaits.get(m.gait_velocity)
        if not m.walking:
            return m, gait, 0.0
        duration = gait.reference.domains[int(m.domain)].duration
        return m, gait, (context.get_time() - m.start_time) / duration

    def _schedule(self, context, discrete_state) -> EventStatus:
        m, _, tau = self._phase(context)
        command = float(self.command_port.Eval(context)[0])
        new = Mode(discrete_state.get_mutable_vector(self._mode).get_mutable_value())
        if not m.walking:
            if command >= self._gaits.min_velocity - 1e-9:
                new.walking = 1.0
                new.start_time = context.get_time()
                new.gait_velocity = self._gaits.clamp(command)
            return EventStatus.Succeeded()
        d = int(m.domain)
        swing = self._swing[d]
        touched = False
        if swing != 0.0 and tau >= self._early:
            touched = self.contact_port.Eval(context)[0 if swing > 0 else 1] > 0.5
        if tau >= 1.0 or touched:
            new.domain = (d + 1) % len(self._swing)
            new.start_time = context.get_time()
            new.steps = m.steps + (1.0 if swing != 0.0 else 0.0)
            new.gait_velocity = self._gaits.clamp(command)
        return EventStatus.Succeeded()

    # ------------------------------------------------------------------ references
    def desired(self, context) -> tuple[np.ndarray, np.ndarray]:
        """q_d and q̇_d of the current gait at the current phase (q̇_d = 0 while standing)."""
        m, gait, tau = self._phase(context)
        d = int(m.domain)
        tau = min(max(tau, 0.0), 1.0)
        curve = gait.curves[d]
        if not m.walking:
            return curve.value(0.0), np.zeros(self._n)
        return curve.value(tau), curve.derivative(tau) / gait.reference.domains[d].duration

    def balance_offsets(self, context) -> np.ndarray:
        """Joint target corrections for the pelvis roll/pitch error (see the class docstring)."""
        m, gait, tau = self._phase(context)
        dom = gait.reference.domains[int(m.domain)]
        ref = interpolate_rows(dom.tau_knots, dom.pelvis_rp_knots, min(max(tau, 0.0), 1.0))
        error = self.pelvis_orientation_port.Eval(context) - ref  # measured minus reference
        gain_t, gain_s = self._balance.torso_gain, self._balance.swing_foot_gain
        out = np.zeros(self._n)
        for side, sign in (("left", 1.0), ("right", -1.0)):
            leg = self._legs[side]
            if side in dom.stance:  # rotate the pelvis back through the stance hip
                out[leg["hip_frontal"]] += sign * gain_t * error[0]
                out[leg["hip_sagittal"]] += gain_t * error[1]
            else:  # keep the swing sole level: undo the pelvis error at the ankle
                out[leg["ankle_frontal"]] -= sign * gain_s * error[0]
                out[leg["ankle_sagittal"]] -= gain_s * error[1]
        return out

    def feedforward(self, context) -> np.ndarray:
        """The gait's joint torques at the current phase (linear between knots)."""
        m, gait, tau = self._phase(context)
        dom = gait.reference.domains[int(m.domain)]
        return interpolate_rows(dom.tau_knots, dom.torque_knots, min(max(tau, 0.0), 1.0))

    def reference_velocity(self, context) -> np.ndarray:
        """The gait's pelvis velocity (world frame) at the current phase; zero while standing."""
        m, gait, tau = self._phase(context)
        if not m.walking:
            return np.zeros(3)
        dom = gait.reference.domains[int(m.domain)]
        return interpolate_rows(dom.tau_knots, dom.pelvis_velocity_knots, min(max(tau, 0.0), 1.0))

    def targets(self, context) -> tuple[np.ndarray, np.ndarray]:
        """The servo's targets q_d + δq (+ balance) and q̇_d, in joint order."""
        q_d, qd_d = self.desired(context)
        offsets = self.offsets_port.Eval(context)
        if self._uses_balance:
            offsets = offsets + self.balance_offsets(context)
        return q_d + offsets, qd_d

    # ------------------------------------------------------------------ outputs
    def _calc_desired_state(self, context, output: BasicVector) -> None:
        q_t, qd_t = self.targets(context)
        output.SetFromVector(np.concatenate([q_t[self._order], qd_t[self._order]]))

    def _calc_torque(self, context, output: BasicVector) -> None:
        u = self.feedforward(context) if self._servo.feedforward else np.zeros(self._n)
        if self._servo.servo == "explicit":  # else the plant's PD does the rest
            q_t, qd_t = self.targets(context)
            x = self.joint_state_port.Eval(context)
            u += -self._kp * (x[: self._n] - q_t) - self._kd * (x[self._n :] - qd_t)
            u = np.clip(u, -self._limit, self._limit)
        output.SetFromVector(u[self._order])

    def _calc_reference_velocity(self, context, output: BasicVector) -> None:
        output.SetFromVector(self.reference_velocity(context))

    def _calc_phase(self, context, output: BasicVector) -> None:
        m, _, tau = self._phase(context)
        phase = Phase(output.get_mutable_value())
        phase.domain = m.domain
        phase.tau = min(max(tau, 0.0), 1.0)
        phase.steps = m.steps
        phase.swing = self._swing[int(m.domain)] if m.walking else 0.0
