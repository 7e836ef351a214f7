"""A gait library's stability records: each gait's walking return map, linearized.

For each gait and closed loop (exotools.stability.walking_map): warm up from the gait's orbit
to the section, take the fixed point and the multipliers there (exotools.stability.return_map),
and write one record (exotools.gait.stability_record). The strides of one linearization are
independent, so they run as cases of the executor (local processes or Dask).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from exotools.errors import ExotoolsError
from exotools.executor import ExecutorChoice, run_all
from exotools.gait.stability_record import SETTLED_RESIDUAL
from exotools.stability.return_map import Linearization, ReturnFellError, linearize
from exotools.stability.walking_map import (
    MAX_PERIODS_PER_STRIDE,
    LoopFellError,
    SectionState,
    WalkingMap,
    WalkingMapSpec,
)

SECTION = "mid double support after left touchdown"
#: the decay check: this forward-velocity kick (m/s) at the fixed point, followed stride by
#: stride, against the largest multiplier's prediction
DECAY_KICK_M_S = 0.05
DECAY_STRIDES = 5
#: a loop that walks without settling: its wander is the spread of this many iterates
WANDER_STRIDES = 6
#: strides per case: enough to amortize building the loop in a worker (about 1 s)
STRIDES_PER_CASE = 12


@dataclass(frozen=True)
class StabilityOptions:
    """How a library's return maps are taken (defaults: the convergence check's choice,
    docs/stability.md)."""

    plant: str = "device"
    plant_overrides: dict = field(default_factory=dict)
    regulator: str = "none"
    time_step_s: float = 1e-3
    perturbations: tuple[float, ...] = (1e-2, 3e-3, 1e-3)
    warmup_strides: int = 4
    newton_iterations: int = 1
    tolerance: float = 1e-6


def plant_sha256(plant: str, overrides: dict) -> str:
    """The SHA-256 of the simulated device's resolved settings: what "device" meant when a record
    was taken (models/plant.toml may change after it)."""
    import hashlib
    import json

    from exotools.simulation.plant_config import load_plant
    from exotools.typed_config import as_table

    table = as_table(load_plant(plant, overrides))
    return hashlib.sha256(json.dumps(table, sort_keys=True).encode()).hexdigest()


def _strides(spec: WalkingMapSpec, section: SectionState, start: int, states: np.ndarray):
    """One executor case: the images of `states` (rows from `start` of a batch)."""
    loop = WalkingMap(spec, section)
    return start, loop(states)


class ParallelWalkingMap:
    """A gait's batch map whose strides run as executor cases of STRIDES_PER_CASE strides:
    each case builds the loop once and starts every stride from the same section state."""

    def __init__(self, loop: WalkingMap, choice: ExecutorChoice):
        """The loop (already at its section) and where its strides run."""
        self.loop, self.choice = loop, choice

    def __call__(self, states: np.ndarray) -> np.ndarray:
        """The images of `states`, in order."""
        local = self.choice.jobs <= 1 and not (self.choice.scheduler or self.choice.dask_local)
        if local or len(states) <= 2:  # a residual's stride is not worth a worker's start
            images = self.loop(states)
        else:
            calls = [
                (self.loop.spec, self.loop.section, k, states[k : k + STRIDES_PER_CASE])
                for k in range(0, len(states), STRIDES_PER_CASE)
            ]
            images = np.empty_like(states)
            for start, part in run_all(self.choice, _strides, calls):
                images[start : start + len(part)] = part
        return images


def linearize_gait(
    library: str,
    velocity: float,
    options: StabilityOptions,
    choice: ExecutorChoice,
) -> tuple[dict, Linearization | None]:
    """The stability record of one gait (and its linearization, None when it falls)."""
    from exotools.provenance import commit_id

    spec = WalkingMapSpec(
        library,
        velocity,
        plant=options.plant,
        plant_overrides=options.plant_overrides,
        regulator=options.regulator,
        time_step_s=options.time_step_s,
        warmup_strides=options.warmup_strides,
    )
    record = {
        "loop": {
            "plant": options.plant,
            "plant_overrides": options.plant_overrides,
            "profile": "paper",
            "regulator": options.regulator,
            "estimator": "ground-truth",
            "time_step_s": options.time_step_s,
        },
        "section": SECTION,
        "commit": commit_id(),
        "plant_sha256": plant_sha256(options.plant, options.plant_overrides),
    }
    try:
        loop = WalkingMap(spec)
    except LoopFellError as e:
        return {**record, "status": "falls", "fell_at_s": round(e.at_s, 3)}, None
    step = ParallelWalkingMap(loop, choice)
    try:
        result = linearize(
            step,
            loop.reduced(),
            options.perturbations,
            scales=loop.scales,
            newton_iterations=options.newton_iterations,
            tolerance=options.tolerance,
        )
    except ReturnFellError as e:
        # the stride from the warmed-up section (or every perturbed one) fell: no orbit there;
        # the fall came before a stride's time limit from the section
        at = round(loop.section.time + MAX_PERIODS_PER_STRIDE * loop.period + 1.0, 3)
        return {**record, "status": "falls", "fell_at_s": at, "why": str(e)}, None
    except ExotoolsError as e:
        raise ExotoolsError(f"{velocity:g} m/s: {e}") from None
    settled = result.residual <= SETTLED_RESIDUAL
    record.update(
        decay=decay_check(loop, result.fixed_point),
        status="periodic" if settled else "wanders",
        coordinates=len(result.fixed_point),
        multipliers=[[float(m.real), float(m.imag)] for m in result.multipliers],
        largest_modulus=result.largest_modulus,
        accuracy=result.accuracy,
        perturbation=result.perturbation,
        dropped_perturbations=list(result.dropped),
        residual=result.residual,
        **({} if settled else {"wander": wander(loop, result.fixed_point)}),
    )
    return record, result


def wander(loop: WalkingMap, start: np.ndarray) -> float:
    """The spread of WANDER_STRIDES return-map iterates from `start` (with it): the largest
    max − min over the coordinates, scaled as the perturbations are. Iterates stop at a
    fall."""
    iterates = [start]
    for _ in range(WANDER_STRIDES):
        z = loop.stride(iterates[-1])
        if not np.all(np.isfinite(z)):
            break
        iterates.append(z)
    spread = np.ptp(np.array(iterates), axis=0) / loop.scales
    return float(np.max(spread))


def decay_check(loop: WalkingMap, fixed_point: np.ndarray) -> dict:
    """A kick to the pelvis's forward velocity at the fixed point, followed for DECAY_STRIDES
    strides: the deviation |z_k − z*| (∞-norm, scaled coordinates) after each. Its ratios
    test the largest multiplier's prediction on a perturbation far larger than the
    finite differences'."""
    k = loop.coordinate_names.index("pelvis_vx")
    scales = loop.scales
    z = fixed_point.copy()
    z[k] += DECAY_KICK_M_S
    deviations = [float(np.max(np.abs(z - fixed_point) / scales))]
    for _ in range(DECAY_STRIDES):
        z = loop.stride(z)
        if not np.all(np.isfinite(z)):
            break  # it fell: the list ends there
        deviations.append(float(np.max(np.abs(z - fixed_point) / scales)))
    return {"coordinate": "pelvis_vx", "kick": DECAY_KICK_M_S, "deviations": deviations}
