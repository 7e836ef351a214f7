"""The return map of one gait's closed loop: the simulated device walking it, stride by stride.

The Poincaré section is the middle of the double support that follows left touchdown (the
controller's domain 3, at half its duration, on the controller's clock). There the regulator
does no work, so what the loop carries across it is the plant's state and a few numbers of the
regulator's memory.

The section's state is reduced by what the loop cannot see: the forward and lateral position
and the yaw of the pelvis. The controller is joint-space and the lateral regulator reads the
pelvis velocity in the heading frame, so shifting or turning the robot on the floor changes
nothing that follows. What is left: the pelvis height, roll and pitch, the joint angles, the
pelvis velocity in its own frame (Pinocchio's LOCAL convention), the joint rates, and with the
lateral regulator its memory (controllers.foot_placement.SECTION_MEMORY, per velocity measure).

The loop is made smooth enough to difference: the sensors carry no noise and no quantization,
the regulator samples every control tick, and the controller reads the ground truth. Their
effect on walking is what the long simulations with them show.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Literal

import numpy as np
import pinocchio as pin
from pydrake.common import RandomGenerator
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import EventStatus

from exotools.drake_logging import quiet_drake
from exotools.errors import ExotoolsError

#: the regulators a return map is taken with: both leave the loop time-invariant and
#: without learning, so that a stride's map is the same map every stride
MAP_REGULATORS = ("none", "lateral")
#: the double support after left touchdown: the controller's domain 3
SECTION_DOMAIN = 3
#: a stride that has not reached the section after this many gait periods has fallen
MAX_PERIODS_PER_STRIDE = 2.0
#: names of the plant's reduced coordinates, in order (joints and rates are appended)
BASE_COORDINATES = ("pelvis_z", "pelvis_roll", "pelvis_pitch")
BASE_RATES = ("pelvis_vx", "pelvis_vy", "pelvis_vz", "pelvis_wx", "pelvis_wy", "pelvis_wz")
#: perturbation scale of the pelvis height, roll and pitch against the joints' (1): with the
#: joints held, moving the pelvis moves both soles into or off the ground in double support,
#: and a size that is small for a joint (1 cm) is a fall there
PELVIS_POSE_SCALE = 0.1


class LoopFellError(ExotoolsError):
    """The loop fell (or missed its section) while warming up: it has no periodic orbit near
    the gait's to linearize about. `at_s` is the time from the gait's orbit."""

    def __init__(self, message: str, at_s: float):
        """The message and the time of the fall."""
        super().__init__(message)
        self.at_s = at_s


@dataclass(frozen=True)
class WalkingMapSpec:
    """Which closed loop: a gait of a library, on a plant (models/plant.toml's layout laid over
    it by `plant_overrides`), with a regulator, at a time step."""

    library: str
    velocity: float
    plant: str = "device"
    plant_overrides: dict = dataclasses.field(default_factory=dict)
    regulator: Literal["none", "lateral"] = "none"
    time_step_s: float = 1e-3
    warmup_strides: int = 4

    def check(self) -> None:
        """The regulator is one a return map is defined for; the warm-up is a stride or more."""
        if self.regulator not in MAP_REGULATORS:
            raise ExotoolsError(
                f"a return map is taken with regulator {' or '.join(MAP_REGULATORS)}, not "
                f"{self.regulator!r}: the others learn or switch on over time"
            )
        if not 0 <= self.warmup_strides <= 100:
            raise ExotoolsError(f"warmup_strides must be in [0, 100], not {self.warmup_strides}")


@dataclass(frozen=True)
class SectionState:
    """A whole-loop state at the section, as plain arrays (sent to other processes)."""

    time: float
    discrete: tuple[np.ndarray, ...]  # every discrete-state group of the diagram
    steps: float


class WalkingMap:
    """One gait's closed loop and its stride-to-stride map (a `BatchMap`)."""

    def __init__(self, spec: WalkingMapSpec, section: SectionState | None = None):
        """Build the loop; warm up from the gait's orbit to the section unless given one."""
        from exotools.gait.retiming import Retimer
        from exotools.simulation.closed_loop import initial_state
        from exotools.simulation.diagram import build_simulation
        from exotools.simulation.scenario import Scenario, resolve

        spec.check()
        self.spec = spec
        scenario = Scenario(
            library=spec.library,
            velocity=spec.velocity,
            start="orbit",
            regulator=spec.regulator,
            profile="paper",
            estimator="ground-truth",
            plant=spec.plant,
            plant_overrides=spec.plant_overrides,
            time_step_s=spec.time_step_s,
            duration_s=1.0,
            gains={"foot_placement": {"sample_period_s": 0.0}},
        )
        resolved = resolve(scenario)
        settings = resolved.estimator_settings
        settings = dataclasses.replace(  # noiseless sensors: the map of the loop, not of noise
            settings,
            encoders=dataclasses.replace(
                settings.encoders, resolution_rad=0.0, angle_std_rad=0.0, rate_std_rad_s=0.0
            ),
            sole_force=dataclasses.replace(settings.sole_force, force_std_n=0.0),
        )
        q0, v0 = initial_state(resolved.library, spec.velocity, "orbit")
        resolved = dataclasses.replace(resolved, estimator_settings=settings)
        self.sim = build_simulation(resolved, (q0, v0))
        gait = Retimer(resolved.library).at(spec.velocity)
        self.period = gait.period
        section_domain = gait.domains[SECTION_DOMAIN]
        self._dt = spec.time_step_s
        self._section_tick = max(1, round(0.5 * section_domain.duration / self._dt))
        self.joint_names = list(resolved.library.joint_names)
        self._start_height = float(q0[2])
        with quiet_drake():
            self.simulator = Simulator(self.sim.diagram)
        self.context = self.simulator.get_mutable_context()
        self._plant_context = self.sim.plant.GetMyMutableContextFromRoot(self.context)
        self._controller_context = self.sim.controller.GetMyMutableContextFromRoot(self.context)
        self._regulator_context = (
            None
            if self.sim.regulator is None
            else self.sim.regulator.GetMyMutableContextFromRoot(self.context)
        )
        self._target_steps = np.inf
        self.simulator.set_monitor(self._at_section)
        if section is None:
            self.sim.diagram.SetRandomContext(self.context, RandomGenerator(0))
            self.sim.plant.SetPositionsAndVelocities(
                self._plant_context, self.sim.converter.x_to_drake(q0, v0)
            )
            self.simulator.Initialize()
            self._target_steps = 0.0
            if not self._advance():  # the first section
                raise self._fell("before its first section")
            for _ in range(spec.warmup_strides):
                if not self._stride_from_here():
                    raise self._fell("while warming up")
            section = self.section_state()
        self.section = section

    # ------------------------------------------------------------------ the section
    def _mode(self):
        return self.sim.controller.mode(self._controller_context)

    def _at_section(self, context) -> EventStatus:
        mode = self.sim.controller.mode(self._controller_context)
        if (
            mode.domain == SECTION_DOMAIN
            and mode.steps >= self._target_steps
            and round((context.get_time() - mode.start_time) / self._dt) == self._section_tick
        ):
            return EventStatus.ReachedTermination(self.sim.diagram, "section")
        return EventStatus.DidNothing()

    def _advance(self) -> bool:
        """Simulate to the next section crossing with steps ≥ the target; False if none
        came within MAX_PERIODS_PER_STRIDE periods or the robot fell."""
        from pydrake.systems.analysis import SimulatorStatus

        limit = self.context.get_time() + MAX_PERIODS_PER_STRIDE * self.period + 1.0
        status = self.simulator.AdvanceTo(limit)
        reached = status.reason() == SimulatorStatus.ReturnReason.kReachedTerminationCondition
        return reached and not self._fallen()

    def _fallen(self) -> bool:
        from exotools.simulation.closed_loop import has_fallen

        return has_fallen(self._q_v()[0], self._start_height)

    def _stride_from_here(self) -> bool:
        self._target_steps = self._mode().steps + 2.0
        return self._advance()

    def _fell(self, when: str) -> LoopFellError:
        s, t = self.spec, self.context.get_time()
        return LoopFellError(
            f"the {s.velocity:g} m/s gait on the {s.plant} plant with regulator {s.regulator!r} "
            f"fell {when} (t = {t:.2f} s): no periodic orbit to linearize",
            t,
        )

    def section_state(self) -> SectionState:
        """The whole loop's state now (at a section)."""
        return SectionState(
            self.context.get_time(),
            tuple(v.copy() for v in _groups(self.context)),
            float(self._mode().steps),
        )

    # ------------------------------------------------------------------ coordinates
    @property
    def coordinate_names(self) -> list[str]:
        """Names of the reduced section coordinates, in order."""
        names = list(BASE_COORDINATES) + [f"q_{j}" for j in self.joint_names]
        names += list(BASE_RATES) + [f"v_{j}" for j in self.joint_names]
        if self.sim.regulator is not None:
            names += [f"regulator_{m}" for m in self.sim.regulator.section_names]
        return names

    @property
    def scales(self) -> np.ndarray:
        """Each reduced coordinate's perturbation scale (PELVIS_POSE_SCALE, else 1)."""
        scales = np.ones(len(self.coordinate_names))
        scales[: len(BASE_COORDINATES)] = PELVIS_POSE_SCALE
        return scales

    def _q_v(self) -> tuple[np.ndarray, np.ndarray]:
        x = self.sim.plant.GetPositionsAndVelocities(self._plant_context)
        return self.sim.converter.x_from_drake(x)

    def reduced(self) -> np.ndarray:
        """The reduced section coordinates of the loop's state now."""
        q, v = self._q_v()
        rpy = pin.rpy.matrixToRpy(self.sim.converter.base_rotation(q))
        parts = [[q[2], rpy[0], rpy[1]], q[7:], v]
        if self.sim.regulator is not None:
            parts.append(self.sim.regulator.section_memory(self._regulator_context))
        return np.concatenate(parts)

    def _restore(self, z: np.ndarray, floor: tuple[float, float, float] | None) -> None:
        """The section state with its reduced coordinates replaced by `z` (and the pelvis's
        floor pose by `floor`)."""
        self.context.SetTime(self.section.time)
        values = self.context.get_mutable_discrete_state()
        for i, group in enumerate(self.section.discrete):
            values.get_mutable_vector(i).SetFromVector(group)
        q, v = self._q_v()
        nj = len(self.joint_names)
        q = q.copy()
        yaw = pin.rpy.matrixToRpy(self.sim.converter.base_rotation(q))[2]
        if floor is not None:
            q[0], q[1], yaw = floor
        rotation = pin.rpy.rpyToMatrix(z[1], z[2], yaw)
        q[2] = z[0]
        q[3:7] = pin.Quaternion(rotation).coeffs()  # x, y, z, w: Pinocchio's order
        q[7:] = z[3 : 3 + nj]
        v = np.asarray(z[3 + nj : 3 + nj + 6 + nj], dtype=float)
        self.sim.plant.SetPositionsAndVelocities(
            self._plant_context, self.sim.converter.x_to_drake(q, v)
        )
        if self.sim.regulator is not None:
            offsets = self.sim.regulator.set_section_memory(
                self._regulator_context, z[3 + nj + 6 + nj :]
            )
            self.sim.controller.set_joint_offsets(self._controller_context, offsets)
        self.simulator.Initialize()

    def stride(self, z: np.ndarray, floor: tuple[float, float, float] | None = None) -> np.ndarray:
        """The reduced state one stride after the section state `z` (NaN if it fell).

        `floor` (x, y, yaw) places the pelvis elsewhere on the floor than the section state
        has it: the reduction claims that this changes nothing (a test checks it)."""
        self._restore(np.asarray(z, dtype=float), floor)
        self._target_steps = self.section.steps + 2.0
        if not self._advance():
            return np.full(len(z), np.nan)
        return self.reduced()

    def __call__(self, states: np.ndarray) -> np.ndarray:
        """The batch map, in this process."""
        return np.array([self.stride(z) for z in states])


def _groups(context) -> list[np.ndarray]:
    values = context.get_discrete_state()
    return [values.get_vector(i).CopyToVector() for i in range(values.num_groups())]
