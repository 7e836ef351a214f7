"""How the device lands a step: touch, settle, load, measured from a run's logs.

The gaits plan a flat, on-time touchdown and a weight transfer inside the double support. The
simulated device touches early, on a corner, may bounce, and takes the weight only once the new
sole has settled. These pure functions measure that from a run's 1 ms logs (the run's phase,
sole normal forces, plant state and torques), so that a gait's double-support requirement can be
derived from the device's landing instead of from a speed error (docs/simulation.md, "Landing
and weight transfer").
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from exotools.constants import SIDES

#: a sole carries load when its normal force is above this share of the weight
TOUCH_SHARE = 0.02
#: a sole carries half the weight once it has for this long (s)
HOLD_S = 0.05
#: a stance sole is on an edge when it is tilted more than this from the ground (rad): with
#: corner points 0.12 m apart, one side lifted by 1 mm, four times the compression of a corner
#: point that carries a quarter of the weight on the device's 1e6 N/m ground
EDGE_TILT_RAD = np.deg2rad(0.5)


@dataclass(frozen=True)
class Landing:
    """One single support's end: when the swing sole first touched, settled and took half the
    weight, from its first touch (NaN: it did not within the next double support)."""

    first_touch_time: float
    first_touch_tau: float
    settle_s: float
    half_weight_s: float
    double_support_s: float


def _segments(domain: np.ndarray) -> list[tuple[int, int]]:
    """[start, end) sample ranges of constant domain."""
    change = np.nonzero(np.diff(domain) != 0)[0] + 1
    edges = np.concatenate([[0], change, [len(domain)]])
    return [(int(a), int(b)) for a, b in itertools.pairwise(edges)]


def landings(
    times: np.ndarray, phase: np.ndarray, normal_force: np.ndarray, weight: float
) -> list[Landing]:
    """Every completed landing of a run: a single support followed by a double support and the
    next single support (the landing sole's force columns in SIDES order)."""
    segs = _segments(phase[:, 0])
    out = []
    for (a, b), (c, d), (e, _) in zip(segs, segs[1:], segs[2:], strict=False):
        swing = phase[a, 3]
        if swing == 0 or phase[c, 3] != 0:
            continue
        side = 0 if swing > 0 else 1
        force = normal_force[:, side]
        loaded = force > TOUCH_SHARE * weight
        # the first touch: the first loaded sample in the single support's second half, or the
        # switch itself
        late = a + np.nonzero(phase[a:b, 1] >= 0.5)[0]
        touching = late[loaded[late]] if len(late) else late
        first = int(touching[0]) if len(touching) else c
        # settled: the last time the sole came onto the ground before the next lift-off
        ons = first + np.nonzero(loaded[first + 1 : e] & ~loaded[first : e - 1])[0] + 1
        settled = int(ons[-1]) if len(ons) else first
        settle = np.nan if not loaded[e - 1] else times[settled] - times[first]
        held = _held(times[first:e], force[first:e] >= 0.5 * weight)
        out.append(
            Landing(
                first_touch_time=float(times[first]),
                first_touch_tau=float(phase[first, 1]) if first < c else float(phase[c, 4]),
                settle_s=float(settle),
                half_weight_s=float(times[first + held] - times[first]) if held >= 0 else np.nan,
                double_support_s=float(times[d - 1] - times[c]) if d > c else 0.0,
            )
        )
    return out


def _held(times: np.ndarray, above: np.ndarray) -> int:
    """The first sample from which `above` holds for HOLD_S (−1: never): an impact's spike,
    the damper's force at the touchdown speed, is not carrying the weight."""
    start = None
    for k, up in enumerate(above):
        if not up:
            start = None
            continue
        if start is None:
            start = k
        if times[k] - times[start] >= HOLD_S - 1e-9:
            return start
    return -1


def unloaded_share(phase: np.ndarray, normal_force: np.ndarray, weight: float) -> float:
    """The share of double-support samples with a sole under TOUCH_SHARE of the weight."""
    ds = phase[:, 3] == 0
    if not np.any(ds):
        return np.nan
    return float(np.mean(np.min(normal_force[ds], axis=1) < TOUCH_SHARE * weight))


def edge_share(phase: np.ndarray, stance_tilt: np.ndarray) -> float:
    """The share of single-support samples whose stance sole is tilted beyond EDGE_TILT_RAD
    (`stance_tilt`: each sample's tilt of the left and right soles, rad)."""
    ss = phase[:, 3] != 0
    if not np.any(ss):
        return np.nan
    stance = np.where(phase[ss, 3] > 0, 1, 0)  # left swinging: the right sole stands
    return float(np.mean(stance_tilt[ss][np.arange(stance.size), stance] > EDGE_TILT_RAD))


def sole_up_vectors(plant, sole_bodies: dict[str, object], plant_state: np.ndarray) -> np.ndarray:
    """Each sample's world vertical in each sole's frame (samples x SIDES x 3): (0, 0, 1) on a
    flat sole; its x and y tell which edge the sole rocks on."""
    context = plant.CreateDefaultContext()
    nq = plant.num_positions()
    out = np.empty((len(plant_state), len(SIDES), 3))
    for k, x in enumerate(plant_state):
        plant.SetPositions(context, x[:nq])
        for j, side in enumerate(SIDES):
            out[k, j] = plant.EvalBodyPoseInWorld(context, sole_bodies[side]).rotation().row(2)
    return out


def sole_tilts(up: np.ndarray) -> np.ndarray:
    """Each sample's tilt (rad) of each sole's normal from the vertical, from `sole_up_vectors`."""
    return np.arccos(np.clip(up[..., 2], -1.0, 1.0))


def stance_edges(phase: np.ndarray, up: np.ndarray) -> dict[str, float]:
    """The share of single-support samples whose stance sole is tilted beyond EDGE_TILT_RAD,
    by the edge it rests on: the outer or inner side, the toe or the heel (the larger of the
    roll and pitch decides). A sole rolled onto its outer edge has the world's vertical leaning
    inward in its frame: -y for the left sole, +y for the right."""
    ss = phase[:, 3] != 0
    kinds = ("outer", "inner", "toe", "heel")
    if not np.any(ss):
        return dict.fromkeys(kinds, np.nan)
    stance = np.where(phase[ss, 3] > 0, 1, 0)  # left swinging: the right sole stands
    u = up[ss][np.arange(stance.size), stance]
    tilted = np.arccos(np.clip(u[:, 2], -1.0, 1.0)) > EDGE_TILT_RAD
    outward = np.where(stance == 0, -u[:, 1], u[:, 1])
    toe_down = -u[:, 0]
    side = np.abs(outward) >= np.abs(toe_down)
    return {
        "outer": float(np.mean(tilted & side & (outward > 0))),
        "inner": float(np.mean(tilted & side & (outward <= 0))),
        "toe": float(np.mean(tilted & ~side & (toe_down > 0))),
        "heel": float(np.mean(tilted & ~side & (toe_down <= 0))),
    }


def settle_time(
    times: np.ndarray, force: np.ndarray, target: float, band: float = 0.05
) -> tuple[float, float]:
    """From the first contact of a landing (force > 0) to the force staying within ±`band` of
    `target` for good, and the peak force over `target`."""
    touching = np.nonzero(force > 0.0)[0]
    if not len(touching):
        return np.nan, np.nan
    outside = np.nonzero(np.abs(force - target) > band * target)[0]
    if len(outside) and outside[-1] == len(force) - 1:
        return np.nan, float(np.max(force) / target)
    last = outside[-1] + 1 if len(outside) else touching[0]
    return float(times[last] - times[touching[0]]), float(np.max(force) / target)


def clearance_over_stance(
    model, data, q: np.ndarray, stance: tuple[int, np.ndarray], swing: tuple[int, np.ndarray]
) -> float:
    """The swing sole's lowest contact point's height over the stance sole's contact plane (m)
    in the Pinocchio configuration `q`: what the joints alone put between the soles, whatever
    the stance sole's own pose. `stance` and `swing` are (frame id, contact points (n, 3) in
    that frame)."""
    import pinocchio as pin

    pin.framesForwardKinematics(model, data, q)
    stance_pose = data.oMf[stance[0]]
    swing_pose = data.oMf[swing[0]]
    relative = stance_pose.actInv(swing_pose)
    points = swing[1] @ relative.rotation.T + relative.translation
    return float(points[:, 2].min() - stance[1][:, 2].mean())
