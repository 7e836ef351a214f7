"""A robot's gait requirements from its own landings, by the rules gait_opt/defaults.toml states
for the exoskeleton: the double support's lower bound, the centre-of-pressure margin and the
even weight transfer, each from the walks of a `gait landing` record that walked.

- The double support lasts at least twice the longest settle measured (the largest 95th
  percentile over the walks of the landing sole's time from its first touch to its last
  touchdown), rounded up to DOUBLE_SUPPORT_STEP_S: the even transfer asks the landing sole for
  half the weight at the double support's middle, and it cannot carry it before it has settled.
- The CoP is kept inside the sole's edges by the median over the walks of the stance ankle's
  sideways shift of the centre of pressure (its 95th percentile over the stance), rounded to
  MARGIN_STEP_M: what the device's ankle adds beyond the plan.
- The weight moves evenly over the double support when a landing sole bounces (a settle time
  above zero): a bouncing sole starts unloaded.

The record must come from the orbit (the walks the rules were stated on) and hold a walk that
walked. The rules take no speed error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from exotools.errors import ExotoolsError

#: the double support's lower bound is rounded up to this (s)
DOUBLE_SUPPORT_STEP_S = 0.05
#: the CoP margin is rounded to this (m)
MARGIN_STEP_M = 0.005
#: the sections and keys a requirements file may set, as gait_opt/defaults.toml names them
REQUIREMENT_KEYS = {
    "transcription": ("double_support_duration_s",),
    "contact": ("zmp_margin_m", "even_transfer"),
}


@dataclass(frozen=True)
class Requirement:
    """One gait option and the measurement it comes from."""

    section: str
    key: str
    value: float | bool | tuple[float, float]
    reason: str


def _number(value, where: str) -> float:
    ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or value < 0:
        raise ExotoolsError(f"{where} must be a finite number of at least 0, not {value!r}")
    return float(value)


def _round_up(x: float, step: float) -> float:
    return round(math.ceil(x / step - 1e-9) * step, 6)


def derive_requirements(record: dict, double_support_upper_s: float) -> list[Requirement]:
    """The three requirements from a landing record's walks that walked. The double support's
    upper bound is kept (`double_support_upper_s`, the library's), raised to the lower one if
    below it."""
    if record.get("start") != "orbit":
        raise ExotoolsError(
            f"the landing record starts from {record.get('start')!r}: the rules are stated on "
            "walks from the orbit (gait landing --start orbit)"
        )
    walks = [w for w in record.get("walks", []) if w.get("fell_at_s") is None]
    if not walks:
        raise ExotoolsError("no walk of the landing record walked: there is nothing to derive from")
    settles, shifts = [], []
    for w in walks:
        at = f"walk {w.get('velocity')!r} m/s seed {w.get('seed')!r}"
        settles.append(_number(w.get("settle_s_p95"), f"{at}: settle_s_p95"))
        shift = w.get("cop_shift_p95")
        frontal = shift.get("frontal_m") if isinstance(shift, dict) else None
        shifts.append(_number(frontal, f"{at}: cop_shift_p95.frontal_m"))
    settle = max(settles)
    lower = _round_up(2 * settle, DOUBLE_SUPPORT_STEP_S)
    upper = max(float(double_support_upper_s), lower)
    shift = float(np.median(shifts))
    margin = round(round(shift / MARGIN_STEP_M) * MARGIN_STEP_M, 6)
    n = len(walks)
    return [
        Requirement(
            "transcription",
            "double_support_duration_s",
            (lower, upper),
            f"at least twice the longest settle, {settle:.3f} s (95th percentile, {n} walks "
            f"that walked), rounded up to {DOUBLE_SUPPORT_STEP_S:g} s; "
            + (
                "the upper bound kept"
                if upper == float(double_support_upper_s)
                else f"the upper bound, {double_support_upper_s:g} s, raised to it"
            ),
        ),
        Requirement(
            "contact",
            "zmp_margin_m",
            margin,
            f"the stance ankle's sideways CoP shift, median {shift:.4f} m of its 95th "
            f"percentiles ({n} walks, {min(shifts):.4f}-{max(shifts):.4f}), rounded to "
            f"{MARGIN_STEP_M * 1e3:g} mm",
        ),
        Requirement(
            "contact",
            "even_transfer",
            settle > 0,
            f"a landing sole bounces (settles up to {settle:.3f} s after its first touch)"
            if settle > 0
            else "no landing sole bounces",
        ),
    ]


def unmet(requirements: list[Requirement], options: dict) -> list[str]:
    """The requirements a library's gait `options` do not meet, each as a sentence: a lower
    bound on the double support or a CoP margin above the one it was built with, or an even
    transfer it was built without. Meeting them all makes the library a consistent point of
    the rules: its own landings ask nothing it lacks."""
    missing = []
    for r in requirements:
        used = options[r.section][r.key]
        if r.key == "double_support_duration_s" and r.value[0] > used[0] + 1e-9:
            missing.append(
                f"a double support of at least {r.value[0]:g} s (built with {used[0]:g})"
            )
        elif r.key == "zmp_margin_m" and r.value > used + 1e-9:
            missing.append(f"a CoP margin of {r.value:g} m (built with {used:g})")
        elif r.key == "even_transfer" and r.value and not used:
            missing.append("the even weight transfer (built without it)")
    return missing


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, tuple):
        return "[" + ", ".join(f"{v:g}" for v in value) + "]"
    return f"{value:g}"


def requirements_toml(requirements: list[Requirement], source: str, record: dict) -> str:
    """A gait options file of the requirements, each with its reason, naming its record."""
    commit = (record.get("ran_with") or {}).get("commit", "unknown")
    lines = [
        f"# Gait requirements from the landings of {source} ({record.get('library')!r} on the",
        f"# {record.get('plant')!r} plant, from the orbit, commit {commit}), by the rules of",
        "# exotools/landing/requirements.py (`exotools gait requirements`). A gait options file.",
    ]
    for section in REQUIREMENT_KEYS:
        lines += ["", f"[{section}]"]
        for r in requirements:
            if r.section == section:
                lines += [f"# {r.reason}", f"{r.key} = {_toml_value(r.value)}"]
    return "\n".join(lines) + "\n"
