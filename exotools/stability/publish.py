"""Publish a library's stability records: results/stability/{stability.json, stability.md,
stability.png, library.json}.

    python -m exotools.stability.publish LIBRARY.json FOLDER

The records are the library's own (exotools gait stability wrote them); `library.json` is that
library, records and all, so that a loop not yet taken can be added to it (`gait stability
FOLDER/library.json`, on a copy) and the folder published again. The folder is written whole
and atomically, so a failed publish leaves the old one.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from exotools.errors import ExotoolsError
from exotools.stability.plot import loop_label, plot_stability

FILES = ("stability.json", "stability.md", "stability.png", "library.json")


def _short(commit: str) -> str:
    head, _, dirty = commit.partition("+")
    return head[:7] + (f"+{dirty}" if dirty else "")


def _cell(record: dict) -> str:
    if record["status"] == "falls":
        return f"fallen by {record['fell_at_s']:.1f} s"
    accuracy = record.get("accuracy")
    pm = "" if accuracy is None else f" ± {accuracy:.1e}"
    decay = record["decay"]["deviations"]
    ratio = f"; kick ratio {decay[1] / decay[0]:.1e}" if len(decay) > 1 else "; kick falls"
    from exotools.gait.stability_record import settled

    if settled(record):
        return f"{record['largest_modulus']:.1e}{pm}{ratio}"
    wander = f", wander {record['wander']:.1e}" if "wander" in record else ""
    return (
        f"wanders (residual {record['residual']:.1e}{wander}; at the point reached "
        f"{record['largest_modulus']:.1e}{pm}{ratio})"
    )


#: the perturbation sizes of the validation (the test's)
VALIDATION_SIZES = (3e-2, 1e-2, 3e-3, 1e-3, 3e-4)


def validation() -> dict:
    """The method on Drake's rimless wheel, whose multiplier is cos²(2α): the fixed point,
    the multiplier found, the accuracy claimed and the error."""
    import numpy as np

    from exotools.stability.reference_maps import RimlessWheelMap
    from exotools.stability.return_map import linearize

    wheel = RimlessWheelMap()
    result = linearize(
        wheel, np.array([1.1 * wheel.fixed_point]), VALIDATION_SIZES, newton_iterations=5
    )
    return {
        "system": "pydrake.examples.RimlessWheel (default parameters)",
        "alpha_rad": wheel.alpha,
        "exact_multiplier": wheel.multiplier,
        "multiplier": result.largest_modulus,
        "accuracy": result.accuracy,
        "error": abs(result.largest_modulus - wheel.multiplier),
        "perturbation": result.perturbation,
        "fixed_point_error": abs(result.fixed_point[0] - wheel.fixed_point),
        "checks": [[c.perturbation, c.largest_modulus] for c in result.checks],
    }


#: the roughness sweep: one section coordinate moved through SWEEP_SIZES at 0.10 m/s, on three
#: device variants, watching the next section's pelvis forward velocity
SWEEP_VELOCITY = 0.1
SWEEP_COORDINATE = "q_left_knee"
SWEEP_WATCHED = "pelvis_vx"
SWEEP_SIZES = tuple(round(h, 6) for h in (-3e-3, -2e-3, -1e-3, -5e-4, 0.0, 5e-4, 1e-3, 2e-3, 3e-3))
SWEEP_PLANTS = {
    "device": {},
    "device, rigid contact": {"contact": {"model": "rigid"}},
    "device, no Coulomb friction": {"joints": {"coulomb_friction": 0.0}},
}


def roughness_sweep(library_path: str) -> dict:
    """For each SWEEP_PLANTS variant: the next section's SWEEP_WATCHED minus its linear fit,
    as SWEEP_COORDINATE moves through SWEEP_SIZES (what a smooth map would keep near zero)."""
    import numpy as np

    from exotools.stability.walking_map import WalkingMap, WalkingMapSpec

    rows = {}
    for name, overrides in SWEEP_PLANTS.items():
        spec = WalkingMapSpec(library_path, SWEEP_VELOCITY, plant_overrides=overrides)
        loop = WalkingMap(spec)
        names = loop.coordinate_names
        k, j = names.index(SWEEP_COORDINATE), names.index(SWEEP_WATCHED)
        z0 = loop.reduced()
        watched = []
        for h in SWEEP_SIZES:
            z = z0.copy()
            z[k] += h
            watched.append(loop.stride(z)[j])
        fit = np.polyval(np.polyfit(SWEEP_SIZES, watched, 1), SWEEP_SIZES)
        rows[name] = [float(x) for x in np.asarray(watched) - fit]
    return rows


def sweep_table(rows: dict) -> str:
    """The sweep as markdown: one row per variant, the largest departure last."""
    head = " | ".join(f"{h:+g}" for h in SWEEP_SIZES)
    lines = [
        f"| {SWEEP_COORDINATE} + h: h = | {head} | largest |",
        "|---|" + "---|" * (len(SWEEP_SIZES) + 1),
    ]
    for name, values in rows.items():
        cells = " | ".join(f"{v:+.1e}" for v in values)
        lines.append(f"| {name} | {cells} | {max(abs(v) for v in values):.1e} |")
    return "\n".join(lines) + "\n"


def stability_table(library) -> str:
    """A markdown table: one row per gait, one column per closed loop."""
    loops = sorted({loop_label(r["loop"]) for g in library.gaits for r in g.stability})
    lines = [
        "| gait (m/s) | " + " | ".join(loops) + " |",
        "|---|" + "---|" * len(loops),
    ]
    for gait in library.gaits:
        by_loop = {loop_label(r["loop"]): r for r in gait.stability}
        cells = [_cell(by_loop[k]) if k in by_loop else "–" for k in loops]
        lines.append(f"| {gait.velocity:.3f} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_stability_folder(library_path: str, folder: str | Path) -> Path:
    """Write the records, their table and their figure into `folder`."""
    from exotools.atomic_folder import check_apart, check_replaceable, staging_folder, swap_in
    from exotools.gait.library import GaitLibrary

    check_apart([library_path], folder, "the stability folder")
    library = GaitLibrary.load(library_path)
    records = [
        {"velocity": g.velocity, "records": g.stability} for g in library.gaits if g.stability
    ]
    commits = sorted({_short(r["commit"]) for g in library.gaits for r in g.stability})
    table = stability_table(library)
    check = validation()
    validated = (
        "\n## Validation\n\n"
        f"The same code on {check['system']}: multiplier {check['multiplier']:.8f} against "
        f"cos²(2α) = {check['exact_multiplier']:.8f} (α = π/8), error {check['error']:.1e}, "
        f"accuracy claimed by the convergence check {check['accuracy']:.1e} (h = "
        f"{check['perturbation']:g}); the fixed point to {check['fixed_point_error']:.1e} rad/s "
        "of the closed form.\n"
    )
    roughness = "\n## Roughness of the device's map\n\n"
    if any(abs(v - SWEEP_VELOCITY) < 1e-9 for v in library.velocities):
        sweep = roughness_sweep(library_path)
        roughness += (
            f"At {SWEEP_VELOCITY:g} m/s, no regulator: the next section's {SWEEP_WATCHED} (m/s) "
            f"minus its straight-line fit, as {SWEEP_COORDINATE} moves by h (rad) from the fixed "
            "point. A smooth map keeps it at the curvature's size.\n\n" + sweep_table(sweep)
        )
    else:
        sweep = None
        roughness += f"Not swept: the library has no gait at {SWEEP_VELOCITY:g} m/s.\n"
    header = (
        "# Return-map stability of the library's gaits\n\n"
        f"Computed by `exotools gait stability` at {', '.join(commits)}. Each cell: the largest "
        "|multiplier| ± the convergence check's accuracy; the kick ratio is the deviation one "
        "stride after a 0.05 m/s forward-velocity kick at the fixed point, over the kick.\n\n"
    )

    check_replaceable(folder, FILES)
    staging = staging_folder(folder)
    (staging / "stability.json").write_text(
        json.dumps(
            {
                "format": "exotools.stability",
                "version": 1,
                "validation": check,
                "roughness_sweep": sweep and {"sizes": list(SWEEP_SIZES), "departures": sweep},
                "gaits": records,
            },
            indent=1,
        )
        + "\n"
    )
    (staging / "stability.md").write_text(header + table + validated + roughness)
    plot_stability(library, staging / "stability.png")
    (staging / "library.json").write_bytes(Path(library_path).read_bytes())
    swap_in(staging, folder)
    return Path(folder)


def main(argv: list[str] | None = None) -> int:
    """The command line: LIBRARY.json FOLDER."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    try:
        print(f"wrote {write_stability_folder(args[0], args[1])}")
    except ExotoolsError as e:  # one line, as the exotools command gives it
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
