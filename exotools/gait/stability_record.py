"""A gait's stability record in the library file: the return-map multipliers of one closed loop.

`exotools gait stability` computes them (exotools.stability); a gait holds one record per loop
(plant, profile, regulator, time step), under its "stability" list:

    {"loop": {"plant": "device", "plant_overrides": {}, "profile": "paper",
              "regulator": "none", "estimator": "ground-truth", "time_step_s": 0.001},
     "section": "mid double support after left touchdown",
     "status": "periodic" | "falls",
     "fell_at_s": (status "falls") the time from the gait's orbit of the first section crossing
                  at which the loop is seen fallen (or the first that did not come), or the
                  time limit of the stride after the warm-up when that stride fell,
     "why": (status "falls", optional) which return fell,
     "coordinates": n, "multipliers": [[re, im], ...] largest modulus first,
     "largest_modulus": ..., "accuracy": ..., "perturbation": ..., "residual": ...,
     "dropped_perturbations": [sizes at which a perturbed stride fell, left out of the check],
     "decay": {"coordinate": "pelvis_vx", "kick": 0.05, "deviations": [...]},
     "commit": "...",
     "plant_sha256": the SHA-256 of the plant's resolved settings (optional: older records
                     name their plant only)}

`decay` follows a kick at the fixed point stride by stride: |z_k − z*| after each stride.

A "falls" record has no multipliers: the loop leaves the orbit's neighbourhood before a
stride's map can be taken. A "periodic" record whose residual exceeds SETTLED_RESIDUAL walks
but did not settle on a period-one orbit (`settled`).
"""

from __future__ import annotations

import math

from exotools.errors import ExotoolsError

STATUSES = ("periodic", "falls")
LOOP_KEYS = {
    "plant": str,
    "plant_overrides": dict,
    "profile": str,
    "regulator": str,
    "estimator": str,
    "time_step_s": float,
}
#: the number fields of a periodic record, and their bounds
NUMBERS = {
    "largest_modulus": (0.0, 1e6),
    "accuracy": (0.0, 1e6),
    "perturbation": (0.0, 1.0),
    "residual": (0.0, 1e6),
}
MAX_COORDINATES = 1000
#: a "periodic" record whose |P(z) − z| exceeds this (scaled ∞-norm) did not settle on a
#: period-one orbit: a tenth of the smallest default perturbation size (1e-3), below which a
#: fixed point's error no longer moves the finite differences
SETTLED_RESIDUAL = 1e-4


def _number(record: dict, key: str, low: float, high: float, optional: bool = False) -> None:
    value = record.get(key)
    if value is None and optional:
        return
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ExotoolsError(f"'{key}' must be a finite number, got {value!r}")
    if not low <= value <= high:
        raise ExotoolsError(f"'{key}' = {value!r} is outside [{low:g}, {high:g}]")


def check_record(record) -> None:
    """Raise ExotoolsError unless `record` is a stability record (see the module docstring)."""
    if not isinstance(record, dict):
        raise ExotoolsError("a stability record is an object")
    loop = record.get("loop")
    if not isinstance(loop, dict) or set(loop) != set(LOOP_KEYS):
        raise ExotoolsError(f"'loop' must be an object with the keys {sorted(LOOP_KEYS)}")
    for key, kind in LOOP_KEYS.items():
        ok = isinstance(loop[key], kind) or (kind is float and isinstance(loop[key], int))
        if not ok or isinstance(loop[key], bool):
            raise ExotoolsError(f"'loop.{key}' must be a {kind.__name__}")
    _number(loop, "time_step_s", 1e-5, 1.0)
    for section, table in loop["plant_overrides"].items():
        if not isinstance(table, dict):
            raise ExotoolsError(
                f"'loop.plant_overrides.{section}' must be a table of the plant file's keys"
            )
        for key, value in table.items():
            if not isinstance(value, (int, float, str, dict)) or (
                isinstance(value, float) and not math.isfinite(value)
            ):
                raise ExotoolsError(
                    f"'loop.plant_overrides.{section}.{key}' must be a finite number, a string "
                    "or a table"
                )
    for key in ("section", "commit"):
        if not isinstance(record.get(key), str):
            raise ExotoolsError(f"'{key}' must be a string")
    digest = record.get("plant_sha256")  # records before it name their plant only
    if digest is not None and not (
        isinstance(digest, str)
        and len(digest) == 64
        and all(c in "0123456789abcdef" for c in digest)
    ):
        raise ExotoolsError("'plant_sha256' must be a SHA-256 in hex")
    status = record.get("status")
    if status not in STATUSES:
        raise ExotoolsError(f"'status' must be one of {list(STATUSES)}, got {status!r}")
    if status == "falls":
        _number(record, "fell_at_s", 0.0, 1e6)
        return
    coordinates = record.get("coordinates")
    if isinstance(coordinates, bool) or not isinstance(coordinates, int):
        raise ExotoolsError("'coordinates' must be an integer")
    if not 1 <= coordinates <= MAX_COORDINATES:
        raise ExotoolsError(f"'coordinates' must be in [1, {MAX_COORDINATES}]")
    multipliers = record.get("multipliers")
    if not isinstance(multipliers, list) or len(multipliers) != coordinates:
        raise ExotoolsError("'multipliers' must be a list of one [re, im] per coordinate")
    for pair in multipliers:
        if not (isinstance(pair, list) and len(pair) == 2):
            raise ExotoolsError("each multiplier is a pair [re, im]")
        for part in pair:
            if isinstance(part, bool) or not isinstance(part, (int, float)):
                raise ExotoolsError("a multiplier's parts must be numbers")
            if not math.isfinite(part):
                raise ExotoolsError("a multiplier's parts must be finite")
    for key, (low, high) in NUMBERS.items():
        _number(record, key, low, high, optional=key == "accuracy")
    dropped = record.get("dropped_perturbations")
    if not isinstance(dropped, list) or len(dropped) > 100:
        raise ExotoolsError("'dropped_perturbations' must be a list of sizes")
    for size in dropped:
        _number({"size": size}, "size", 0.0, 1.0)
    decay = record.get("decay")
    if not isinstance(decay, dict) or set(decay) != {"coordinate", "kick", "deviations"}:
        raise ExotoolsError("'decay' must be an object with coordinate, kick and deviations")
    if not isinstance(decay["coordinate"], str):
        raise ExotoolsError("'decay.coordinate' must be a string")
    _number(decay, "kick", -1e3, 1e3)
    deviations = decay["deviations"]
    if not isinstance(deviations, list) or not 1 <= len(deviations) <= 100:
        raise ExotoolsError("'decay.deviations' must be a list of 1 to 100 numbers")
    for k in range(len(deviations)):
        _number({"deviation": deviations[k]}, "deviation", 0.0, 1e6)
    if deviations[0] <= 0.0:  # the kick's own size, which the kick ratio is taken over
        raise ExotoolsError("'decay.deviations' must start with the kick's size, above 0")
    moduli = [math.hypot(*pair) for pair in multipliers]
    if abs(max(moduli) - record["largest_modulus"]) > 1e-9 * max(1.0, max(moduli)):
        raise ExotoolsError("'largest_modulus' is not the largest multiplier's modulus")


def same_loop(a: dict, b: dict) -> bool:
    """Whether two records are of the same closed loop (a new one replaces the old)."""
    return a["loop"] == b["loop"]


def settled(record: dict) -> bool:
    """Whether a periodic record's loop settled on its fixed point (residual ≤ SETTLED_RESIDUAL):
    otherwise its multipliers are the Jacobian's where the warm-up and Newton left it."""
    return record["status"] == "periodic" and record["residual"] <= SETTLED_RESIDUAL
