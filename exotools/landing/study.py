"""The `gait landing` study: every gait walked on the simulated device and its landings
measured (exotools.landing.probe), with the ground's own drop test; its record
(results.json, format "exotools.landing"), its Markdown page and its figure."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from exotools.errors import ExotoolsError
from exotools.executor import ExecutorChoice, run_all
from exotools.gait.library import GaitLibrary
from exotools.simulation.plant_config import PlantConfig

FORMAT = "exotools.landing"
#: the files a landing study writes into its folder
LANDING_FILES = frozenset({"results.json", "results.md", "loads.png"})


@dataclass(frozen=True)
class LandingStudy:
    """What a landing study walks, every input checked (exotools.cli.gait_landing_cmd)."""

    library_path: str
    library: GaitLibrary
    velocities: list[float]
    seeds: list[int]
    duration_s: float
    start: str  # "orbit" or "rest"
    plant_name: str
    plant: PlantConfig
    variant: dict  # scenario keys of the simulated model and pushes

    def walks(self) -> list[tuple]:
        """One probe walk's arguments per velocity and seed, in that order."""
        return [
            (self.library_path, v, s, self.duration_s, self.start, self.plant_name, self.variant)
            for v in self.velocities
            for s in self.seeds
        ]


def checked_variant(library: str, velocity: float, duration_s: float, variant: dict) -> dict:
    """`variant` (scenario keys of the model and pushes), checked as `exotools simulate` checks
    them: a scenario of the first walk, resolved (its model built)."""
    from exotools.simulation.scenario import resolve, scenario_from_table

    table = {"library": library, "velocity": velocity, "duration_s": duration_s}
    resolve(scenario_from_table({**table, **variant}, "the variant"))
    return variant


def _walk(library, velocity, seed, duration, start, plant, variant) -> dict:
    from exotools.landing.probe import probe_walk
    from exotools.simulation.scenario import Scenario

    scenario = Scenario(
        library=library,
        velocity=velocity,
        start=start,
        regulator="lateral",
        estimator="ground-truth",
        duration_s=duration,
        seed=seed,
        plant=plant,
        **variant,
    )
    try:
        return probe_walk(scenario, warmup_steps=1 if start == "orbit" else 6)
    except ValueError as e:
        return {"velocity": velocity, "seed": seed, "error": str(e)}


def _lost_walk(library, velocity, seed, *_) -> dict:
    """The record of a walk whose worker process died (killed, out of memory)."""
    return {"velocity": velocity, "seed": seed, "error": "its worker process died"}


def run_landing_study(study: LandingStudy, executor: ExecutorChoice, progress=None) -> dict:
    """Walk every gait and seed, drop the weight on one sole; the study's record.

    `progress` wraps the walks' iterator as they complete (e.g. tqdm). The walks are stored
    in the study's order; only the first seed's keep their loads trace (one stride per speed
    is enough for the figure)."""
    from exotools.gait.library_model import library_model
    from exotools.landing.probe import ground_landing
    from exotools.provenance import commit_id, relative_path, versions

    own = library_model(study.library)
    speed = float(study.library.options["swing"]["max_impact_speed_m_s"])
    ground = ground_landing(
        study.plant, own.mass_kg, own.sole_half_length, own.sole_half_width, own.friction, speed
    )
    calls = study.walks()
    done = run_all(executor, _walk, calls, on_lost=_lost_walk)
    order = {(c[1], c[2]): i for i, c in enumerate(calls)}  # as they complete, then in order
    walks = sorted(
        progress(done, len(calls)) if progress else done,
        key=lambda w: order[(w["velocity"], w["seed"])],
    )
    for walk in walks:
        if walk.get("seed") != study.seeds[0]:
            walk.pop("trace", None)
    variant = study.variant
    return {
        "format": FORMAT,
        "version": 1,
        "ran_with": {"commit": commit_id(), "versions": versions()},
        "library": relative_path(study.library_path),
        "library_content_sha256": study.library.content_sha256(),
        "plant": study.plant_name,
        "start": study.start,
        "duration_s": study.duration_s,
        "variant": {k: list(v) if isinstance(v, tuple) else v for k, v in variant.items()},
        "weight_n": own.weight_n,
        "ground": ground,
        "walks": walks,
    }


def write_landing_folder(
    record: dict, out: Path, figure_velocity: float, beside: dict | None = None
) -> None:
    """results.json, results.md and loads.png (beside another record's loads, if given)."""
    from exotools.atomic import atomic_write_text
    from exotools.landing.probe import plot_loads
    from exotools.provenance import strict_json

    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "results.json", strict_json(record))
    atomic_write_text(out / "results.md", landing_table(record))
    panels = [(f"this library ({record['library']})", record)]
    if beside is not None:
        panels.insert(0, (f"beside ({beside['library']})", beside))
    plot_loads(panels, figure_velocity, out / "loads.png")


def written_by_landing(entry: Path) -> bool:
    """Whether `entry` of an --out folder is one an earlier `gait landing` wrote."""
    from exotools.safe_read import read_regular

    if entry.is_symlink() or not entry.is_file() or entry.name not in LANDING_FILES:
        return False
    try:
        head = read_regular(entry, 64 << 20, "landing file", follow_symlinks=False)
    except ExotoolsError:
        return False
    if entry.name == "results.json":
        return f'"format": "{FORMAT}"'.encode() in head
    if entry.name == "results.md":
        return head.startswith(b"# ")
    return head.startswith(b"\x89PNG")


def read_landing_record(path: str, where: str) -> dict:
    """A `gait landing` results.json, read bounded and checked (:func:`is_landing_record`);
    anything else is one error naming `where`."""
    import json

    from exotools.safe_read import read_regular

    try:
        record = json.loads(read_regular(path, 256 << 20, where))
    except (ValueError, RecursionError):
        record = None
    if not is_landing_record(record):
        raise ExotoolsError(f"{where}: not a landing results file")
    return record


def is_landing_record(record) -> bool:
    """Whether `record` is a `gait landing` results.json as loads.png reads it."""

    def numbers(values) -> bool:
        return isinstance(values, list) and all(
            isinstance(x, int | float) and not isinstance(x, bool) for x in values
        )

    if not (
        isinstance(record, dict)
        and record.get("format") == FORMAT
        and isinstance(record.get("library"), str)
        and isinstance(record.get("walks"), list)
    ):
        return False
    for walk in record["walks"]:
        if not isinstance(walk, dict) or not numbers([walk.get("velocity")]):
            return False
        trace = walk.get("trace")
        if trace is None:
            continue
        if not (
            isinstance(trace, dict)
            and all(numbers(trace.get(k)) for k in ("t", "domain", "left", "right"))
            and len({len(trace[k]) for k in ("t", "domain", "left", "right")}) == 1
            and numbers([walk.get("planned_double_support_s")])
            and (walk.get("fell_at_s") is None or numbers([walk.get("fell_at_s")]))
        ):
            return False
    return True


def landing_table(record: dict) -> str:
    """The results as a Markdown page."""
    from exotools.landing.probe import BEFORE_FALL_S

    def cell(x, fmt="{:.3f}") -> str:
        return "—" if x is None or (isinstance(x, float) and x != x) else fmt.format(x)

    g = record["ground"]
    variant = ", ".join(f"{k} {v}" for k, v in record.get("variant", {}).items())
    lines = [
        f"# Landings on the device ({record['plant']}, from the {record['start']}, "
        f"lateral regulator, ground truth, {record['duration_s']:g} s"
        f"{', ' + variant if variant else ''})",
        "",
        f"Library `{record['library']}`. The ground alone: {g['mass_kg']:.1f} kg on one sole at "
        f"{g['speed_m_s']:g} m/s takes the weight (within 5 %) {cell(g['settle_s'])} s after "
        f"the touch (peak {cell(g['peak_over_weight'], '{:.2f}')} W).",
        "",
        "| v (m/s) | seed | fell at (s) | double support (s) | first-touch τ | settle median / p95 (s) "
        "| half weight (s) | never half | DS unloaded | SS on edge | CoP shift p95 x / y (m) "
        "| swing sole at the touch: target / joints / world (mm) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for w in record["walks"]:
        if "error" in w:
            lines.append(f"| {w['velocity']:g} | {w['seed']} | {w['error']} ||||||||||")
            continue
        cop = w["cop_shift_p95"]
        touch = w.get("first_touch_clearance_mm", {})
        lines.append(
            f"| {w['velocity']:g} | {w['seed']} | {cell(w['fell_at_s'], '{:.2f}')} "
            f"| {cell(w['planned_double_support_s'])} | {cell(w['first_touch_tau'], '{:.2f}')} "
            f"| {cell(w['settle_s_median'])} / {cell(w['settle_s_p95'])} "
            f"| {cell(w['half_weight_s_median'])} | {w['never_half_loaded']}/{w['landings']} "
            f"| {cell(w['double_support_unloaded_share'], '{:.0%}')} "
            f"| {cell(w['single_support_edge_share'], '{:.0%}')} "
            f"| {cell(cop['sagittal_m'])} / {cell(cop['frontal_m'])} "
            f"| {' / '.join(cell(touch.get(k), '{:.1f}') for k in ('target', 'joints', 'world'))} |"
        )
    lines += [
        "",
        "The swing sole at its first touch: its lowest contact point over the stance sole's "
        "contact plane under the controller's joint targets (the plan and its offsets) and "
        "under the joints as they are, and over the ground (medians over the landings). "
        "Target minus joints is the servo's lag; joints minus world is what the stance "
        "sole's sinking and tilt take off.",
        "",
        f"What fells a run, measured from the first measured landing to {BEFORE_FALL_S:g} s "
        "before its fall (or its end): the share of single support with the stance sole on "
        "each edge, the share of samples with a drive at its effort limit, the pelvis roll's "
        "peak.",
        "",
        "| v (m/s) | seed | fell at (s) | outer | inner | toe | heel | at the limit "
        "| roll peak (°) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for w in record["walks"]:
        if "error" in w:
            continue
        e = w["stance_edges_before_fall"]
        lines.append(
            f"| {w['velocity']:g} | {w['seed']} | {cell(w['fell_at_s'], '{:.2f}')} "
            + "".join(f"| {cell(e[k], '{:.0%}')} " for k in ("outer", "inner", "toe", "heel"))
            + f"| {cell(w['saturated_share_before_fall'], '{:.1%}')} "
            f"| {cell(w['pelvis_roll_peak_deg_before_fall'], '{:.1f}')} |"
        )
    return "\n".join(lines) + "\n"
