"""The heuristic foot-placement regulator (paper, eq. for δq_x, δq_y; docs/simulation.md).

Per step k, at the lift-off that starts a single support, with v[k] and v^d[k] as
`velocity_measure` defines them (docs/adaptive.md, "The error"): by default ("step") v_x[k] is
the pelvis velocity averaged over the step that just ended (lift-off to lift-off) along its
mean heading, the summary's quantity, against the command averaged over the step; v_y[k] is the
last two steps' lateral velocity against 0, a walk with no drift. With "window" (kept for
comparison) v[k] is the mean over the middle `mid_step_window` of the single support that just
ended, against the gait's own velocity over the same window (the controller's
`reference_velocity`):

    δq_x[k] = Kpx (v_x^d[k] − v_x[k]) + Kdx Δ_x[k]     (swing hip sagittal)
    δq_y[k] = Kpy (v_y^d[k] − v_y[k]) + Kdy Δ_y[k]     (swing hip frontal)

with Δ[k] = (v[k] − v^d[k]) − (v[k−1] − v^d[k−1]), the paper's v[k] − v[k−1] for a constant
reference (with "window", the gait's lateral mid-step velocity alternates with the stance
side).

During each single support the swing hip's offsets move from the values they held to the new
ones along a smooth step, and in double support they are held, so the desired trajectories
never jump. The regulator does not compute that blend at every tick: it publishes, per domain,
an offset plan (the offsets at the domain's start and at its end, see
`controllers.offset_plan`), and the controller blends it with its own
phase. So the regulator's Python runs only at its sampling period (`sample_period_s`, coarser
than the control tick): it samples the velocity and, when it sees a new domain, does
the step's work and publishes the new plan. The stance hip either keeps its offset
(`stance_offset = "hold"`) or returns to its nominal trajectory over that single support
(`"release"`); with `"both"` the new sagittal offset goes on both hips, so that left and right
never differ. The forward part switches on at
`forward_on_at_s`, the lateral part at `lateral_on_at_s`.

With `speed_gain` (not in the paper; 0 turns it off) the regulator also moves the gait the
controller walks: its `command_offset` output c[k] = c[k−1] + speed_gain (v_cmd[k] − v̄[k]),
with v̄[k] the pelvis velocity averaged over the whole step that just ended and v_cmd[k] the
command over it, is added to the commanded velocity. The hip terms then compare v[k] with the
walked gait's reference rescaled to the commanded speed, so that both act toward v_cmd.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from pydrake.common.containers import namedview
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from controllers import foot_placement_law as law
from controllers.config import FootPlacementConfig
from controllers.offset_plan import constant_plan, offset_plan, plan_applies, plan_offsets
from controllers.virtual_constraint import Phase
from exotools.constants import SIDES, smoothstep

#: Hip offsets of both legs: sagittal (x) and frontal (y, positive moves the sole to the left).
SideOffsets = namedview("SideOffsets", ["left_x", "right_x", "left_y", "right_y"])
#: What the regulator remembers between its samples.
StepMemory = namedview(
    "StepMemory",
    [
        "last_domain",  # domain at the previous sample (−1 before the first)
        "swing",  # swing side of the single support in progress (+1 left, −1 right, 0 none)
        "last_swing",  # swing side of the last single support that ended
        "step",  # steps measured so far
        "sum_vx",  # sums over the current single support's mid-step window
        "sum_vy",
        "sum_ref_x",  # the same for the gait's reference velocity
        "sum_ref_y",
        "samples",
        "ref_x",  # v^d[k] and v^d[k−1]
        "ref_y",
        "ref_x_prev",
        "ref_y_prev",
        "last_vx",  # the previous single support's own window means (for stride averages)
        "last_vy",
        "last_ref_x",
        "last_ref_y",
        "vx",  # v[k] and v[k−1]
        "vy",
        "vx_prev",
        "vy_prev",
        "psi_x",  # the adaptive term of the current step (0 for the heuristic)
        "psi_y",
        "sum_step_vx",  # sums over the whole step in progress (lift-off to lift-off)
        "sum_step_command",
        "step_samples",
        "step_open",  # 1 once a lift-off has started a step (the stand before is no step)
        "step_yaw0",  # the yaw ψ0 at the step's lift-off, and the step's sums relative to it:
        "sum_step_ux",  # the velocity in ψ0's frame, R_z(ψ0)ᵀ v
        "sum_step_uy",
        "sum_step_sin",  # sin and cos of ψ − ψ0
        "sum_step_cos",
        "last_step_vx",  # the previous step's velocity along and across its mean heading,
        "last_step_vy",
        "last_step_samples",  # and its samples
    ],
)
_M = {name: i for i, name in enumerate(StepMemory.get_fields())}  # its fields, by index
#: What `section_memory` holds, in a double support, per velocity measure: the hips' held
#: offsets, then for "window" the mean pelvis velocity over the last single support's window (the
#: next lift-off's v[k]) and the v[k] before it (for Δ); for "step" the means so far of the step
#: in progress (its velocity in its lift-off heading frame, sin and cos of its turn since then),
#: the turn ψ − ψ0 itself, v[k] and the last whole step's velocity. The gait's reference and
#: the command are left out: the controller's clock fixes them.
HELD = ("held_left_x", "held_right_x", "held_left_y", "held_right_y")
SECTION_MEMORY = {
    "window": (*HELD, "window_vx", "window_vy", "v_x", "v_y"),
    "step": (
        *HELD,
        *("step_ux", "step_uy", "step_sin", "step_cos", "step_turn"),
        *("v_x", "v_y", "last_step_vx", "last_step_vy"),
    ),
}
#: The `regulator` output: the swing hip's new offsets, v[k], Ψ, step count, |Ŵ|, the
#: gait-speed offset and the error v^d[k] − v[k] the last step was regulated on.
RegulatorInfo = namedview(
    "RegulatorInfo",
    [
        *("dq_x", "dq_y", "v_x", "v_y", "psi_x", "psi_y", "step", "w_x", "w_y"),
        *("speed_offset", "e_x", "e_y"),
    ],
)


class FootPlacementRegulator(LeafSystem):
    """Offsets δq on the swing hip's sagittal and frontal joints from mid-step velocities.

    With `heading_gain` (not in the paper; 0 turns it off), each lift-off also sets the swing
    hip's transverse offset δq_z = −heading_gain · ψ (ψ the pelvis yaw, signed by the joint's
    axis), so the foot lands turned back toward the world x axis; the offset returns to zero
    over that leg's stance, which turns the pelvis with it.

    The regulator measures the pelvis velocity in the pelvis's heading (yaw) frame, v_h =
    R_z(ψ)ᵀ v, as the device does: an IMU-based estimator does not observe absolute yaw (its
    estimate drifts with the gyro bias), but it rotates its velocity estimate with it, so the
    heading-frame velocity is observable and a world-x speed is not.

    Input ports: `phase` (the controller's `Phase`), `velocity` (pelvis velocity in the world
    frame; ground truth or the estimator, behind the same port), `torso` (roll, pitch), `yaw`
    (the same source's), `reference_velocity` (the gait's pelvis velocity in its heading frame,
    from the controller),
    `commanded_velocity` (the target speed, before `command_offset`). Output ports:
    `joint_offsets` (δq, `joint_names` order), `command_offset` (m/s, added to the command the
    controller receives) and `regulator` (a `RegulatorInfo`).
    """

    def __init__(
        self,
        *,
        joint_names: Sequence[str],
        gains: FootPlacementConfig,
        sample_period: float,
    ):
        """Declare ports and the discrete state; the regulator samples every `sample_period`
        s (the control tick, or a multiple of it)."""
        super().__init__()
        names = list(joint_names)
        self._gains = gains
        self._kp = np.array([gains.kp_x, gains.kp_y])
        self._kd = np.array([gains.kd_x, gains.kd_y])
        self._on = np.array([gains.forward_on_at_s, gains.lateral_on_at_s])
        half = gains.mid_step_window / 2
        self._window = (0.5 - half, 0.5 + half)
        self._by_step = gains.velocity_measure == "step"
        self._sagittal = [names.index(f"{s}_hip_sagittal") for s in SIDES]
        self._frontal = [names.index(f"{s}_hip_frontal") for s in SIDES]
        self._transverse = [names.index(f"{s}_hip_transverse") for s in SIDES]
        self._n = len(names)

        self.phase_port = self.DeclareVectorInputPort("phase", len(Phase.get_fields()))
        self.velocity_port = self.DeclareVectorInputPort("velocity", 3)
        self.torso_port = self.DeclareVectorInputPort("torso", 2)
        self.reference_port = self.DeclareVectorInputPort("reference_velocity", 3)
        self.yaw_port = self.DeclareVectorInputPort("yaw", 1)
        self.command_port = self.DeclareVectorInputPort("commanded_velocity", 1)

        size = len(SideOffsets.get_fields())
        self._held = self.DeclareDiscreteState(size)
        self._blend_from = self.DeclareDiscreteState(size)
        self._blend_to = self.DeclareDiscreteState(size)
        self._turn = self.DeclareDiscreteState(2)  # transverse offsets of the left, right hip
        self._speed = self.DeclareDiscreteState(1)  # c[k], the gait-speed offset
        memory = np.zeros(len(StepMemory.get_fields()))
        StepMemory(memory).last_domain = -1.0
        self._memory = self.DeclareDiscreteState(memory)
        self.DeclarePeriodicDiscreteUpdateEvent(sample_period, 0.0, self._update)

        # the plan of the domain in progress: a state output port, so the controller's reading
        # it every tick runs no Python
        self._plan = self.DeclareDiscreteState(constant_plan(np.zeros(self._n)))
        self.plan_port = self.DeclareStateOutputPort("offset_plan", self._plan)
        self.offsets_port = self.DeclareVectorOutputPort(
            "joint_offsets",
            self._n,
            self._calc_offsets,
            prerequisites_of_calc={self.xd_ticket(), self.phase_port.ticket()},
        )
        self.command_offset_port = self.DeclareStateOutputPort("command_offset", self._speed)
        self.regulator_port = self.DeclareVectorOutputPort(
            "regulator",
            len(RegulatorInfo.get_fields()),
            self._calc_info,
            prerequisites_of_calc={self.xd_ticket()},
        )

    @property
    def gains(self) -> FootPlacementConfig:
        """The gains this regulator runs with."""
        return self._gains

    # -------------------------------------------------------------- hooks for the adaptive one
    def correction(self, context, discrete_state, memory: StepMemory, error: np.ndarray):
        """Extra offset (Ψ_x, Ψ_y) added at each step; the heuristic regulator adds none."""
        return np.zeros(2)

    def weight_norms(self, context) -> np.ndarray:
        """Norms of any learned weights (none here)."""
        return np.zeros(2)

    # -------------------------------------------------------------- per-tick logic
    def _vector(self, context, index: int) -> np.ndarray:
        return context.get_discrete_state(index).get_value()

    def _update(self, context, discrete_state) -> EventStatus:
        phase = Phase(self.phase_port.Eval(context))
        domain, tau, swing = phase.domain, phase.tau, phase.swing
        mem = discrete_state.get_mutable_vector(self._memory).get_mutable_value()
        if not self._by_step:
            self._sample_window(context, mem, tau, swing)
        if domain != mem[_M["last_domain"]]:  # a new domain: the step's work, a new plan
            held = discrete_state.get_mutable_vector(self._held).get_mutable_value()
            memory = StepMemory(mem)
            if memory.swing != 0.0:  # a single support ended: hold where the controller left it
                held[:] = self._blend(context, phase.end_tau)
                memory.last_swing = memory.swing
                memory.swing = 0.0
            if swing != 0.0 and memory.last_domain >= 0:  # lift-off: a new step
                self._new_step(context, discrete_state, memory, held, swing)
            memory.last_domain = domain
            self._publish_plan(discrete_state, phase, memory)
        if self._by_step and mem[_M["step_open"]]:
            self._sample_step(context, StepMemory(mem))
        return EventStatus.Succeeded()

    def _sample_step(self, context, memory: StepMemory) -> None:
        """One sample of the step in progress (from its lift-off on): the velocity in the
        lift-off's heading frame, the turn since, and the command."""
        v = self.velocity_port.Eval(context)
        yaw = float(self.yaw_port.Eval(context)[0])
        if memory.step_samples == 0.0:
            memory.step_yaw0 = yaw
        u = law.heading_velocity(v, memory.step_yaw0)
        memory.sum_step_ux += u[0]
        memory.sum_step_uy += u[1]
        memory.sum_step_sin += np.sin(yaw - memory.step_yaw0)
        memory.sum_step_cos += np.cos(yaw - memory.step_yaw0)
        memory.sum_step_command += self.command_port.Eval(context)[0]
        memory.step_samples += 1.0

    def _sample_window(self, context, mem: np.ndarray, tau: float, swing: float) -> None:
        """One sample of the mid-step window (and, with the gait-speed term, of the step)."""
        speed = self._gains.speed_gain != 0.0
        in_window = swing != 0.0 and self._window[0] <= tau <= self._window[1]
        if speed or in_window:
            v = self._heading_velocity(context)
        if speed:
            command = self.command_port.Eval(context)[0]
            mem[_M["sum_step_vx"]] += v[0]
            mem[_M["sum_step_command"]] += command
            mem[_M["step_samples"]] += 1.0
        if in_window:
            ref = self.reference_port.Eval(context)
            if speed:  # the walked gait's reference, rescaled to the commanded speed
                offset = self._vector(context, self._speed)[0]
                ref = ref * command / max(command + offset, 1e-3)
            mem[_M["sum_vx"]] += v[0]
            mem[_M["sum_vy"]] += v[1]
            mem[_M["sum_ref_x"]] += ref[0]
            mem[_M["sum_ref_y"]] += ref[1]
            mem[_M["samples"]] += 1.0

    def _publish_plan(self, discrete_state, phase: Phase, memory: StepMemory) -> None:
        """The offsets at the start and at the end of the domain `phase` is in."""
        held = discrete_state.get_vector(self._held).get_value()
        if memory.swing != 0.0:  # a single support: the hips blend toward the step's goal
            hips = (
                discrete_state.get_vector(self._blend_from).get_value(),
                discrete_state.get_vector(self._blend_to).get_value(),
            )
        else:
            hips = (held, held)
        turn = discrete_state.get_vector(self._turn).get_value()
        turns = law.turn_ends(phase.swing, memory.last_swing, turn)
        start, end = np.zeros(self._n), np.zeros(self._n)
        self._fill_joint_offsets(start, hips[0], turns[0])
        self._fill_joint_offsets(end, hips[1], turns[1])
        discrete_state.get_mutable_vector(self._plan).SetFromVector(
            offset_plan(phase.domain, phase.steps, start, end)
        )

    def _heading_velocity(self, context) -> np.ndarray:
        """The pelvis velocity (x forward, y left) in the pelvis's heading frame."""
        return law.heading_velocity(
            self.velocity_port.Eval(context), self.yaw_port.Eval(context)[0]
        )

    def _measure_step(self, context, discrete_state, memory: StepMemory) -> None:
        """v[k] and v^d[k] of the step that just ended (lift-off to lift-off), by
        `velocity_measure` "step"; then the sums restart for the step that begins."""
        if memory.step_open and memory.step_samples > 0:
            step = law.step_mean_velocity(
                np.array([memory.sum_step_ux, memory.sum_step_uy]),
                memory.sum_step_sin,
                memory.sum_step_cos,
                memory.step_samples,
            )
            command = memory.sum_step_command / memory.step_samples
            memory.vx_prev, memory.vy_prev = memory.vx, memory.vy
            memory.ref_x_prev, memory.ref_y_prev = memory.ref_x, memory.ref_y
            memory.step += 1.0
            memory.vx, memory.vy = law.measured_step(
                step,
                memory.step_samples,
                np.array([memory.last_step_vx, memory.last_step_vy]),
                memory.last_step_samples,
                memory.step,
                self._gains.average_steps,
            )
            memory.ref_x, memory.ref_y = command, 0.0  # the command, and a walk with no drift
            memory.last_step_vx, memory.last_step_vy = step
            memory.last_step_samples = memory.step_samples
            self._update_speed(context, discrete_state, memory, command - step[0])
        memory.sum_step_ux = memory.sum_step_uy = 0.0
        memory.sum_step_sin = memory.sum_step_cos = 0.0
        memory.sum_step_command = memory.step_samples = 0.0
        memory.step_open = 1.0

    def _measure_window(self, context, discrete_state, memory: StepMemory) -> None:
        """v[k] and v^d[k] of the single support that just ended, by `velocity_measure`
        "window"; the gait-speed term from its own sums over the whole step."""
        if memory.samples > 0:  # v[k] of the single support that just ended
            memory.vx_prev, memory.vy_prev = memory.vx, memory.vy
            memory.ref_x_prev, memory.ref_y_prev = memory.ref_x, memory.ref_y
            measured, means = law.step_velocity(
                np.array([memory.sum_vx, memory.sum_vy, memory.sum_ref_x, memory.sum_ref_y]),
                memory.samples,
                np.array([memory.last_vx, memory.last_vy, memory.last_ref_x, memory.last_ref_y]),
                over_stride=self._gains.average_steps == 2 and memory.step >= 1,
            )
            memory.vx, memory.vy, memory.ref_x, memory.ref_y = measured
            memory.last_vx, memory.last_vy, memory.last_ref_x, memory.last_ref_y = means
            memory.step += 1.0
        memory.sum_vx = memory.sum_vy = memory.sum_ref_x = memory.sum_ref_y = 0.0
        memory.samples = 0.0
        if memory.step_samples > 0:
            error = (memory.sum_step_command - memory.sum_step_vx) / memory.step_samples
            self._update_speed(context, discrete_state, memory, error)
        memory.sum_step_vx = memory.sum_step_command = memory.step_samples = 0.0

    def _new_step(self, context, discrete_state, memory, held, swing: float) -> None:
        if self._by_step:
            self._measure_step(context, discrete_state, memory)
        else:
            self._measure_window(context, discrete_state, memory)
        error, derivative = law.error_terms(
            np.array([memory.vx, memory.vy]),
            np.array([memory.ref_x, memory.ref_y]),
            np.array([memory.vx_prev, memory.vy_prev]),
            np.array([memory.ref_x_prev, memory.ref_y_prev]),
            memory.step,
        )
        psi = self.correction(context, discrete_state, memory, error)
        active = (context.get_time() >= self._on) & (memory.step >= 1)
        delta = law.hip_offsets(
            error, derivative, psi, self._kp, self._kd, self._gains.max_offset, active
        )
        memory.psi_x, memory.psi_y = np.where(active, psi, 0.0)
        # "release" returns the stance hip to nominal; "hold" and "both" keep its offsets
        new = np.zeros_like(held) if self._gains.stance_offset == "release" else held.copy()
        goal = SideOffsets(new)
        if swing > 0:
            goal.left_x, goal.left_y = delta
        else:
            goal.right_x, goal.right_y = delta
        if self._gains.stance_offset == "both":  # the sagittal offsets stay left/right symmetric
            goal.left_x = goal.right_x = delta[0]
        if self._gains.heading_gain and context.get_time() >= self._on[1]:
            turn = discrete_state.get_mutable_vector(self._turn).get_mutable_value()
            turn[0 if swing > 0 else 1] = law.heading_offset(
                float(self.yaw_port.Eval(context)[0]),
                swing,
                self._gains.heading_gain,
                self._gains.max_heading_offset,
            )
        discrete_state.get_mutable_vector(self._blend_from).SetFromVector(held)
        discrete_state.get_mutable_vector(self._blend_to).SetFromVector(new)
        memory.swing = swing

    def _update_speed(self, context, discrete_state, memory: StepMemory, error: float) -> None:
        """c[k] from the error v_cmd[k] − v̄[k] of the step that just ended, once the forward
        regulator is on."""
        if self._gains.speed_gain and context.get_time() >= self._on[0] and memory.step >= 2:
            offset = discrete_state.get_mutable_vector(self._speed).get_mutable_value()
            offset[0] = law.speed_offset(
                offset[0], error, self._gains.speed_gain, self._gains.max_speed_offset
            )

    @staticmethod
    def _hips(tau: float, swing: float, held, start, goal) -> np.ndarray:
        """The four hip offsets (SideOffsets' order) at phase τ: blending over a single
        support (`swing` ≠ 0), else held."""
        if swing != 0.0:
            return start + (goal - start) * smoothstep(tau)
        return np.array(held, dtype=float)

    def _fill_joint_offsets(self, out: np.ndarray, hips: np.ndarray, turn) -> None:
        left_x, right_x, left_y, right_y = hips
        (ls, rs), (lf, rf), (lt, rt) = self._sagittal, self._frontal, self._transverse
        out[ls], out[rs] = left_x, right_x
        # +y moves the swing sole to the left: abduct the left hip, adduct the right one
        out[lf], out[rf] = left_y, -right_y
        out[lt], out[rt] = turn

    def _blend(self, context, tau: float) -> np.ndarray:
        """The hip offsets at phase τ of the single support in progress."""
        start = self._vector(context, self._blend_from)
        goal = self._vector(context, self._blend_to)
        return start + (goal - start) * smoothstep(tau)

    # -------------------------------------------------------------- a return map's section
    @property
    def section_names(self) -> tuple[str, ...]:
        """The names of what `section_memory` returns, for this regulator's velocity measure."""
        return SECTION_MEMORY[self._gains.velocity_measure]

    def section_memory(self, context) -> np.ndarray:
        """What the regulator carries through a double support (see SECTION_MEMORY)."""
        memory = StepMemory(self._vector(context, self._memory))
        samples = memory.step_samples if self._by_step else memory.samples
        if memory.swing != 0.0 or samples == 0:
            raise ValueError("the regulator's section memory is defined in a double support")
        held = self._vector(context, self._held)
        if not self._by_step:
            return np.concatenate(
                [
                    held,
                    [memory.sum_vx / memory.samples, memory.sum_vy / memory.samples],
                    [memory.vx, memory.vy],
                ]
            )
        sums = [memory.sum_step_ux, memory.sum_step_uy, memory.sum_step_sin, memory.sum_step_cos]
        turn = law.wrap_angle(float(self.yaw_port.Eval(context)[0]) - memory.step_yaw0)
        return np.concatenate(
            [
                held,
                np.array(sums) / memory.step_samples,
                [turn, memory.vx, memory.vy, memory.last_step_vx, memory.last_step_vy],
            ]
        )

    def set_section_memory(self, context, values) -> np.ndarray:
        """Set the memory `section_memory` reads, and the double support's plan that holds
        the new offsets; returns those joint offsets (`joint_names` order), which the
        controller must hold too (VirtualConstraintController.set_joint_offsets). The pelvis
        yaw input must already be the restored state's: the step's lift-off yaw is set from
        it and the stored turn."""
        values = np.asarray(values, dtype=float)
        self.section_memory(context)  # the same checks
        mem = context.get_mutable_discrete_state(self._memory).get_mutable_value()
        memory = StepMemory(mem)
        held = values[:4]
        if self._by_step:
            n = memory.step_samples
            memory.sum_step_ux, memory.sum_step_uy = values[4:6] * n
            memory.sum_step_sin, memory.sum_step_cos = values[6:8] * n
            memory.step_yaw0 = float(self.yaw_port.Eval(context)[0]) - values[8]
            memory.vx, memory.vy = values[9:11]
            memory.last_step_vx, memory.last_step_vy = values[11:13]
        else:
            memory.sum_vx, memory.sum_vy = values[4:6] * memory.samples
            memory.vx, memory.vy = values[6:8]
        context.get_mutable_discrete_state(self._held).SetFromVector(held)
        offsets = np.zeros(self._n)
        self._fill_joint_offsets(offsets, held, self._vector(context, self._turn))
        plan = context.get_mutable_discrete_state(self._plan).get_mutable_value()
        plan[2:] = np.concatenate([offsets, offsets])
        return offsets

    # -------------------------------------------------------------- outputs
    def hip_offsets(self, context) -> SideOffsets:
        """The four hip offsets at the context's phase input (a copy)."""
        memory = StepMemory(self._vector(context, self._memory))
        return SideOffsets(
            self._hips(
                Phase(self.phase_port.Eval(context)).tau,
                memory.swing,
                self._vector(context, self._held),
                self._vector(context, self._blend_from),
                self._vector(context, self._blend_to),
            )
        )

    def _calc_offsets(self, context, output: BasicVector) -> None:
        """δq at the phase input's τ: the plan's blend when it is the phase's domain's plan,
        else where the last plan ended (what the controller holds until the next plan)."""
        phase = Phase(self.phase_port.Eval(context))
        plan = self._vector(context, self._plan)
        tau = phase.tau if plan_applies(plan, phase.domain, phase.steps) else phase.end_tau
        output.SetFromVector(plan_offsets(plan, tau))

    def _calc_info(self, context, output: BasicVector) -> None:
        memory = StepMemory(self._vector(context, self._memory))
        goal = SideOffsets(self._vector(context, self._blend_to))
        left = memory.swing >= 0
        info = RegulatorInfo(output.get_mutable_value())
        info.dq_x = goal.left_x if left else goal.right_x
        info.dq_y = goal.left_y if left else goal.right_y
        info.v_x, info.v_y = memory.vx, memory.vy
        info.psi_x, info.psi_y = memory.psi_x, memory.psi_y
        info.step = memory.step
        info.w_x, info.w_y = self.weight_norms(context)
        info.speed_offset = self._vector(context, self._speed)[0]
        info.e_x, info.e_y = memory.ref_x - memory.vx, memory.ref_y - memory.vy
