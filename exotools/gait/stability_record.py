"""A gait's stability record in the library file: the return-map multipliers of one closed loop.

`exotools gait stability` computes them (exotools.stability); a gait holds one record per loop
(plant, profile, regulator, time step), under its "stability" list:

    {"loop": {"plant": "device", "plant_overrides": {}, "profile": "paper",
              "regulator": "none", "estimator": "ground-truth", "time_step_s": 0.001},
     "section": "mid double support after left touchdown",
     "status": "periodic" | "wanders" | "falls",
     "fell_at_s": (status "falls") the time from the gait's orbit of the first section crossing
                  at which the loop is seen fallen (or the first that did not come), or the
                  time limit of the stride after the warm-up when that stride fell,
     "why": (status "falls", optional) which return fell,
     "coordinates": n, "multipliers": [[re, im], ...] largest modulus first,
     "largest_modulus": ..., "accuracy": ..., "perturbation": ..., "residual": ...,
     "wander": (status "wanders") the spread of the return map's iterates from the point
               the warm-up and Newton reached: max over coordinates of max − min (scaled),
     "dropped_perturbations": [sizes at which a perturbed stride fell, left out of the check],
     "decay": {"coordinate": "pelvis_vx", "kick": 0.05, "deviations": [...]},
     "commit": "...",
     "plant_sha256": the SHA-256 of the plant's resolved settings (optional: older records
                     name their plant only)}

`decay` follows a kick at the fixed point stride by stride: |z_k − z*| after each stride.

A "falls" record has no multipliers: the loop leaves the orbit's neighbourhood before a
stride's map can be taken. A "periodic" record has settled on a fixed point (residual at most
SETTLED_RESIDUAL); a loop that walks without settling is "wanders", with the multipliers of the
point reached and its wander. Files written before that status existed call such a record
"periodic"; `orbit_status` reads them by their residual.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated, Literal

from exotools.errors import ExotoolsError
from exotools.typed_config import Range, build, require

MAX_COORDINATES = 1000
#: a "periodic" record whose |P(z) − z| exceeds this (scaled ∞-norm) did not settle on a
#: period-one orbit: a tenth of the smallest default perturbation size (1e-3), below which a
#: fixed point's error no longer moves the finite differences
SETTLED_RESIDUAL = 1e-4

_Size = Annotated[float, Range(0.0, 1.0)]
_Measure = Annotated[float, Range(0.0, 1e6)]


def _override_values(table: dict, where: str) -> None:
    """A plant override is a finite number, a string or a table of those."""
    for key, value in table.items():
        at = f"{where}.{key}"
        if isinstance(value, dict):
            _override_values(value, at)
            continue
        number = isinstance(value, int | float) and not isinstance(value, bool)
        require(
            (number and math.isfinite(value)) or isinstance(value, str),
            f"{at} must be a finite number, a string or a table",
        )


@dataclass(frozen=True)
class Loop:
    """The closed loop a record is of."""

    plant: str
    plant_overrides: dict[str, dict]
    profile: str
    regulator: str
    estimator: str
    time_step_s: Annotated[float, Range(1e-5, 1.0, unit="s")]

    def check(self, where: str) -> None:
        """Each override section is a table of the plant file's keys."""
        _override_values(self.plant_overrides, f"{where}.plant_overrides")


@dataclass(frozen=True)
class Decay:
    """A kick at the fixed point followed stride by stride."""

    coordinate: str
    kick: Annotated[float, Range(-1e3, 1e3)]
    deviations: tuple[_Measure, ...]

    def check(self, where: str) -> None:
        """1 to 100 strides, starting from the kick's own size, above 0 (the kick ratio is
        taken over it)."""
        require(1 <= len(self.deviations) <= 100, f"{where}.deviations must hold 1 to 100 numbers")
        require(
            self.deviations[0] > 0.0, f"{where}.deviations must start with the kick's size, above 0"
        )


@dataclass(frozen=True)
class StabilityRecord:
    """One record, typed (see the module docstring). The fields of the other status are absent."""

    loop: Loop
    section: str
    status: Literal["periodic", "wanders", "falls"]
    commit: str
    plant_sha256: str | None = None
    fell_at_s: Annotated[float, Range(0.0, 1e6, unit="s")] | None = None
    why: str | None = None
    coordinates: int | None = None
    multipliers: tuple[tuple[float, float], ...] | None = None
    largest_modulus: _Measure | None = None
    accuracy: _Measure | None = None
    perturbation: _Size | None = None
    residual: _Measure | None = None
    dropped_perturbations: tuple[_Size, ...] | None = None
    decay: Decay | None = None
    wander: _Measure | None = None

    def check(self, where: str) -> None:
        """A SHA-256 in hex; a falls record has its time; a periodic one its multipliers, one
        per coordinate, the largest modulus theirs, and its decay."""
        digest = self.plant_sha256
        require(
            digest is None or (len(digest) == 64 and all(c in "0123456789abcdef" for c in digest)),
            "plant_sha256 must be a SHA-256 in hex",
        )
        if self.status == "falls":
            require(self.fell_at_s is not None, "missing key 'fell_at_s'")
            return
        for key in ("coordinates", "multipliers", "largest_modulus", "perturbation", "residual",
                    "dropped_perturbations", "decay"):  # fmt: skip
            require(getattr(self, key) is not None, f"missing key {key!r}")
        if self.status == "wanders":
            require(self.wander is not None, "missing key 'wander'")
            require(
                self.residual > SETTLED_RESIDUAL,
                f"a 'wanders' record's residual exceeds {SETTLED_RESIDUAL:g} (else it settled)",
            )
        require(
            1 <= self.coordinates <= MAX_COORDINATES,
            f"coordinates must be in [1, {MAX_COORDINATES}]",
        )
        require(
            len(self.multipliers) == self.coordinates,
            "multipliers must hold one [re, im] per coordinate",
        )
        require(len(self.dropped_perturbations) <= 100, "dropped_perturbations: at most 100")
        largest = max(math.hypot(*pair) for pair in self.multipliers)
        require(
            abs(largest - self.largest_modulus) <= 1e-9 * max(1.0, largest),
            "largest_modulus is not the largest multiplier's modulus",
        )


def check_record(record) -> None:
    """Raise ExotoolsError unless `record` is a stability record (see the module docstring)."""
    try:
        build(StabilityRecord, record, defaults=True)
    except ExotoolsError as e:
        raise ExotoolsError(f"stability record: {e}") from None


def same_loop(a: dict, b: dict) -> bool:
    """Whether two records are of the same closed loop (a new one replaces the old)."""
    return a["loop"] == b["loop"]


def orbit_status(record: dict) -> str:
    """ "periodic" (settled on a fixed point: residual ≤ SETTLED_RESIDUAL), "wanders" (walks
    without settling: its multipliers are the Jacobian's where the warm-up and Newton left it)
    or "falls"; an older file's unsettled "periodic" record is "wanders"."""
    if record["status"] == "periodic" and record["residual"] > SETTLED_RESIDUAL:
        return "wanders"
    return record["status"]


def settled(record: dict) -> bool:
    """Whether a record's loop settled on its fixed point (orbit_status "periodic")."""
    return orbit_status(record) == "periodic"
