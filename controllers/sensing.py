"""Sensors read off the plant: joint encoders, ground-truth pelvis state, sole force and contact."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import ContactResults, MultibodyPlant
from pydrake.systems.framework import BasicVector, Diagram, DiagramBuilder, EventStatus, LeafSystem
from pydrake.systems.primitives import (
    Adder,
    ConstantVectorSource,
    MatrixGain,
    Multiplexer,
    WrapToSystem,
)

from exotools.constants import SIDES
from exotools.conventions import StateConverter


class JointEncoders(Diagram):
    """Joint angles and rates (file joint order) as the device's encoders read them: output
    `joint_state` (q then q̇).

    Angles carry white noise of `angle_std` and are quantized at `resolution` rad (to the
    nearest step); rates carry white noise of `rate_std`. The noise comes in on `white` (2n unit
    Gaussian samples per tick, e.g. from a seeded Drake RandomSource); with all three at zero
    the readings are exact.

    Built of Drake primitives, so a tick runs no Python: a selection matrix, the noise gain and
    an adder, and for the quantization round(x / r) r = a − wrap(a), with a = x + r/2 and wrap
    Drake's WrapToSystem onto [0, r).
    """

    def __init__(
        self,
        converter: StateConverter,
        angle_std: float = 0.0,
        resolution: float = 0.0,
        rate_std: float = 0.0,
    ):
        """Inputs `plant_state` and `white`; one output, `joint_state` (12 + 12)."""
        super().__init__()
        for name, value in (
            ("angle_std", angle_std),
            ("resolution", resolution),
            ("rate_std", rate_std),
        ):
            if not (np.isfinite(value) and value >= 0.0):
                raise ValueError(f"encoders: {name} must be finite and >= 0, got {value!r}")
        n = converter.nv - 6
        size = converter.nq + converter.nv
        select = np.zeros((2 * n, size))
        select[np.arange(2 * n), converter.joint_state_indices()] = 1.0
        sigma = np.concatenate([np.full(n, angle_std), np.full(n, rate_std)])

        builder = DiagramBuilder()
        reading = builder.AddNamedSystem("select", MatrixGain(select))
        noise = builder.AddNamedSystem("noise", MatrixGain(np.diag(sigma)))
        noisy = builder.AddNamedSystem("noisy", Adder(2, 2 * n))
        builder.Connect(reading.get_output_port(), noisy.get_input_port(0))
        builder.Connect(noise.get_output_port(), noisy.get_input_port(1))
        out = noisy.get_output_port()
        if resolution > 0.0:
            half = builder.AddNamedSystem(
                "half_step",
                ConstantVectorSource(np.concatenate([np.full(n, resolution / 2), np.zeros(n)])),
            )
            shifted = builder.AddNamedSystem("shifted", Adder(2, 2 * n))
            builder.Connect(out, shifted.get_input_port(0))
            builder.Connect(half.get_output_port(), shifted.get_input_port(1))
            wrap = builder.AddNamedSystem("wrap", WrapToSystem(2 * n))
            for i in range(n):
                wrap.set_interval(i, 0.0, resolution)
            builder.Connect(shifted.get_output_port(), wrap.get_input_port())
            # angles: a − wrap(a); rates: wrap passes them through, so add back the reading
            both = builder.AddNamedSystem("stacked", Multiplexer([2 * n, 2 * n, 2 * n]))
            builder.Connect(shifted.get_output_port(), both.get_input_port(0))
            builder.Connect(wrap.get_output_port(), both.get_input_port(1))
            builder.Connect(out, both.get_input_port(2))
            rates = np.diag(np.concatenate([np.zeros(n), np.ones(n)]))
            eye = np.eye(2 * n)
            quantized = builder.AddNamedSystem(
                "quantized", MatrixGain(np.hstack([eye, -eye, rates]))
            )
            builder.Connect(both.get_output_port(), quantized.get_input_port())
            out = quantized.get_output_port()
        builder.ExportInput(reading.get_input_port(), "plant_state")
        builder.ExportInput(noise.get_input_port(), "white")
        builder.ExportOutput(out, "joint_state")
        builder.BuildInto(self)
        self.plant_state_port = self.GetInputPort("plant_state")
        self.white_port = self.GetInputPort("white")
        self.joint_state_port = self.GetOutputPort("joint_state")


class PelvisTruth(LeafSystem):
    """Ground-truth pelvis state: output `pelvis` = [p (world), rpy, v (world), ω (world)], and
    behind the estimator's port names `velocity`, `torso` (roll, pitch) and `yaw`."""

    def __init__(self, converter: StateConverter):
        """One input, `plant_state`."""
        super().__init__()
        self._conv = converter
        self.plant_state_port = self.DeclareVectorInputPort(
            "plant_state", converter.nq + converter.nv
        )
        # each output is a function of the plant's state alone
        state = {self.plant_state_port.ticket()}
        self.pelvis_port = self.DeclareVectorOutputPort(
            "pelvis", 12, self._calc, prerequisites_of_calc=state
        )
        self.velocity_port = self.DeclareVectorOutputPort(
            "velocity", 3, self._calc_velocity, prerequisites_of_calc=state
        )
        self.torso_port = self.DeclareVectorOutputPort(
            "torso", 2, self._calc_torso, prerequisites_of_calc=state
        )
        self.yaw_port = self.DeclareVectorOutputPort(
            "yaw", 1, self._calc_yaw, prerequisites_of_calc=state
        )

    def _calc(self, context, output: BasicVector) -> None:
        q, v = self._conv.x_from_drake(self.plant_state_port.Eval(context))
        R = StateConverter.base_rotation(q)
        output.SetFromVector(np.concatenate([q[:3], pin.rpy.matrixToRpy(R), R @ v[:3], R @ v[3:6]]))

    def _calc_torso(self, context, output: BasicVector) -> None:
        quat = self._conv.base_quaternion_xyzw(self.plant_state_port.Eval(context))
        output.SetFromVector(pin.rpy.matrixToRpy(pin.Quaternion(quat).toRotationMatrix())[:2])

    def _calc_yaw(self, context, output: BasicVector) -> None:
        quat = self._conv.base_quaternion_xyzw(self.plant_state_port.Eval(context))
        output.SetFromVector(pin.rpy.matrixToRpy(pin.Quaternion(quat).toRotationMatrix())[2:])

    def _calc_velocity(self, context, output: BasicVector) -> None:
        output.SetFromVector(self._conv.base_world_velocity(self.plant_state_port.Eval(context)))


class SoleNormalForces(LeafSystem):
    """Each foot's true vertical ground force (N; left, right) from the plant's contact
    results: input `contact_results`, output `normal_force`."""

    def __init__(self, plant: MultibodyPlant, foot_bodies: dict[str, str]):
        super().__init__()
        self._bodies = [plant.GetBodyByName(foot_bodies[s]).index() for s in SIDES]
        self.contact_results_port = self.DeclareAbstractInputPort(
            "contact_results", AbstractValue.Make(ContactResults())
        )
        self.normal_force_port = self.DeclareVectorOutputPort(
            "normal_force",
            2,
            self._calc,
            prerequisites_of_calc={self.contact_results_port.ticket()},
        )

    def _calc(self, context, output) -> None:
        results = self.contact_results_port.Eval(context)
        force = np.zeros(2)
        left, right = self._bodies
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            fz = info.contact_force()[2]
            b, a = info.bodyB_index(), info.bodyA_index()
            for k, body in ((0, left), (1, right)):
                if b == body:
                    force[k] += fz
                elif a == body:
                    force[k] -= fz
        output.SetFromVector(force)


class SoleContactSensor(LeafSystem):
    """The soles' force sensors and the contact flags read off them.

    Each sole's reading is its true normal force (input `true_normal_force`: from the plant's
    contact results, `SoleNormalForces`, or from the ground that computes it) plus white noise
    of `force_std` N, sampled once per tick; the flag is on above `on_force`, off below
    `off_force` (hysteresis). The thresholds are set from the nominal model's weight by the
    caller, since the device does not know the true load. Readings and flags are discrete
    state behind state output ports.
    """

    def __init__(
        self,
        on_force: float,
        off_force: float,
        period: float,
        force_std: float = 0.0,
    ):
        """Inputs `true_normal_force` (left, right) and `white` (2 unit Gaussian samples per
        tick); outputs `normal_force` (the readings, left and right) and `contact`."""
        super().__init__()
        if not (np.isfinite(force_std) and force_std >= 0.0):
            raise ValueError(f"sole force noise must be finite and >= 0, got {force_std!r}")
        self._on, self._off = on_force, off_force
        self._force_std = force_std
        self.true_normal_force_port = self.DeclareVectorInputPort("true_normal_force", 2)
        self.white_port = self.DeclareVectorInputPort("white", 2)
        self._flags = self.DeclareDiscreteState(2)
        self._readings = self.DeclareDiscreteState(2)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.normal_force_port = self.DeclareStateOutputPort("normal_force", self._readings)
        self.contact_port = self.DeclareStateOutputPort("contact", self._flags)

    @property
    def thresholds(self) -> tuple[float, float]:
        """(on, off) normal-force thresholds of the contact flags (N)."""
        return self._on, self._off

    def _update(self, context, discrete_state) -> EventStatus:
        reading = self.true_normal_force_port.Eval(context).copy()
        if self._force_std > 0.0:
            reading += self._force_std * self.white_port.Eval(context)
        flags = context.get_discrete_state(self._flags).get_value().copy()
        flags[reading > self._on] = 1.0
        flags[reading < self._off] = 0.0
        discrete_state.get_mutable_vector(self._flags).SetFromVector(flags)
        discrete_state.get_mutable_vector(self._readings).SetFromVector(reading)
        return EventStatus.Succeeded()
