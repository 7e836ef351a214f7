"""A study's figures (PNG and SVG, the paper's axes): velocity, running RMS error, the
estimator's errors and each case's outcome per seed."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from exotools.figure_files import save_figure
from exotools.studies.criteria import Criteria
from exotools.studies.study_file import Study
from exotools.studies.tables import case_figures, estimator_figures, groups


def _running_rms(target: float, v: np.ndarray) -> np.ndarray:
    errors = target - v
    return np.sqrt(np.cumsum(errors**2) / np.arange(1, len(errors) + 1))


def write_figures(
    study: Study, results: list[dict], out_dir: Path, criteria: Criteria
) -> list[str]:
    """The study's figures, PNG and SVG, with the paper's axes: per case, the mean over its
    seeds (a line) and their range (a band), each fall marked where it happened; returns
    their stems, which results.md lists as the folder's figures."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    for kind, stem in zip(study.figures, study.figure_stems, strict=True):
        if kind in ("estimator", "outcome"):
            draw = _estimator_figure if kind == "estimator" else _outcome_figure
            fig = draw(study, results, criteria, plt)
            save_figure(fig, out_dir, stem)
            plt.close(fig)
            continue
        fig, ax = plt.subplots(figsize=(10, 5.5), constrained_layout=True)
        draw_velocity_groups(ax, groups([r for r in results if r["ok"]]), kind)
        ylabel = (
            "running RMS forward-velocity error [m/s]"
            if kind == "rms"
            else "forward velocity, step average [m/s]"
        )
        ax.set(xlabel="t [s]", ylabel=ylabel, title=study.title)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
        save_figure(fig, out_dir, stem)
        plt.close(fig)
    return list(study.figure_stems)


def draw_velocity_groups(ax, grouped: dict[str, list[dict]], kind: str = "velocity") -> None:
    """On `ax`, per group of runs, the step velocity (or, `kind` "rms", its running RMS error)
    over time: the seeds' mean as a line, their range as a band, the target dashed and each
    fall a cross; the forward regulator's switch-on and the pushes marked once."""
    marked_on, marked_push = set(), set()
    for group, runs in grouped.items():
        target = runs[0]["case"]["velocity"]
        series = []
        for r in runs:
            t, v = np.asarray(r["t_step"]), np.asarray(r["v_step"])
            series.append((t, _running_rms(target, v) if kind == "rms" else v))
        falls = [r["summary"]["fell_at_s"] for r in runs if r["summary"]["fell"]]
        label = group + (f" ({len(runs)} seeds)" if len(runs) > 1 else "")
        if falls:
            label += f", fell {len(falls)}×"
        end = max((t[-1] for t, _ in series if len(t)), default=0.0)
        grid = np.arange(0.0, end, 0.25)
        stacked = np.array(
            [np.interp(grid, t, y, left=np.nan, right=np.nan) for t, y in series if len(t)]
        )
        if stacked.size:
            with warnings.catch_warnings():  # columns where every seed had fallen
                warnings.simplefilter("ignore", RuntimeWarning)
                mean = np.nanmean(stacked, axis=0)
                low, high = np.nanmin(stacked, axis=0), np.nanmax(stacked, axis=0)
            (line,) = ax.plot(grid, mean, "-", lw=1.5, label=label)
            if len(series) > 1:
                ax.fill_between(grid, low, high, color=line.get_color(), alpha=0.2, lw=0)
            if kind != "rms":
                ax.axhline(target, color=line.get_color(), ls="--", lw=0.8)
            for at in falls:
                y = np.interp(at, grid, mean) if np.isfinite(mean).any() else target
                ax.plot([at], [y], "x", color=line.get_color(), ms=9, mew=2)
        for r in runs:
            on = r["summary"].get("regulator_on_at_s")
            if on is not None and on not in marked_on:
                ax.axvline(on, color="tab:green", lw=1)
                marked_on.add(on)
            for push in r["summary"].get("pushes", []):
                span = (push["start_s"], push["start_s"] + push["duration_s"])
                if span not in marked_push:
                    ax.axvspan(*span, color="tab:red", alpha=0.15)
                    marked_push.add(span)
    if marked_on:
        ax.plot([], [], color="tab:green", lw=1, label="forward regulator on")
    if any(r["summary"]["fell"] for runs in grouped.values() for r in runs):
        ax.plot([], [], "kx", ms=9, mew=2, label="a fall")


def _estimator_figure(study: Study, results: list[dict], criteria: Criteria, plt):
    """Per case (x axis): the estimator's forward-velocity errors and the regulated speed's
    |steady-state error|, each seed a point, falls counted: where estimation stops being good
    enough for the regulators."""
    by_case = groups([r for r in results if r["ok"]])
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(10, 7), sharex=True, constrained_layout=True)
    for x, runs in enumerate(by_case.values()):
        f = estimator_figures(runs)
        for values, marker, color, label in (
            (f["step"], "o", "tab:blue", "step-averaged"),
            (f["rmse"], "s", "tab:orange", "instantaneous RMSE"),
        ):
            top.plot(
                [x] * len(values),
                values,
                marker,
                color=color,
                ms=5,
                alpha=0.8,
                label=label if x == 0 else None,
            )
        bottom.plot(
            [x] * len(f["error"]),
            f["error"],
            "o",
            color="tab:green",
            ms=5,
            label="|steady-state error|" if x == 0 else None,
        )
        fell = sum(r["summary"]["fell"] for r in runs)
        if fell:
            bottom.annotate(
                f"fell {fell}/{len(runs)}",
                (x, 1e-4),
                textcoords="offset points",
                xytext=(0, 6),
                ha="center",
                color="tab:red",
                fontsize=8,
            )
    for ax, band, text in (
        (top, 0.005, "0.005 (step-averaged bound)"),
        (bottom, criteria.band_m_s, f"{criteria.band_m_s:g} band"),
    ):
        ax.axhline(band, color="k", ls="--", lw=0.8, label=text)
        ax.set_yscale("log")  # errors are magnitudes; a zero would sit at the axis' floor
        ax.set_ylim(bottom=1e-4)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    top.set(ylabel="estimator forward-velocity error [m/s]", title=study.title)
    bottom.set(ylabel="regulated speed: |steady-state error| [m/s]")
    bottom.set_xticks(range(len(by_case)), list(by_case), rotation=20, ha="right", fontsize=8)
    return fig


def _spread_rows(y: float, n: int) -> np.ndarray:
    """n points' heights about row y, a little apart, so that equal values stay countable."""
    return y + 0.09 * (np.arange(n) - (n - 1) / 2)


def _row_note(ax, y: float, text: str, color: str) -> None:
    """A note at the right end of row y."""
    ax.annotate(
        text,
        (0.99, y),
        xycoords=("axes fraction", "data"),
        ha="right",
        va="center",
        color=color,
        fontsize=8,
    )


def _outcome_figure(study: Study, results: list[dict], criteria: Criteria, plt):
    """Per case (a row): each seed's steady-state error and settle time against the claims'
    band and settling time, and its falls: many cases over seeds at a glance,
    where their velocity traces would overlap."""
    by_case = groups([r for r in results if r["ok"]])
    fig, (left, right) = plt.subplots(
        1,
        2,
        figsize=(11, 1.6 + 0.42 * len(by_case)),
        sharey=True,
        constrained_layout=True,
        gridspec_kw={"width_ratios": (3, 2)},
    )
    widest = 0.012
    for y, runs in enumerate(by_case.values()):
        figures = [case_figures(r, criteria) for r in runs]
        walked = [f for f in figures if not f["fell"]]
        errors = [f["error"] for f in walked]
        widest = max([widest, *(abs(e) for e in errors)])
        left.plot(errors, _spread_rows(y, len(errors)), "o", color="tab:blue", ms=5, alpha=0.7)
        falls = sorted(f["fell_at"] for f in figures if f["fell"])
        if falls:
            times = ", ".join(f"{t:.1f}" for t in falls)
            _row_note(left, y, f"fell {len(falls)}/{len(runs)} at {times} s", "tab:red")
        if runs[0]["summary"].get("regulator_on_at_s") is None:
            continue  # no forward regulator: nothing settles
        settles = [f["settle"] for f in walked if f["settle"] is not None]
        right.plot(settles, _spread_rows(y, len(settles)), "o", color="tab:green", ms=5, alpha=0.7)
        never = len(walked) - len(settles)
        if never:
            _row_note(right, y, f"{never} never settled", "tab:orange")
    band = criteria.band_m_s
    left.axvspan(-band, band, color="tab:green", alpha=0.1, lw=0)
    left.annotate(
        f"±{band:g} m/s", (-band, 0.99), xycoords=("data", "axes fraction"), va="top", fontsize=8
    )
    left.axvline(0.0, color="k", lw=0.6)
    left.set_xlim(-2.2 * widest, 2.2 * widest)  # room on the right for the falls' text
    left.set_ylim(len(by_case) - 0.5, -0.7)  # top to bottom in the study's order
    left.set(xlabel="steady-state error, each seed that walked [m/s]", title=study.title)
    within = criteria.settle_within_s
    right.axvline(within, color="k", ls="--", lw=0.8)
    right.annotate(
        f" {within:g} s", (within, 0.99), xycoords=("data", "axes fraction"), va="top", fontsize=8
    )
    right.set(xlabel="settle time after switch-on, each seed [s]")
    right.set_xlim(left=0.0)
    left.set_yticks(range(len(by_case)), list(by_case), fontsize=8)
    return fig
