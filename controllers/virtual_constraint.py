"""The virtual-constraint controller with domain scheduling (paper, section II-C)."""

from __future__ import annotations

import warnings
from bisect import bisect_right
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from pydrake.common.containers import namedview
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from controllers.config import BalanceConfig, SchedulingConfig, ServoConfig
from controllers.domain_schedule import (
    DOMAIN,
    END_TAU,
    GAIT_VELOCITY,
    START,
    STEPS,
    WALKING,
    Mode,
    next_mode,
)
from controllers.offset_plan import plan_applies, plan_offsets
from exotools.constants import SIDES
from exotools.gait.bezier import BezierEvaluator, derivative_coefficients
from exotools.gait.gait_types import GaitReference
from exotools.gait.library import GaitLibrary, VelocityClampedWarning
from exotools.gait.retiming import Retimer

#: The `phase` output: domain index, τ in [0, 1], single supports completed, swing side
#: (+1 left, −1 right, 0 none), and the τ at which the previous domain ended (1 on the clock,
#: less at an early touchdown).
Phase = namedview("Phase", ["domain", "tau", "steps", "swing", "end_tau"])


_ZERO3 = np.zeros(3)


@dataclass(frozen=True)
class _Domain:
    """One domain of a gait, laid out for a per-tick evaluation of every output."""

    duration: float
    basis: BezierEvaluator  # its rows: q_d, then dq_d/dt (dq_d/dτ / duration, degree-elevated)
    tau_knots: list[float]
    joint_rate_knots: np.ndarray
    pelvis_velocity_knots: np.ndarray
    pelvis_rp_knots: np.ndarray
    torque_knots: np.ndarray
    stance: tuple[str, ...]

    @classmethod
    def of(cls, domain) -> _Domain:
        """From one domain of a `GaitReference`."""
        coeffs = np.asarray(domain.bezier, dtype=float)
        rate = derivative_coefficients(coeffs) / domain.duration
        # degree elevation (exact) puts the derivative on the same Bernstein basis
        m = coeffs.shape[1] - 1
        elevated = np.zeros_like(coeffs)
        for k in range(m + 1):
            if k < m:
                elevated[:, k] += (m - k) / m * rate[:, k]
            if k > 0:
                elevated[:, k] += k / m * rate[:, k - 1]
        return cls(
            duration=domain.duration,
            basis=BezierEvaluator(np.vstack([coeffs, elevated])),
            tau_knots=[float(t) for t in domain.tau_knots],
            joint_rate_knots=np.asarray(domain.joint_rate_knots, dtype=float),
            pelvis_velocity_knots=np.asarray(domain.pelvis_velocity_knots, dtype=float),
            pelvis_rp_knots=np.asarray(domain.pelvis_rp_knots, dtype=float),
            torque_knots=np.asarray(domain.torque_knots, dtype=float),
            stance=tuple(domain.stance),
        )

    def interpolate(self, rows: np.ndarray, tau: float) -> np.ndarray:
        """Piecewise-linear interpolation of a knot table at τ ∈ [0, 1]."""
        knots = self.tau_knots
        i = min(max(bisect_right(knots, tau) - 1, 0), len(knots) - 2)
        s = (tau - knots[i]) / (knots[i + 1] - knots[i])
        return (1.0 - s) * rows[i] + s * rows[i + 1]


@dataclass(frozen=True)
class _Gait:
    reference: GaitReference
    domains: tuple[_Domain, ...]


class GaitSelector:
    """The library's gait for a commanded velocity, clamped to its range (with a warning).

    A pure function of the velocity, memoised at `resolution` m/s so that switching gaits online
    costs one re-timing per distinct speed.
    """

    def __init__(self, library: GaitLibrary, resolution: float = 1e-4):
        """Keep the library; gaits are built on first use."""
        self.library = library
        self._retimer = Retimer(library)
        self.min_velocity = library.velocities[0]
        self.max_velocity = library.velocities[-1]
        self._resolution = resolution
        self._cache: dict[int, _Gait] = {}

    def clamp(self, velocity: float, warn: bool = False) -> float:
        """`velocity` moved into the library's range; with `warn`, a VelocityClampedWarning
        when it had to move (one message, so Python shows it once per run and place)."""
        clamped = min(max(float(velocity), self.min_velocity), self.max_velocity)
        if warn and clamped != velocity:
            warnings.warn(
                f"a commanded velocity left the library's range ({self.min_velocity:g} to "
                f"{self.max_velocity:g} m/s): the controller walks the range's nearest end",
                VelocityClampedWarning,
                stacklevel=2,
            )
        return clamped

    def get(self, velocity: float) -> _Gait:
        """The gait at `velocity` (clamped to the range; re-timed between the stored gaits)
        and its Bezier evaluators."""
        key = round(self.clamp(velocity) / self._resolution)
        gait = self._cache.get(key)
        if gait is None:
            ref = self._retimer.at(key * self._resolution, clamp=True)
            gait = _Gait(ref, tuple(_Domain.of(d) for d in ref.domains))
            self._cache[key] = gait
        return gait


class VirtualConstraintController(LeafSystem):
    """The joint servo's targets q_d(τ) + δq, q̇_d(τ) on the gait's virtual constraints.

    q_d(τ) are the Bezier virtual constraints of the library's gait for the commanded
    velocity, with τ = (t − t_start)/T of the current domain; q̇_d(τ) is their rate
    (`servo.rates = "curve"`) or the gait's optimized joint rates at its knots, linear between
    them (`"knots"`). The domain switches when τ ≥ 1, or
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

    With `scheduling.carry_over_tau` > 0 (an addition; 0 is the paper's), the jump in the
    reference where the domain or the gait changes is carried into the new domain and faded
    out by that phase (controllers.config.SchedulingConfig).

    `start = "rest"` stands in the last (double-support) domain's initial pose until the
    command reaches the library's slowest gait, then walks from there.

    The controller is sampled-data, as on the device: at each tick it schedules the domain and
    computes every output for the next tick's time from the inputs it reads then; the outputs
    are discrete state behind state output ports, held between ticks.

    Input ports: `joint_state` (q, q̇ of the joints, `joint_names` order), `contact` (left,
    right flags), `offset_plan` (δq over the domain, see `offset_plan`: a regulator's, or a
    `constant_plan`), `pelvis_orientation` (roll, pitch; read only with balance gains),
    `commanded_velocity` (m/s). A plan applies while the controller is in the domain it names;
    until the next one arrives, the controller holds the δq it last applied. Output ports:
    `torque` and `desired_state` (the plant's actuation order), `phase` (a `Phase`),
    `joint_offsets` (the δq applied, `joint_names` order) and `reference_velocity` (the gait's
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
        self._rates_from_knots = servo.rates == "knots"
        self._kp = servo.kp.for_joints(names)
        self._kd = servo.kd.for_joints(names)
        self._limit = np.asarray(effort_limit, float)
        self._order = np.asarray(actuation_order)
        self._early = scheduling.early_touchdown_after_tau
        self._carry_tau = scheduling.carry_over_tau
        self._balance = balance
        index = {name: i for i, name in enumerate(names)}
        self._legs = {
            side: {
                role: index[f"{side}_{role}"]
                for role in ("hip_frontal", "hip_sagittal", "ankle_frontal", "ankle_sagittal")
            }
            for side in SIDES
        }
        if start == "rest" and len(domains[-1].stance) != 2:
            raise ValueError("a start from rest needs the gait to end in double support")

        self.joint_state_port = self.DeclareVectorInputPort("joint_state", 2 * n)
        self.contact_port = self.DeclareVectorInputPort("contact", 2)
        self.offset_plan_port = self.DeclareVectorInputPort("offset_plan", 2 + 2 * n)
        self.pelvis_orientation_port = self.DeclareVectorInputPort("pelvis_orientation", 2)
        self.command_port = self.DeclareVectorInputPort("commanded_velocity", 1)

        values = np.zeros(len(Mode.get_fields()))
        initial = Mode(values)
        initial.domain = 0 if start == "orbit" else len(domains) - 1
        initial.walking = 1.0 if start == "orbit" else 0.0
        initial.gait_velocity = self._gaits.clamp(initial_velocity)
        initial.end_tau = 1.0
        self._mode = self.DeclareDiscreteState(values)
        self._applied = self.DeclareDiscreteState(n)
        self._carry = self.DeclareDiscreteState(n)
        # What the outputs hold: computed once per tick for the next tick's time, as a
        # sampled-data controller does, so reading them (the plant reads the desired state
        # every step) runs no Python.
        outputs = self.outputs(initial, 0.0, np.zeros(n), np.zeros(2))
        self._desired_state = self.DeclareDiscreteState(outputs["desired_state"])
        self._phase_out = self.DeclareDiscreteState(outputs["phase"])
        self._reference = self.DeclareDiscreteState(outputs["reference_velocity"])
        self._feedforward = self.DeclareDiscreteState(outputs["feedforward"])
        self._period = control_period
        self.DeclarePeriodicDiscreteUpdateEvent(control_period, 0.0, self._schedule)

        self.desired_state_port = self.DeclareStateOutputPort("desired_state", self._desired_state)
        self.phase_port = self.DeclareStateOutputPort("phase", self._phase_out)
        self.joint_offsets_port = self.DeclareStateOutputPort("joint_offsets", self._applied)
        self.reference_velocity_port = self.DeclareStateOutputPort(
            "reference_velocity", self._reference
        )
        if servo.servo == "explicit":
            self.torque_port = self.DeclareVectorOutputPort(
                "torque",
                n,
                self._calc_explicit_torque,
                prerequisites_of_calc={
                    self.discrete_state_ticket(self._desired_state),
                    self.discrete_state_ticket(self._feedforward),
                    self.joint_state_port.ticket(),
                },
            )
        else:  # the plant's PD does the rest: the torque is the feedforward alone
            self.torque_port = self.DeclareStateOutputPort("torque", self._feedforward)

    @property
    def _uses_balance(self) -> bool:
        return bool(self._balance.torso_gain or self._balance.swing_foot_gain)

    # ------------------------------------------------------------------ mode
    def mode(self, context) -> Mode:
        """The discrete state (a copy) in this system's context."""
        return Mode(context.get_discrete_state(self._mode).get_value().copy())

    def _tau(self, mode, time: float) -> float:
        """τ of `mode` (any sequence in Mode's field order) at `time`; unclipped, 0 standing."""
        if not mode[WALKING]:
            return 0.0
        gait = self._gaits.get(mode[GAIT_VELOCITY])
        return (time - mode[START]) / gait.domains[int(mode[DOMAIN])].duration

    def _fade(self, tau: float) -> tuple[float, float]:
        """The carried jump's weight at `tau` and its τ-derivative: 1 − 3s² + 2s³, s = τ / τ_c."""
        if self._carry_tau <= 0.0:
            return 0.0, 0.0
        s = min(max(tau / self._carry_tau, 0.0), 1.0)
        return 1.0 - 3.0 * s * s + 2.0 * s**3, 6.0 * s * (s - 1.0) / self._carry_tau

    def _reference_at(self, mode, time: float, carry) -> np.ndarray:
        """The joint reference's positions (no δq, no balance) of `mode` at `time`, with the
        jump it carries."""
        dom = self._gaits.get(mode[GAIT_VELOCITY]).domains[int(mode[DOMAIN])]
        tau = self._tau(mode, time)
        return self._desired_at(mode, dom, tau)[0] + self._fade(tau)[0] * np.asarray(carry)

    def _schedule(self, context, discrete_state) -> EventStatus:
        now = context.get_time()
        old = context.get_discrete_state(self._mode).get_value()
        new = discrete_state.get_mutable_vector(self._mode).get_mutable_value()
        command = float(self.command_port.Eval(context)[0])
        tau, touched = 0.0, False
        if old[WALKING]:
            tau = self._tau(old, now)
            swing = self._swing[int(old[DOMAIN])]
            if swing != 0.0 and tau >= self._early:
                touched = self.contact_port.Eval(context)[0 if swing > 0 else 1] > 0.5
        next_mode(
            old,
            now,
            command,
            tau,
            touched,
            self._swing,
            self._gaits.min_velocity,
            self._clamp_warning,
            new,
        )
        carry = context.get_discrete_state(self._carry).get_value()
        if self._carry_tau > 0.0 and (new[DOMAIN] != old[DOMAIN] or new[WALKING] != old[WALKING]):
            carry = self._reference_at(old, now, carry) - self._reference_at(new, now, 0.0)
            discrete_state.get_mutable_vector(self._carry).SetFromVector(carry)
        orientation = self.pelvis_orientation_port.Eval(context) if self._uses_balance else None
        plan = self.offset_plan_port.Eval(context)
        if plan_applies(plan, new[DOMAIN], new[STEPS]):
            offsets = plan_offsets(plan, min(max(self._tau(new, now + self._period), 0.0), 1.0))
            discrete_state.get_mutable_vector(self._applied).SetFromVector(offsets)
        else:  # the next domain's plan is not there yet: hold
            offsets = context.get_discrete_state(self._applied).get_value()
        desired, phase, reference, feedforward = self._evaluate(
            new, now + self._period, offsets, orientation, carry
        )
        discrete_state.get_mutable_vector(self._desired_state).SetFromVector(desired)
        discrete_state.get_mutable_vector(self._phase_out).SetFromVector(phase)
        discrete_state.get_mutable_vector(self._reference).SetFromVector(reference)
        if self._servo.feedforward:
            discrete_state.get_mutable_vector(self._feedforward).SetFromVector(feedforward)
        return EventStatus.Succeeded()

    def _clamp_warning(self, command: float) -> float:
        return self._gaits.clamp(command, warn=True)

    def set_joint_offsets(self, context, offsets) -> None:
        """Set the δq the controller holds, and the servo targets that carry it, as if it had
        been applied at the last tick: for setting a state (a return map's perturbation of
        the regulator's memory), not while simulating."""
        offsets = np.asarray(offsets, dtype=float)
        old = context.get_discrete_state(self._applied).get_value().copy()
        context.get_mutable_discrete_state(self._applied).SetFromVector(offsets)
        desired = context.get_mutable_discrete_state(self._desired_state).get_mutable_value()
        desired[: self._n] += (offsets - old)[self._order]

    # ------------------------------------------------------------------ references
    def desired(self, context) -> tuple[np.ndarray, np.ndarray]:
        """q_d and q̇_d of the current gait at the context's time (q̇_d = 0 while standing)."""
        mode = context.get_discrete_state(self._mode).get_value()
        dom = self._gaits.get(mode[GAIT_VELOCITY]).domains[int(mode[DOMAIN])]
        return self._desired_at(mode, dom, self._tau(mode, context.get_time()))

    def _desired_at(self, mode, dom: _Domain, tau: float) -> tuple[np.ndarray, np.ndarray]:
        if not mode[WALKING]:
            return dom.basis.value(0.0)[: self._n], np.zeros(self._n)
        clipped = min(max(tau, 0.0), 1.0)
        both = dom.basis.value(clipped)
        if self._rates_from_knots:
            return both[: self._n], dom.interpolate(dom.joint_rate_knots, clipped)
        return both[: self._n], both[self._n :]

    def _balance_offsets(self, dom: _Domain, tau: float, orientation) -> np.ndarray:
        """Joint target corrections for the pelvis roll/pitch error (see the class docstring)."""
        ref = dom.interpolate(dom.pelvis_rp_knots, min(max(tau, 0.0), 1.0))
        error = np.asarray(orientation) - ref  # measured minus reference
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

    def _evaluate(self, mode, time: float, offsets, orientation, carry=None):
        """(desired state, phase, reference velocity, feedforward) of `mode` at `time`, with
        the jump `carry` the domain carries (see `SchedulingConfig`)."""
        d = int(mode[DOMAIN])
        dom = self._gaits.get(mode[GAIT_VELOCITY]).domains[d]
        tau = self._tau(mode, time)
        clipped = min(max(tau, 0.0), 1.0)
        q_d, qd_d = self._desired_at(mode, dom, tau)
        if carry is not None and self._carry_tau > 0.0 and mode[WALKING]:
            weight, slope = self._fade(tau)
            q_d = q_d + weight * carry
            qd_d = qd_d + slope / dom.duration * carry
        q_t = q_d + offsets
        if self._uses_balance:
            q_t += self._balance_offsets(dom, tau, orientation)
        walking = bool(mode[WALKING])
        swing = self._swing[d] if walking else 0.0
        phase = np.array([d, clipped, mode[STEPS], swing, mode[END_TAU]])
        reference = dom.interpolate(dom.pelvis_velocity_knots, clipped) if walking else _ZERO3
        feedforward = None
        if self._servo.feedforward:
            feedforward = dom.interpolate(dom.torque_knots, clipped)[self._order]
        order = self._order
        return np.concatenate([q_t[order], qd_d[order]]), phase, reference, feedforward

    def outputs(self, mode: Mode, time: float, offsets, orientation) -> dict[str, np.ndarray]:
        """Every output's value for mode `m` at `time`: the servo's targets q_d + δq (+ balance)
        and q̇_d in actuation order, the phase, the gait's pelvis velocity (world frame; zero
        while standing) and its feedforward torques (linear between knots)."""
        values = [
            mode.domain,
            mode.start_time,
            mode.steps,
            mode.walking,
            mode.gait_velocity,
            mode.end_tau,
        ]
        desired, phase, reference, feedforward = self._evaluate(
            values, time, np.asarray(offsets, dtype=float), orientation
        )
        return {
            "desired_state": desired,
            "phase": phase,
            "reference_velocity": reference.copy(),
            "feedforward": np.zeros(self._n) if feedforward is None else feedforward,
        }

    # ------------------------------------------------------------------ outputs
    def _calc_explicit_torque(self, context, output: BasicVector) -> None:
        """u = u_ff − Kp (q − q_t) − Kd (q̇ − q̇_t), saturated at the effort limits."""
        n, order = self._n, self._order
        target = context.get_discrete_state(self._desired_state).get_value()
        x = self.joint_state_port.Eval(context)
        u = context.get_discrete_state(self._feedforward).get_value().copy()
        u -= self._kp[order] * (x[:n][order] - target[:n])
        u -= self._kd[order] * (x[n:][order] - target[n:])
        output.SetFromVector(np.clip(u, -self._limit[order], self._limit[order]))
