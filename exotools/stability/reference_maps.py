"""Return maps with answers known in closed form, to validate exotools.stability on.

- Drake's rimless wheel (`pydrake.examples.RimlessWheel`) rolling down a slope γ: at the
  stance-to-stance section just before each impact, the map of the angular rate ω⁻ is
  ω⁻' = √(cos²(2α) ω⁻² + 4 (g/l) sin α sin γ), with α = π/spokes the leg half-angle, so its
  multiplier at the rolling fixed point is cos²(2α) (Coleman, Chatterjee and Ruina 1997;
  Tedrake, Underactuated Robotics, ch. "Simple models of walking").
- A linear flow ẋ = A x over a period T, whose monodromy matrix is e^{AT}.

Both are simulated by Drake with error-controlled integration, and differenced by the same
code as the exoskeleton's closed loop.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.examples import RimlessWheel
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import EventStatus
from pydrake.systems.primitives import LinearSystem

#: how close to the impact angle the monitor stops a stride (rad): the witness function's
#: localization is that fine, so the map is differenced above it
IMPACT_ANGLE_TOLERANCE = 1e-9
#: the start sits this far before the impact angle (rad), so that Drake's witness function
#: sees the impact that begins the stride
LEAD_ANGLE = 1e-10


class RimlessWheelMap:
    """The rimless wheel's stance-to-stance map at the section just before an impact.

    The section fixes θ = γ + α, so the section's state is ω⁻ alone (a 1-vector).
    """

    def __init__(self, accuracy: float = 1e-12):
        """Drake's RimlessWheel with its default parameters, integrated to `accuracy`."""
        self.wheel = RimlessWheel()
        self.simulator = Simulator(self.wheel)
        self._accuracy = accuracy
        self.simulator.get_mutable_integrator().set_target_accuracy(accuracy)
        params = self.simulator.get_context().get_numeric_parameter(0)
        self.alpha = math.pi / params.number_of_spokes()
        self.slope = params.slope()
        self._ratio = params.gravity() / params.length()
        self.simulator.set_monitor(self._at_impact)

    @property
    def multiplier(self) -> float:
        """cos²(2α), the multiplier at the rolling fixed point."""
        return math.cos(2 * self.alpha) ** 2

    @property
    def fixed_point(self) -> float:
        """ω⁻ of the rolling fixed point, from the closed-form map."""
        c = math.cos(2 * self.alpha) ** 2
        return math.sqrt(4 * self._ratio * math.sin(self.alpha) * math.sin(self.slope) / (1 - c))

    def _at_impact(self, context) -> EventStatus:
        theta = context.get_continuous_state_vector().GetAtIndex(0)
        toe = context.get_discrete_state_vector().GetAtIndex(0)
        if toe != 0.0 and theta - (self.slope + self.alpha) > -IMPACT_ANGLE_TOLERANCE:
            return EventStatus.ReachedTermination(self.wheel, "the next impact")
        return EventStatus.DidNothing()

    def stride(self, omega: float) -> float:
        """ω⁻ at the next impact, from ω⁻ at this one."""
        context = self.simulator.get_mutable_context()
        context.SetTime(0.0)
        context.SetAccuracy(self._accuracy)
        state = context.get_mutable_continuous_state_vector()
        state.SetAtIndex(0, self.slope + self.alpha - LEAD_ANGLE)
        state.SetAtIndex(1, omega)
        context.get_mutable_discrete_state_vector().SetAtIndex(0, 0.0)
        context.SetAbstractState(0, False)
        self.simulator.Initialize()
        self.simulator.AdvanceTo(100.0)
        return context.get_continuous_state_vector().GetAtIndex(1)

    def __call__(self, states: np.ndarray) -> np.ndarray:
        """The batch map: (m, 1) rates to (m, 1) rates."""
        return np.array([[self.stride(float(s[0]))] for s in states])


class LinearFlowMap:
    """The period-T map of ẋ = A x, simulated by Drake: its monodromy matrix is e^{AT}."""

    def __init__(self, A: np.ndarray, period: float, accuracy: float = 1e-12):
        """A Drake LinearSystem with A and no input; its output is its state."""
        A = np.asarray(A, dtype=float)
        n = A.shape[0]
        self.A, self.period = A, float(period)
        self.system = LinearSystem(A, np.zeros((n, 0)), np.eye(n), np.zeros((n, 0)))
        self.simulator = Simulator(self.system)
        self.simulator.get_mutable_integrator().set_target_accuracy(accuracy)
        self._accuracy = accuracy

    def __call__(self, states: np.ndarray) -> np.ndarray:
        """The batch map: each state flowed for one period."""
        images = []
        for x in states:
            context = self.simulator.get_mutable_context()
            context.SetTime(0.0)
            context.SetAccuracy(self._accuracy)
            context.SetContinuousState(x)
            self.simulator.Initialize()
            self.simulator.AdvanceTo(self.period)
            images.append(context.get_continuous_state_vector().CopyToVector())
        return np.array(images)
