"""One closed-loop run, described once: the typed scenario every front door loads.

`exotools simulate` (flags, or a TOML file), a study case and Python code all describe a run as
a :class:`Scenario`, loaded and checked by one typed loader (exotools.typed_config): a wrong
key, type or range fails at load, naming the key and where it came from. Its defaults are the
only defaults of a run. :func:`resolve` turns it into everything the simulation needs (library,
model, gains, sensor settings, plant, command), checking each rule once, before anything is
simulated; the diagram is built from that (exotools.simulation.diagram), and :func:`ran_with`
records what it resolved to.
"""

from __future__ import annotations

import dataclasses
import hashlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Literal

from exotools.errors import ExotoolsError
from exotools.typed_config import build, number, read_toml, require

if TYPE_CHECKING:
    import numpy as np

    from controllers.config import ControllerGains, SensorSettings
    from controllers.push import Push
    from controllers.velocity_command import VelocitySchedule
    from exotools.gait.library import GaitLibrary
    from exotools.model.robot_description import RobotDescription
    from exotools.simulation.plant_config import PlantConfig

#: the longest run a scenario may ask for (s)
MAX_RUN_DURATION_S = 3600.0
#: the patient and variant options, which build the exoskeleton model anew
MODEL_KEYS = ("patient_mass_kg", "patient_height_m", "pelvis_mass_delta_kg", "pelvis_com_offset_m")
#: keys that change what is written, not what is simulated (left out of the scenario's hash)
OUTPUT_KEYS = ("record_html",)
#: the hashes of what decides a run beside its resolved settings: the gaits (the library's
#: content hash, blind to its `created_by` and wall times), learned weights and the simulated
#: model (a gains or estimator file is decided by its resolved values, so an edited comment in
#: it changes no identity)
IDENTITY_HASHES = ("library_content_sha256", "adaptive_weights_sha256", "model_sha256")
#: keys naming files, whose content is hashed into the record (`plant` too, when a file)
FILE_KEYS = ("library", "robot", "gains_file", "estimator_file", "adaptive_weights")


@dataclass(frozen=True)
class Scenario:
    """Everything that decides one run.

    Model: `library` (the gait library, whose model is simulated unless patient or variant keys
    are given), `robot` (the robot description a robot's library was built from), the patient
    and variant keys, `allow_overweight`. Simulated device: `plant` ("device":
    models/plant.toml, "rigid": the optimizer's own model, or a file in its layout; "device" on
    a `robot` is its rigid model) and `plant_overrides` (that layout, any subset, laid over
    it). Controller: `regulator`, `profile` ("paper": the
    paper's controller with every addition of the project off but those named in `additions`
    (else its robot's `robot.additions`); "extended": the gains as the files give them),
    `gains_file` and `gains` (overrides in the gains file's layout, laid over it). Sensors and estimator: `estimator`,
    `estimator_file`, `imu_noise_scale`, `imu_bias_scale`. Start, command and schedule: `start`,
    `velocity` or `velocity_schedule` ("T:V,..."), `adaptive_weights` (an earlier run's
    adaptive_weights.npz). Disturbances and length: `pushes` ("T:DURATION:FX[,FY]"),
    `joint_offsets` (constant joint-target offsets in rad, with regulator "none" or on top of
    the "lateral" one's), ramped in linearly over `joint_offsets_ramp_s` = [start, end] s
    ([0, 0]: held from the start),
    `duration_s`, `time_step_s`, `seed`. Output: `record_html`.

    Relative paths are taken from the working directory.
    """

    library: str
    velocity: float | None = None
    velocity_schedule: str | None = None
    start: Literal["rest", "orbit"] = "rest"
    regulator: Literal["none", "lateral", "foot-placement", "adaptive"] = "foot-placement"
    profile: Literal["paper", "extended"] = "paper"
    additions: tuple[str, ...] = ()
    estimator: Literal["inekf", "ground-truth"] = "inekf"
    duration_s: float = 60.0
    time_step_s: float = 1e-3
    seed: int = 0
    pushes: tuple[str, ...] = ()
    robot: str | None = None
    plant: str = "device"
    plant_overrides: dict[str, dict] = field(default_factory=dict)
    patient_mass_kg: float | None = None
    patient_height_m: float | None = None
    pelvis_mass_delta_kg: float | None = None
    pelvis_com_offset_m: float | None = None
    allow_overweight: bool = False
    gains_file: str | None = None
    gains: dict[str, dict] = field(default_factory=dict)
    estimator_file: str | None = None
    imu_noise_scale: float = 1.0
    imu_bias_scale: float = 1.0
    joint_offsets: dict[str, float] = field(default_factory=dict)
    joint_offsets_ramp_s: tuple[float, float] = (0.0, 0.0)
    adaptive_weights: str | None = None
    record_html: bool = False

    def check(self, where: str) -> None:
        """Ranges, and the keys that exclude each other."""
        at = f"{where}: " if where else ""
        require(
            (self.velocity is None) != (self.velocity_schedule is None),
            f"{at}give exactly one of velocity and velocity_schedule",
        )
        if self.velocity is not None:
            number(self.velocity, f"{at}velocity", 1e-3, 5.0)
        number(self.duration_s, f"{at}duration_s", 1e-3, MAX_RUN_DURATION_S)
        number(self.time_step_s, f"{at}time_step_s", 1e-4, 1e-2)
        require(0 <= self.seed < 2**32, f"{at}seed must be in [0, 2^32), not {self.seed}")
        for key in ("imu_noise_scale", "imu_bias_scale"):
            number(getattr(self, key), f"{at}{key}", 0.0, 100.0)
        for joint, value in self.joint_offsets.items():
            number(value, f"{at}joint_offsets.{joint}", -1.0, 1.0)
        require(
            not self.joint_offsets or self.regulator in ("none", "lateral"),
            f"{at}joint_offsets take the forward regulator's place: use them with regulator "
            "'none' or 'lateral'",
        )
        start, end = self.joint_offsets_ramp_s
        number(start, f"{at}joint_offsets_ramp_s[0]", 0.0, self.duration_s)
        number(end, f"{at}joint_offsets_ramp_s[1]", start, self.duration_s)
        require(
            (start, end) == (0.0, 0.0) or end > start,
            f"{at}joint_offsets_ramp_s must be [0, 0] (held from the start) or a ramp with "
            f"end > start, not {list(self.joint_offsets_ramp_s)}",
        )
        given = [k for k in MODEL_KEYS if getattr(self, k) is not None]
        require(
            not (self.robot and given),
            f"{at}{given[0] if given else ''} applies to the exoskeleton model, not to a robot",
        )
        from controllers.push import MAX_PUSHES, check_pushes

        require(
            len(self.pushes) <= MAX_PUSHES,
            f"{at}{len(self.pushes)} pushes: a run takes at most {MAX_PUSHES}",
        )
        parsed = []
        for text in self.pushes:
            push = _parse_push(text, at)
            require(
                push.start < self.duration_s,
                f"{at}push {text!r} starts at or after the run's end ({self.duration_s:g} s)",
            )
            parsed.append(push)
        try:
            check_pushes(parsed)
        except ExotoolsError as e:
            raise ExotoolsError(f"{at}{e}") from None
        if self.velocity_schedule is not None:
            schedule = _parse_schedule(self.velocity_schedule, at)
            last = max(t for t, _ in schedule.points)
            require(
                last <= self.duration_s,
                f"{at}velocity_schedule has a point at {last:g} s, after the run's end "
                f"({self.duration_s:g} s)",
            )
        from exotools.simulation.plant_config import load_plant

        try:
            load_plant(self.plant, self.plant_overrides)
        except ExotoolsError as e:
            raise ExotoolsError(f"{at}{e}") from None
        from controllers.config import check_additions, load_gains, with_profile

        try:
            check_additions(self.profile, self.additions)
            if self.gains:
                with_profile(
                    load_gains(overrides=self.gains),
                    self.profile,
                    self.gains,
                    additions=self.additions,
                )
        except ExotoolsError as e:
            raise ExotoolsError(f"{at}{e}") from None

    def replace(self, **changes) -> Scenario:
        """A copy with some keys changed, checked like a file."""
        return scenario_from_table({**as_table(self), **changes}, "")

    @property
    def simulates_library_model(self) -> bool:
        """Whether the simulated model is the library's own (no patient or variant key)."""
        return all(getattr(self, k) is None for k in MODEL_KEYS)


def _parse_push(text: str, at: str):
    from controllers.push import Push

    try:
        return Push.parse(text)
    except ExotoolsError as e:
        raise ExotoolsError(f"{at}{e}") from None


def _parse_schedule(text: str, at: str):
    from controllers.velocity_command import VelocitySchedule

    try:
        return VelocitySchedule.parse(text)
    except ExotoolsError as e:
        raise ExotoolsError(f"{at}{e}") from None


def as_table(scenario: Scenario) -> dict:
    """The scenario as plain TOML/JSON types, every key present."""
    table = dataclasses.asdict(scenario)
    table["pushes"] = list(scenario.pushes)
    return table


def scenario_from_table(table: dict, where: str) -> Scenario:
    """A checked Scenario from a table of its keys (any subset but `library`)."""
    if isinstance(table.get("pushes"), list):
        table = {**table, "pushes": tuple(table["pushes"])}
    try:
        return build(Scenario, table, defaults=True)
    except ExotoolsError as e:
        raise ExotoolsError(f"{where}: {e}" if where else str(e)) from None


def load_scenario(path: str | Path, overrides: dict | None = None) -> Scenario:
    """A scenario file (TOML, a `[scenario]` table of Scenario keys), with `overrides` laid
    over it."""
    raw = read_toml(path, "scenario")
    require(
        set(raw) == {"scenario"} and isinstance(raw["scenario"], dict),
        f"scenario {str(path)!r}: a scenario file holds one [scenario] table",
    )
    return scenario_from_table({**raw["scenario"], **(overrides or {})}, f"scenario {path}")


@dataclass(frozen=True)
class ResolvedScenario:
    """A scenario with everything it names loaded and checked: what the diagram is built from.

    `schedule` is the command over the whole run (a start from rest ramps up to `velocity`);
    `plant` is the simulated device (a robot's "device" is its rigid model)."""

    scenario: Scenario
    library: GaitLibrary
    urdf: str
    model_info: dict
    gains: ControllerGains
    estimator_settings: SensorSettings
    plant: PlantConfig
    schedule: VelocitySchedule
    pushes: tuple[Push, ...]
    adaptive_weights: np.ndarray | None
    file_hashes: dict[str, str]
    #: the additions switched on beside the paper profile: the scenario's, else its robot's
    additions: tuple[str, ...] = ()


def resolve(scenario: Scenario) -> ResolvedScenario:
    """Load and check everything `scenario` names, before anything runs."""
    from controllers.config import load_estimator_config, load_gains, scale_imu, with_profile
    from controllers.velocity_command import VelocitySchedule
    from exotools.gait.library import GaitLibrary
    from exotools.model.loaders import load_pinocchio
    from exotools.provenance import file_sha256
    from exotools.simulation.plant_config import PLANTS, load_plant

    s = scenario
    library = GaitLibrary.load(s.library)
    desc = _description(s.robot, None)  # read once: its gains, additions and device
    gains_file = run_gains(library, s.robot, s.gains_file, desc)
    own = read_toml(gains_file, "gains") if gains_file else None  # read once, for both
    additions = run_additions(s, desc)
    gains = with_profile(
        load_gains(gains_file, overrides=s.gains or None, table=own),
        s.profile,
        own,
        s.gains,
        additions=additions,
    )
    if s.velocity_schedule is not None:
        schedule = VelocitySchedule.parse(s.velocity_schedule)
    else:
        library.within_range(s.velocity)  # a clear error outside the library's range
        schedule = (
            VelocitySchedule.from_rest(s.velocity, library.velocities[0], gains.start)
            if s.start == "rest"
            else VelocitySchedule.constant(s.velocity)
        )
    schedule.check_within(library.velocities[0], library.velocities[-1], s.start)
    settings = scale_imu(
        load_estimator_config(s.estimator_file), s.imu_noise_scale, s.imu_bias_scale
    )
    urdf, model_info = _simulated_model(s, library)
    model = load_pinocchio(urdf)  # an invalid model is one error before the run starts
    if list(model.names[2:]) != library.joint_names:
        raise ExotoolsError("the simulated model's joints differ from the library's")
    for joint in s.joint_offsets:
        require(joint in library.joint_names, f"joint_offsets: unknown joint {joint!r}")
    weights = None
    if s.adaptive_weights:
        weights = load_adaptive_weights(s.adaptive_weights, gains.adaptive.neurons)
    hashes = {f"{key}_sha256": file_sha256(getattr(s, key)) for key in FILE_KEYS if getattr(s, key)}
    if gains_file and "gains_file_sha256" not in hashes:
        hashes["gains_file_sha256"] = file_sha256(gains_file)
    hashes["library_content_sha256"] = library.content_sha256()
    hashes["model_sha256"] = hashlib.sha256(urdf.encode()).hexdigest()
    if s.plant not in PLANTS:
        hashes["plant_sha256"] = file_sha256(s.plant)
    return ResolvedScenario(
        scenario=s,
        library=library,
        urdf=urdf,
        model_info=model_info,
        gains=gains,
        estimator_settings=settings,
        plant=load_plant(device_for(s.robot, s.plant, desc), s.plant_overrides),
        schedule=schedule,
        pushes=tuple(_parse_push(p, "") for p in s.pushes),
        adaptive_weights=weights,
        file_hashes=hashes,
        additions=additions,
    )


def _description(robot_file: str | None, desc: RobotDescription | None) -> RobotDescription | None:
    """`desc` when the caller has read it already, else `robot_file`'s (None: no robot)."""
    if desc is not None or robot_file is None:
        return desc
    from exotools.model.robot_description import load_robot_description

    return load_robot_description(robot_file)


def run_gains(
    library: GaitLibrary,
    robot_file: str | None,
    gains_file: str | None,
    desc: RobotDescription | None = None,
) -> str | Path | None:
    """The gains file a run on `library` uses: `gains_file`, else the robot description's own
    (`desc`, the description already read, or `robot_file`'s).

    A library built from a robot description needs that description (or explicit gains), and
    the description must be the one the library was built from: the hash it recorded.
    """
    built_for = library.model.get("robot")
    if robot_file is None:
        if built_for is not None and gains_file is None:
            raise ExotoolsError(
                f"the library was built for the robot {built_for!r}; "
                "give its description (--robot, or `robot` in a study) or its gains"
            )
        return gains_file
    desc = _description(robot_file, desc)
    recorded = library.model.get("robot_sha256")
    if recorded is None and built_for is not None:
        raise ExotoolsError(
            f"the library was built for {built_for!r} before libraries recorded their robot "
            "description's hash; build it again"
        )
    if recorded != desc.sha256:
        raise ExotoolsError(
            f"the library was not built from {robot_file} "
            f"(it holds the model {library.model.get('name')!r}, or an older version of it)"
        )
    return gains_file or desc.gains_file


def run_additions(s: Scenario, desc: RobotDescription | None = None) -> tuple[str, ...]:
    """The additions a run switches on beside the paper profile: the scenario's own, else its
    robot description's (`robot.additions`; `desc`, if already read); none on the extended
    profile, which has them all."""
    if s.additions or s.robot is None or s.profile != "paper":
        return tuple(s.additions)
    from controllers.config import check_additions

    additions = _description(s.robot, desc).additions
    try:
        check_additions(s.profile, additions)
    except ExotoolsError as e:
        raise ExotoolsError(f"{s.robot}: robot.additions: {e}") from None
    return additions


def device_for(robot: str | None, plant: str, desc: RobotDescription | None = None) -> str:
    """The plant a run simulates: "device" is the exoskeleton's (models/plant.toml, its drives
    and contact); a robot's (`robot`, its description file, or `desc` already read) is the
    plant file its description names (`robot.plant`), else its rigid model. A plant named
    otherwise goes first."""
    if not (robot and plant == "device"):
        return plant
    own = _description(robot, desc).plant_file
    return "rigid" if own is None else str(own)


def _simulated_model(s: Scenario, library) -> tuple[str, dict]:
    """The simulated URDF: the library's own, or the exoskeleton of the scenario's patient."""
    if s.simulates_library_model:
        return library.model["urdf"], {"source": "library"}
    from exotools.model.params import nominal_spec
    from exotools.model.urdf import build_urdf

    spec = nominal_spec().with_options(
        **{k: getattr(s, k) for k in MODEL_KEYS}, allow_overweight=s.allow_overweight
    )
    return build_urdf(spec), {
        "source": "options",
        "patient": {"mass_kg": spec.patient.mass_kg, "height_m": spec.patient.height_m},
        "variant": spec.variant.as_dict(),
    }


#: the largest |weight| an adaptive-weights file may hold: a trained network's are O(1) (its
#: outputs are joint offsets in rad); 1e308 put inf into the regulator's log
MAX_ADAPTIVE_WEIGHT = 1e6


#: the largest adaptive-weights file read (a (2, neurons) array and its version)
MAX_ADAPTIVE_WEIGHTS_BYTES = 1 << 20


def load_adaptive_weights(path: str, neurons: int):
    """Weights saved by an earlier run (adaptive_weights.npz), checked against the gains."""

    import numpy as np

    from exotools.safe_read import load_npz

    what = f"adaptive_weights {path}"
    # a regulator's weights are a few kB: a FIFO, a device or a file declaring a huge array is
    # refused before anything is allocated
    data = load_npz(path, MAX_ADAPTIVE_WEIGHTS_BYTES, "adaptive_weights")
    if not {"format_version", "weights"} <= set(data):
        raise ExotoolsError(
            f"{what}: not an adaptive-weights file (need the arrays 'weights' and "
            "'format_version' that exotools simulate writes)"
        )
    version = data["format_version"]
    if version.shape != () or version.dtype.kind not in "iu" or int(version) != 1:
        raise ExotoolsError(f"{what}: unsupported adaptive-weights version")
    weights = np.asarray(data["weights"])
    if weights.dtype.kind not in "fiu" or weights.shape != (2, neurons):
        raise ExotoolsError(
            f"{what}: weights must be a (2, {neurons}) array of numbers, got "
            f"{weights.shape} {weights.dtype}"
        )
    if not np.all(np.isfinite(weights)):
        raise ExotoolsError(f"{what}: weights contain NaN or infinity")
    if np.max(np.abs(weights), initial=0.0) > MAX_ADAPTIVE_WEIGHT:
        raise ExotoolsError(
            f"{what}: a weight of {np.max(np.abs(weights)):g} is beyond {MAX_ADAPTIVE_WEIGHT:g} "
            "(the regulator's output would overflow)"
        )
    return weights.astype(float)


def ran_with(resolved: ResolvedScenario) -> dict:
    """What a run ran with: the scenario, every resolved gain and sensor setting, the hashes of
    the files it read (the library's content hash beside its `created_by`), the commit, the
    code's hash and the installed versions (exotools.provenance.versions).

    `scenario_sha256` hashes what decides the simulation (the scenario less its file names and
    output keys, the resolved gains, settings and plant, and IDENTITY_HASHES); with `code_sha256` it
    is a run's identity, so a resumed study reruns exactly the cases whose identity changed.
    """
    from exotools.provenance import code_sha256, commit_id, machine, strict_json, versions
    from exotools.typed_config import as_table as config_table

    scenario = as_table(resolved.scenario)
    gains = config_table(resolved.gains)
    decides = {
        "scenario": {
            k: v for k, v in scenario.items() if k not in OUTPUT_KEYS and k not in FILE_KEYS
        },
        "gains": gains,
        "estimator_settings": config_table(resolved.estimator_settings),
        "plant": config_table(resolved.plant),
        "files": {k: v for k, v in resolved.file_hashes.items() if k in IDENTITY_HASHES},
    }
    return {
        "scenario": scenario,
        "gains": gains,
        "estimator_settings": config_table(resolved.estimator_settings),
        "plant": config_table(resolved.plant),
        **resolved.file_hashes,
        "library_created_by": resolved.library.created_by,
        "scenario_sha256": hashlib.sha256(strict_json(decides).encode()).hexdigest(),
        "code_sha256": code_sha256(),
        "commit": commit_id(),
        "versions": versions(),
        "machine": machine(),
    }
