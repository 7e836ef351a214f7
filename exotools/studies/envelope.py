"""Monte-Carlo robustness envelopes: seeded random scenarios, each run with every regulator,
summarised as survival rates, tracking errors and envelope figures."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from exotools.atomic import atomic_write_text
from exotools.errors import ExotoolsError
from exotools.figure_files import save_figure
from exotools.typed_config import number, require

RANDOM_KEYS = {
    "cases",
    "seed",
    "regulators",
    "velocity",
    "patient_mass_kg",
    "patient_height_m",
    "pelvis_com_offset_m",
    "push_force_n",
    "push_direction_deg",
    "push_start_s",
    "push_duration_s",
}


#: the regulators a [random] table may name, and the most cases it may draw
REGULATORS = ("none", "lateral", "foot-placement", "adaptive")
DEFAULT_REGULATORS = ("none", "foot-placement", "adaptive")
MAX_RANDOM_CASES = 10_000


def _uniform(rng: np.random.Generator, spec, name: str) -> float:
    if isinstance(spec, (int, float)):
        return float(spec)
    return float(rng.uniform(float(spec[0]), float(spec[1])))


def _integer(table: dict, key: str, default: int, low: int, high: int, where: str) -> int:
    value = table.get(key, default)
    require(
        isinstance(value, int) and not isinstance(value, bool) and low <= value <= high,
        f"{where}: [random] {key} must be an integer in [{low}, {high}], not {value!r}",
    )
    return value


def check_random(table, where: str) -> None:
    """Refuse a [random] table that is not one table of known keys: an integer `cases` and
    `seed`, distinct known `regulators`, and each drawn key a finite number or [low, high]."""
    require(
        isinstance(table, dict), f"{where}: [random] must be one table, not {type(table).__name__}"
    )
    unknown = set(table) - RANDOM_KEYS
    require(not unknown, f"{where}: unknown [random] key {sorted(unknown)[0] if unknown else ''!r}")
    _integer(table, "cases", 0, 1, MAX_RANDOM_CASES, where)
    _integer(table, "seed", 0, 0, 2**32 - 1, where)
    regulators = table.get("regulators", list(DEFAULT_REGULATORS))
    require(
        isinstance(regulators, list)
        and regulators
        and all(isinstance(r, str) and r in REGULATORS for r in regulators)
        and len(set(regulators)) == len(regulators),
        f"{where}: [random] regulators must be distinct names of {list(REGULATORS)}, "
        f"not {regulators!r}",
    )
    for key in sorted(RANDOM_KEYS - {"cases", "seed", "regulators"}):
        if key not in table:
            continue
        spec, at = table[key], f"{where}: [random] {key}"
        values = spec if isinstance(spec, list) else [spec]
        require(
            (len(values) == 2 or not isinstance(spec, list)),
            f"{at} must be a number or [low, high], not {spec!r}",
        )
        bounds = [number(v, at) for v in values]
        require(bounds == sorted(bounds), f"{at}: low must not exceed high, not {spec!r}")


def random_cases(table: dict, where: str) -> list[dict]:
    """Cases from a `[random]` table: `cases` in all, each scenario with every regulator."""
    check_random(table, where)
    regulators = list(table.get("regulators", list(DEFAULT_REGULATORS)))
    total = int(table.get("cases", 0))
    if total < len(regulators) or total % len(regulators):
        raise ExotoolsError(
            f"{where}: [random] cases must be a multiple of the {len(regulators)} regulators"
        )
    rng = np.random.default_rng(int(table.get("seed", 0)))
    cases = []
    for k in range(total // len(regulators)):
        scenario = {
            "velocity": _uniform(rng, table.get("velocity", 0.15), "velocity"),
            "patient_mass_kg": round(
                _uniform(rng, table.get("patient_mass_kg", 60.0), "patient_mass_kg"), 2
            ),
            "patient_height_m": round(
                _uniform(rng, table.get("patient_height_m", 1.75), "patient_height_m"), 3
            ),
            "pelvis_com_offset_m": round(
                _uniform(rng, table.get("pelvis_com_offset_m", 0.0), "pelvis_com_offset_m"), 4
            ),
        }
        force = _uniform(rng, table.get("push_force_n", 0.0), "push_force_n")
        angle = math.radians(
            _uniform(rng, table.get("push_direction_deg", 0.0), "push_direction_deg")
        )
        start = _uniform(rng, table.get("push_start_s", 30.0), "push_start_s")
        duration = _uniform(rng, table.get("push_duration_s", 0.1), "push_duration_s")
        pushes = []
        if force > 0:
            pushes = [
                f"{start:.3f}:{duration:.3f}:{force * math.cos(angle):.2f},{force * math.sin(angle):.2f}"
            ]
        for regulator in regulators:
            cases.append(
                {
                    **scenario,
                    "regulator": regulator,
                    "pushes": pushes,
                    "seed": k,
                    "name": f"scenario {k:03d}, {regulator}",
                    "push_magnitude_n": round(force, 2),
                }
            )
    return cases


def aggregate(results: list[dict]) -> dict[str, dict]:
    """Per regulator: runs, survival rate, mean |steady-state error| of the survivors."""
    out: dict[str, dict] = {}
    for r in results:
        if not r["ok"]:
            continue
        reg = r["case"]["regulator"]
        entry = out.setdefault(reg, {"runs": 0, "survived": 0, "errors": []})
        entry["runs"] += 1
        if not r["summary"]["fell"]:
            entry["survived"] += 1
            error = r["summary"]["steady_state_error"]
            if math.isfinite(error):
                entry["errors"].append(abs(error))
    for entry in out.values():
        entry["survival_rate"] = (
            entry["survived"] / entry["runs"] if entry["runs"] else float("nan")
        )
        entry["mean_abs_error"] = (
            float(np.mean(entry["errors"])) if entry["errors"] else float("nan")
        )
    return out


def _panels(plt, n: int):
    """One row of n panels sharing their y axis."""
    return plt.subplots(
        1, n, figsize=(5 * n, 4.2), sharey=True, constrained_layout=True, squeeze=False
    )


def write_envelope(results: list[dict], out_dir: Path, title: str) -> list[str]:
    """envelope.md and two figures: survival over push × patient mass, error over mass × height;
    returns the figures' stems (none without a regulator's run)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    stats = aggregate(results)
    lines = [
        f"# {title}",
        "",
        "| regulator | runs | survived | survival rate | mean abs steady-state error of survivors [m/s] |",
        "|---|---|---|---|---|",
    ]
    for reg, e in stats.items():
        lines.append(
            f"| {reg} | {e['runs']} | {e['survived']} | {e['survival_rate']:.0%} | {e['mean_abs_error']:.4f} |"
        )
    atomic_write_text(out_dir / "envelope.md", "\n".join(lines) + "\n")
    regulators = list(stats)
    if not regulators:
        return []
    fig, axes = _panels(plt, len(regulators))
    for ax, reg in zip(axes[0], regulators, strict=True):
        rows = [r for r in results if r["ok"] and r["case"]["regulator"] == reg]
        for fell, marker, color in ((False, "o", "tab:green"), (True, "x", "tab:red")):
            pts = [
                (r["case"]["patient_mass_kg"], r["case"].get("push_magnitude_n", 0.0))
                for r in rows
                if r["summary"]["fell"] == fell
            ]
            if pts:
                ax.scatter(
                    *zip(*pts, strict=True),
                    marker=marker,
                    color=color,
                    label="fell" if fell else "walked",
                )
        ax.set(
            title=f"{reg}: {stats[reg]['survival_rate']:.0%} survived", xlabel="patient mass [kg]"
        )
    axes[0][0].set_ylabel("push magnitude [N]")
    axes[0][0].legend(fontsize=8)
    save_figure(fig, out_dir, "envelope_push")
    plt.close(fig)
    fig, axes = _panels(plt, len(regulators))
    walked = [r for r in results if r["ok"] and not r["summary"]["fell"]]
    errors = [abs(r["summary"]["steady_state_error"]) for r in walked]
    vmax = max([e for e in errors if math.isfinite(e)] or [0.01])  # one scale for every panel
    sc = None
    for ax, reg in zip(axes[0], regulators, strict=True):
        rows = [r for r in results if r["ok"] and r["case"]["regulator"] == reg]
        fell = [r for r in rows if r["summary"]["fell"]]
        ok = [r for r in rows if not r["summary"]["fell"]]
        if fell:
            ax.scatter(
                [r["case"]["patient_mass_kg"] for r in fell],
                [r["case"]["patient_height_m"] for r in fell],
                marker="x",
                color="0.6",
                label="fell",
            )
        if ok:
            sc = ax.scatter(
                [r["case"]["patient_mass_kg"] for r in ok],
                [r["case"]["patient_height_m"] for r in ok],
                c=[abs(r["summary"]["steady_state_error"]) for r in ok],
                cmap="viridis",
                vmin=0.0,
                vmax=vmax,
                edgecolors="k",
                linewidths=0.4,
                label="walked (colour: error)",
            )
        ax.set(title=f"{reg}: {len(ok)} of {len(rows)} walked", xlabel="patient mass [kg]")
    if sc is not None:
        fig.colorbar(sc, ax=axes[0].tolist(), label="|steady-state error| [m/s]")
    axes[0][0].legend(fontsize=8)
    axes[0][0].set_ylabel("patient height [m]")
    save_figure(fig, out_dir, "envelope_patient")
    plt.close(fig)
    return ["envelope_push", "envelope_patient"]
