"""A study's results.md: one row per run, one per case over its seeds, and the estimator's."""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from exotools.atomic import atomic_write_text
from exotools.errors import ExotoolsError
from exotools.provenance import relative_path
from exotools.studies.criteria import Criteria
from exotools.studies.study_file import Study


def groups(results: list[dict]) -> dict[str, list[dict]]:
    """Runs by case over seeds (the case's own name when it has no seeds)."""
    groups: dict[str, list[dict]] = {}
    for r in results:
        groups.setdefault(r["case"].get("group", r["case"]["name"]), []).append(r)
    return groups


def settle_time(
    t_step: np.ndarray, v_step: np.ndarray, target: float, after: float, band: float
) -> float | None:
    """Seconds after `after` until every later step velocity stays within `band` of target."""
    t_step, v_step = np.asarray(t_step), np.asarray(v_step)
    mask = t_step >= after
    if not np.any(mask):
        return None
    inside = np.abs(v_step[mask] - target) <= band
    if not inside[-1]:
        return None
    last_out = np.nonzero(~inside)[0]
    first = 0 if len(last_out) == 0 else last_out[-1] + 1
    return float(t_step[mask][first] - after)


def stride_averages(t_step: np.ndarray, v_step: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Means of consecutive step velocities (one stride, a left and a right step, which
    cancels the alternation of a two-step gait), each dated at its second step."""
    t_step, v_step = np.asarray(t_step, float), np.asarray(v_step, float)
    if len(v_step) < 2:
        return t_step[:0], v_step[:0]
    return t_step[1:], 0.5 * (v_step[1:] + v_step[:-1])


def stride_rms(t_step, v_step, target: float, after: float) -> float | None:
    """RMS of the stride averages' error after `after` (None without a stride there)."""
    t, v = stride_averages(t_step, v_step)
    errors = target - v[t >= after]
    return float(np.sqrt(np.mean(errors**2))) if len(errors) else None


def case_figures(r: dict, criteria: Criteria) -> dict:
    """What a results row shows for one run (settled: within the criteria's band); None where
    the figure does not apply."""
    s = r["summary"]
    on = s.get("regulator_on_at_s")  # None: no forward regulator in this case
    out = {"fell": s["fell"], "fell_at": s.get("fell_at_s"), "error": None, "rms": None}
    out["settle"] = None
    if s["fell"]:
        return out
    out["error"] = s["steady_state_error"]
    if on is not None:  # on stride averages, as the claims are judged
        out["rms"] = stride_rms(r["t_step"], r["v_step"], r["case"]["velocity"], on)
        out["settle"] = settle_time(
            *stride_averages(r["t_step"], r["v_step"]), r["case"]["velocity"], on, criteria.band_m_s
        )
    return out


def estimator_figures(runs: list[dict]) -> dict[str, list[float]]:
    """Per run of a case: the estimator's step-averaged and instantaneous forward-velocity
    errors, and the |steady-state error| of the runs that walked."""
    out: dict[str, list[float]] = {"step": [], "rmse": [], "error": []}
    for r in runs:
        s = r["summary"]
        if s.get("estimator_step_velocity_error") is not None:
            out["step"].append(abs(s["estimator_step_velocity_error"]))
        if s.get("estimator_velocity_rmse"):
            out["rmse"].append(s["estimator_velocity_rmse"]["forward"])
        if not s["fell"]:
            out["error"].append(abs(s["steady_state_error"]))
    return out


def _number(value, fmt: str) -> str:
    """`value` formatted, or "–" when there is none or it is not finite (a run shorter than a
    step has no stride average: its NaN printed as "+nan")."""
    if value is None or not np.isfinite(value):
        return "–"
    return format(value, fmt)


def _spread(values: list[float], fmt: str) -> str:
    """mean ± half the range over seeds ("–" when there is none)."""
    values = [v for v in values if v is not None and np.isfinite(v)]
    if not values:
        return "–"
    mean, half = float(np.mean(values)), (max(values) - min(values)) / 2
    return f"{mean:{fmt}} ± {half:{fmt.lstrip('+')}}" if len(values) > 1 else f"{mean:{fmt}}"


def _seeds_table(results: list[dict], criteria: Criteria) -> list[str]:
    """One row per case over its seeds: falls, and mean ± half-range of each figure over the
    runs that walked (never settled counts as a miss)."""
    groups: dict[str, list[dict]] = {}
    for r in results:
        if "group" in r["case"]:
            groups.setdefault(r["case"]["group"], []).append(r)
    if not groups:
        return []
    lines = [
        "",
        "## Over seeds",
        "",
        "Mean ± half the range over the seeds that walked; settle counts the seeds that settled.",
        "",
        "| case | seeds | fell | steady-state error [m/s] | RMS error after on [m/s] | "
        "settle [s] (settled/walked) |",
        "|---|---|---|---|---|---|",
    ]
    for name, runs in groups.items():
        done = [case_figures(r, criteria) for r in runs if r["ok"]]
        failed = len(runs) - len(done)
        walked = [f for f in done if not f["fell"]]
        fell = sum(f["fell"] for f in done)
        fell_text = f"{fell}" + (f" (+{failed} failed to run)" if failed else "")
        settles = [f["settle"] for f in walked if f["settle"] is not None]
        has_on = any(f["rms"] is not None for f in walked)
        settle_text = "–"
        if has_on:
            settle_text = f"{_spread(settles, '.1f')} ({len(settles)}/{len(walked)})"
        lines.append(
            f"| {name} | {len(runs)} | {fell_text} | "
            f"{_spread([f['error'] for f in walked], '+.4f')} | "
            f"{_spread([f['rms'] for f in walked if f['rms'] is not None], '.4f')} | "
            f"{settle_text} |"
        )
    return lines


def _servo_table(results: list[dict]) -> list[str]:
    """One row per case over its seeds: how well the joint servo tracked and how often a drive
    sat at its effort limit, over the runs that walked (the servo's own figures)."""
    ok = [r for r in results if r["ok"] and "joint_tracking_rms_worst_rad" in r["summary"]]
    if not ok:
        return []
    lines = [
        "",
        "## Servo",
        "",
        "Mean ± half the range over the seeds that walked: the joint-tracking RMS of q − q_d "
        "over every joint and of the worst joint, and the share of samples with a drive at its "
        "effort limit.",
        "",
        "| case | walked | tracking RMS [rad] | worst joint [rad] | at the effort limit [%] |",
        "|---|---|---|---|---|",
    ]
    for name, runs in groups(ok).items():
        walked = [r["summary"] for r in runs if not r["summary"]["fell"]]
        lines.append(
            f"| {name} | {len(walked)}/{len(runs)} | "
            f"{_spread([s['joint_tracking_rms_rad'] for s in walked], '.4f')} | "
            f"{_spread([s['joint_tracking_rms_worst_rad'] for s in walked], '.4f')} | "
            f"{_spread([100 * s['effort_saturation_fraction'] for s in walked], '.2f')} |"
        )
    return lines


#: the line of results.md that lists its folder's figures, which a report, a publish and the
#: reproduction page embed (and no other image a folder holds: one left by an older name)
FIGURES_LINE = "Figures: "
_FIGURE_LINK = re.compile(r"!\[([A-Za-z0-9][A-Za-z0-9._-]*)\]\(\1\.png\)")


def figures_line(stems: Sequence[str]) -> str:
    """The figures line for `stems`: an image link to each one's PNG, or "none"."""
    return FIGURES_LINE + (" ".join(f"![{s}]({s}.png)" for s in stems) or "none.")


def listed_figures(text: str) -> list[str] | None:
    """The figure stems a results.md lists, in order; None for a table written before the
    list (every figure of its folder is its own)."""
    for line in text.splitlines():
        if line.startswith(FIGURES_LINE):
            rest = line[len(FIGURES_LINE) :].strip()
            if rest == "none.":
                return []
            links = rest.split(" ")
            stems = [m.group(1) for m in map(_FIGURE_LINK.fullmatch, links) if m]
            if len(stems) != len(links):
                raise ValueError(f"a figures line that is not image links: {line[:200]!r}")
            return stems
    return None


def figure_files(folder: Path, text: str) -> list[Path]:
    """The PNGs of a study folder whose results.md is `text`: the ones it lists (each must be
    there), or, for a table written before the list, every PNG of the folder."""
    try:
        stems = listed_figures(text)
    except ValueError as e:
        raise ExotoolsError(f"{folder / 'results.md'}: {e}") from None
    if stems is None:
        return sorted(folder.glob("*.png"))
    missing = [s for s in stems if not (folder / f"{s}.png").is_file()]
    if missing:
        raise ExotoolsError(
            f"{folder / 'results.md'} lists the figure {missing[0]}.png, which {folder} lacks: "
            "`exotools study render` draws it again from results.json"
        )
    return [folder / f"{s}.png" for s in stems]


def write_results_table(
    study: Study,
    results: list[dict],
    out_dir: Path,
    criteria: Criteria,
    figures: Sequence[str] = (),
) -> None:
    """results.md: its figures, one row per run, and one per case over its seeds (settled:
    within the criteria's band)."""
    lines = [
        f"# {study.title}",
        "",
        f"Study file: `{relative_path(study.source)}`. Steady-state error: target minus the mean velocity over the "
        "last 10 steps. RMS error: of the stride averages (two consecutive steps) after the forward "
        "regulator switches on. Settle: seconds after it switches on until every later stride "
        f"average stays within {criteria.band_m_s:g} m/s. "
        "Runs that fell, and runs without a forward regulator, show no such figures (–).",
        "",
        figures_line(figures),
        "",
        "| case | fell | fell at [s] | steady-state error [m/s] | RMS error after on [m/s] | settle [s] |",
        "|---|---|---|---|---|---|",
    ]
    for r in results:
        name = r["case"]["name"]
        if not r["ok"]:
            lines.append(f"| {name} | run failed: {r['error']} | | | | |")
            continue
        f = case_figures(r, criteria)
        lines.append(
            f"| {name} | {'yes' if f['fell'] else 'no'} | "
            f"{_number(f['fell_at'], '.1f')} | {_number(f['error'], '+.4f')} | "
            f"{_number(f['rms'], '.4f')} | {_number(f['settle'], '.1f')} |"
        )
    lines += _seeds_table(results, criteria)
    lines += _servo_table(results)
    if "estimator" in study.figures:
        lines += [
            "",
            "## Estimator",
            "",
            "Mean ± half the range over the seeds of the estimator's forward-velocity error "
            "(step-averaged, and instantaneous RMSE) and of the regulated |steady-state error|.",
            "",
            "| case | step-averaged [m/s] | RMSE [m/s] | abs. steady-state error [m/s] |",
            "|---|---|---|---|",
        ]
        for name, runs in groups([r for r in results if r["ok"]]).items():
            f = estimator_figures(runs)
            lines.append(
                f"| {name} | {_spread(f['step'], '.4f')} | {_spread(f['rmse'], '.4f')} | "
                f"{_spread(f['error'], '.4f')} |"
            )
    atomic_write_text(out_dir / "results.md", "\n".join(lines) + "\n")
