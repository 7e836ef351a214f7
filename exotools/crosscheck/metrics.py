"""One set of measures for both simulators' logs (the arrays `jiminy_worker` and `drake_side`
write): the block's slip, a landing's onset, rebound and settle, and a walk's speed per cycle,
fall, sole slip and weight transfer. Pure numpy: both sides are judged by the same lines."""

from __future__ import annotations

import math

import numpy as np

from exotools.landing.measures import TOUCH_SHARE, settle_time
from exotools.simulation.closed_loop import has_fallen

#: a sole is loaded (its slip counts) above this share of the weight
LOADED_SHARE = 0.2
#: the block's slip is its mean speed over this last stretch
SLIP_WINDOW_S = 1.5


def slip_speed(run: dict) -> float:
    """The block's sideways speed (m/s) over the last SLIP_WINDOW_S, a line fit."""
    t, y = run["t"], run["base"][:, 1]
    window = t >= t[-1] - SLIP_WINDOW_S
    return float(np.polyfit(t[window], y[window], 1)[0])


def landing(run: dict, weight: float) -> dict:
    """A block's landing: the time from the first touch to carrying half the weight, the peak
    over the weight, how often the load drops back under TOUCH_SHARE after first carrying half
    (rebounds) and the time from the touch until it stays within 5 % of the weight."""
    t, load = run["t"], run["load"]
    touching = np.nonzero(load > TOUCH_SHARE * weight)[0]
    if not len(touching):
        return {
            "half_weight_s": math.nan,
            "peak_over_weight": 0.0,
            "rebounds": 0,
            "settle_s": math.nan,
        }
    first = touching[0]
    half = np.nonzero(load[first:] >= 0.5 * weight)[0]
    off = load[first:] < TOUCH_SHARE * weight
    rebounds = 0
    if len(half):
        after = off[half[0] :]
        rebounds = int(np.count_nonzero(after[1:] & ~after[:-1]))
    settle, peak = settle_time(t[first:] - t[first], np.where(off, 0.0, load[first:]), weight)
    return {
        "half_weight_s": float(t[first + half[0]] - t[first]) if len(half) else math.nan,
        "peak_over_weight": peak,
        "rebounds": rebounds,
        "settle_s": settle,
    }


def fell_at(run: dict) -> float | None:
    """The first time the closed loop's own fall rule (exotools.simulation.closed_loop) holds, or None."""
    base = run["base"]
    fallen = [has_fallen(row, base[0, 2]) for row in base]
    hits = np.nonzero(fallen)[0]
    return float(run["t"][hits[0]]) if len(hits) else None


def walk(run: dict, durations: list[float], weight: float) -> dict:
    """A clock-PD replay: the speed of each complete cycle before the fall, the fall, each
    stance's sole slip, and the weight transfer of each double support. `durations` are the
    gait's four domain durations (left single, double, right single, double)."""
    t, base, load = run["t"], run["base"], run["load"]
    period = float(sum(durations))
    fall = fell_at(run)
    end = fall if fall is not None else t[-1]
    complete = math.floor(end / period + 1e-6)  # the cycles the log holds to their end
    cycles = []
    for k in range(complete):
        i0, i1 = np.searchsorted(t, [k * period, (k + 1) * period - 1e-9])
        i1 = min(i1, len(t) - 1)
        cycles.append(float((base[i1, 0] - base[i0, 0]) / (t[i1] - t[i0])))
    upto = t <= end
    # slip: each stance (a run of samples with the sole loaded), its horizontal travel
    stances, speeds = [], []
    for side in range(2):
        loaded = upto & (load[:, side] > LOADED_SHARE * weight)
        speeds.append(np.linalg.norm(run["sole_velocity"][loaded, side, :2], axis=1))
        edges = np.diff(np.concatenate([[0], loaded.astype(int), [0]]))
        for start, stop in zip(np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0], strict=True):
            if t[stop - 1] - t[start] < 0.1:  # a touch, not a stance
                continue
            travel = (
                run["sole_position"][stop - 1, side, :2] - run["sole_position"][start, side, :2]
            )
            stances.append(float(np.linalg.norm(travel)))
    speeds = np.concatenate(speeds)
    # weight transfer: in each double support the leading sole's share at its end, the time it
    # takes to carry half, and the share of the double support with a sole under TOUCH_SHARE
    starts = np.cumsum([0.0, *durations])
    transfers, halves, unloaded = [], [], []
    for k in range(complete):
        for domain, leading in ((1, 1), (3, 0)):  # after the left single support the right leads
            a, b = k * period + starts[domain], k * period + starts[domain + 1]
            window = (t >= a) & (t < b)
            if not np.any(window):
                continue
            share = load[window, leading] / np.maximum(load[window].sum(axis=1), 1e-9)
            transfers.append(float(share[-1]))
            carried = np.nonzero(load[window, leading] >= 0.5 * weight)[0]
            halves.append(float(t[window][carried[0]] - a) if len(carried) else math.nan)
            unloaded.append(float(np.mean(load[window].min(axis=1) < TOUCH_SHARE * weight)))

    def median(values):
        finite = [v for v in values if np.isfinite(v)]
        return float(np.median(finite)) if finite else math.nan

    return {
        "fell_at_s": fall,
        "cycles": len(cycles),
        # the cycles after the first (the start off the orbit's knot); none for a fall within
        # the second cycle
        "speed_m_s": float(np.mean(cycles[1:])) if len(cycles) > 1 else math.nan,
        "cycle_speeds_m_s": cycles,
        "slip_per_stance_mm": 1000.0 * median(stances),
        "slip_speed_loaded_mm_s": 1000.0 * float(np.mean(speeds)) if len(speeds) else math.nan,
        "leading_share_at_double_support_end": median(transfers),
        "half_weight_s": median(halves),
        "never_half_loaded": int(sum(not np.isfinite(h) for h in halves)),
        "double_support_unloaded_share": median(unloaded),
    }
