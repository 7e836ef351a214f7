"""Bad model input is refused by name before anything is built: the physical bounds
of the patient and the variant, every number of the parameter files, the last check of the
lumped links; and the other inputs checked at parse time: pushes, scheduler addresses, output
paths."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from exotools import paths
from exotools.errors import ExotoolsError, ModelError
from exotools.model import lumping
from exotools.model.lumping import LinkInertia, lumped_inertias
from exotools.model.params import load_device, load_patient, nominal_spec
from exotools.model.urdf import build_urdf


@pytest.mark.parametrize(
    ("kwargs", "field", "message"),
    [
        ({"patient_mass_kg": 1e308, "allow_overweight": True}, "patient_mass_kg", "20-300 kg"),
        ({"patient_mass_kg": 5.0}, "patient_mass_kg", "20-300 kg"),
        ({"patient_mass_kg": math.nan}, "patient_mass_kg", "20-300 kg"),
        ({"patient_mass_kg": "heavy"}, "patient_mass_kg", "must be a number"),
        ({"patient_height_m": 1e300}, "patient_height_m", "1.4-2.1 m"),
        ({"pelvis_mass_delta_kg": 1e308}, "pelvis_mass_delta_kg", "at most 300 kg"),
        ({"pelvis_mass_delta_kg": -math.inf}, "pelvis_mass_delta_kg", "at most 300 kg"),
        ({"pelvis_mass_delta_kg": -55.7}, "pelvis_mass_delta_kg", "no mass"),
        ({"pelvis_com_offset_m": 1e308}, "pelvis_com_offset_m", "±0.5 m"),
        ({"pelvis_com_offset_m": -0.6}, "pelvis_com_offset_m", "±0.5 m"),
    ],
)
def test_with_options_refuses_values_outside_physical_bounds(spec, kwargs, field, message):
    with pytest.raises(ModelError, match=re.escape(message)) as raised:
        spec.with_options(**kwargs)
    assert getattr(raised.value, "field", None) == field  # for the CLI to name its option


def test_the_pelvis_keeps_a_positive_mass_at_the_edge(spec):
    assert spec.pelvis_mass_kg == pytest.approx(lumped_inertias(spec)["pelvis"].mass, rel=1e-12)
    light = spec.with_options(pelvis_mass_delta_kg=-(spec.pelvis_mass_kg - 1.0))
    assert lumped_inertias(light)["pelvis"].mass == pytest.approx(1.0)
    heavy = spec.with_options(patient_mass_kg=300.0, allow_overweight=True)
    build_urdf(heavy, mannequin=False)  # the upper bound itself still builds


def _edited(tmp_path: Path, source: Path, old: str, new: str) -> Path:
    text = source.read_text()
    assert old in text, old
    target = tmp_path / source.name
    target.write_text(text.replace(old, new, 1))
    return target


PATIENT_EDITS = [
    ("mass_kg = 60.0", "mass_kg = nan", "patient.mass_kg"),
    ("height_m = 1.75", "height_m = 1e308", "patient.height_m"),
    ("height_range_m = [1.4, 2.1]", "height_range_m = [1.4, 1e308]", "height_range_m[1]"),
    ("height_range_m = [1.4, 2.1]", "height_range_m = [2.1, 1.4]", "height_range_m must be"),
    ("mass_fraction = 0.678", "mass_fraction = nan", "segments.hat.mass_fraction"),
    ("com_fraction = 0.626", "com_fraction = nan", "segments.hat.com_fraction"),
    ("gyration_fraction = 0.496", "gyration_fraction = 1e308", "segments.hat.gyration_fraction"),
    ("length_fraction = 0.288", "length_fraction = inf", "segments.hat.length_fraction"),
    ('link = "pelvis"', 'link = "head"', "link must be one of"),
]


@pytest.mark.parametrize(("old", "new", "message"), PATIENT_EDITS)
def test_a_bad_patient_file_number_names_file_and_key(tmp_path, old, new, message):
    path = _edited(tmp_path, paths.PATIENT_FILE, old, new)
    with pytest.raises(ModelError, match=re.escape(message)) as raised:
        load_patient(path)
    assert str(path) in str(raised.value)


DEVICE_EDITS = [
    ("mass_kg = 75.0", "mass_kg = 1e308", "device.mass_kg"),
    ("max_patient_mass_kg = 90.0", "max_patient_mass_kg = nan", "max_patient_mass_kg"),
    ("adjust_lengths_with_height = true", 'adjust_lengths_with_height = "no"', "true or false"),
    ("thigh_length_m = 0.38", "thigh_length_m = 1e308", "geometry.thigh_length_m"),
    ("sole_forward_offset_m = 0.06", "sole_forward_offset_m = nan", "sole_forward_offset_m"),
    ("friction = 0.7", "friction = inf", "contact.friction"),
    ("mass = 16.46", "mass = 1e308", "links.pelvis.mass"),
    ("box = [0.14, 0.40, 0.30]", "box = [0.14, nan, 0.30]", "links.pelvis.box[1]"),
    ("box = [0.14, 0.40, 0.30]", "box = [0.14, 0.40]", "links.pelvis.box must be a list of 3"),
    ("center = [-0.10, 0.0, 0.12]", "center = [1e308, 0.0, 0.12]", "links.pelvis.center[0]"),
    ("upper_deg = 17.0", "upper_deg = 1e308", "joints.hip_frontal.upper_deg"),
    ("effort_nm = 350.0", "effort_nm = 1e308", "joints.hip_frontal.effort_nm"),
    ("velocity_rad_s = 5.0", 'velocity_rad_s = "fast"', "joints.hip_frontal.velocity"),
]


@pytest.mark.parametrize(("old", "new", "message"), DEVICE_EDITS)
def test_a_bad_device_file_number_names_file_and_key(tmp_path, old, new, message):
    path = _edited(tmp_path, paths.DEVICE_FILE, old, new)
    with pytest.raises(ModelError, match=re.escape(message)) as raised:
        load_device(path)
    assert str(path) in str(raised.value)


def test_shipped_files_are_within_bounds():
    nominal_spec()  # raises if a bound refused the shipped parameters


def _link(mass=1.0, com=(0.0, 0.0, 0.0), moments=(1.0, 1.0, 1.0)) -> LinkInertia:
    return LinkInertia(mass, np.asarray(com, dtype=float), np.diag(moments).astype(float))


@pytest.mark.parametrize(
    ("link", "message"),
    [
        (_link(mass=math.inf), "mass inf kg"),
        (_link(mass=0.0), "mass 0 kg"),
        (_link(com=(math.nan, 0.0, 0.0)), "not finite"),
        (_link(moments=(math.inf, 1.0, 1.0)), "not finite"),
        (_link(moments=(-1.0, 1.0, 1.0)), "not all positive"),
        (_link(moments=(1.0, 1.0, 3.0)), "triangle inequality"),
    ],
)
def test_the_last_check_refuses_a_link_that_is_no_rigid_body(spec, link, message):
    inertias = {**lumped_inertias(spec), "shin": link}
    with pytest.raises(ModelError, match=re.escape(message)):
        lumping.check_physical(inertias)
    lumping.check_physical(lumped_inertias(spec))  # the nominal links pass


def test_no_urdf_from_segments_that_add_up_to_no_rigid_body(tmp_path):
    # each fraction within its bounds, but an axial radius of gyration twice the transverse one
    # gives the pelvis principal moments that break the triangle inequality
    path = _edited(
        tmp_path,
        paths.PATIENT_FILE,
        "axial_gyration_fraction = 0.25",
        "axial_gyration_fraction = 1.0",
    )
    with pytest.raises(ModelError, match="'pelvis' is not a physical rigid body"):
        build_urdf(nominal_spec(patient_file=path))


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("0.5:0.1:1e308", "force"),
        ("0.5:0.1:nan", "force"),
        ("0.5:0.1:100,inf", "force"),
        ("0.5:0.1:-10001", "force"),
        ("nan:0.1:100", "start T"),
        ("1e308:0.1:100", "start T"),
        ("-1:0.1:100", "start T"),
        ("0.5:1e308:100", "DURATION"),
        ("0.5:1e-9:100", "DURATION"),
        ("0.5:0:100", "DURATION"),
    ],
)
def test_push_bounds_name_the_part_that_is_wrong(text, message):
    from controllers.push import Push

    with pytest.raises(ExotoolsError, match=f"malformed push.*{message}"):
        Push.parse(text)


def test_pushes_within_bounds_parse():
    from controllers.push import Push

    assert Push.parse("30:0.1:-200").force == (-200.0, 0.0, 0.0)
    assert Push.parse("0:0.001:6000,-8000").duration == 0.001  # |F| = 10 kN exactly


@pytest.mark.parametrize(
    "address",
    ["nonsense://", "tcp://host", "tcp://host:99999", "inproc://x", "", "tcp://h:1/path", "[::1"],
)
def test_a_bad_scheduler_address_is_refused_on_creation(address):
    from exotools.executor import ExecutorChoice

    with pytest.raises(ExotoolsError, match=r"--scheduler .* is not a Dask scheduler address"):
        ExecutorChoice(scheduler=address)


@pytest.mark.parametrize(
    "address", ["tcp://10.0.0.5:8786", "10.0.0.5:8786", "tls://sched.lan:8786", "tcp://[::1]:8786"]
)
def test_good_scheduler_addresses_pass(address):
    from exotools.executor import ExecutorChoice

    assert ExecutorChoice(scheduler=address).scheduler == address


def test_the_atomic_writer_creates_missing_folders(tmp_path):
    from exotools.atomic import atomic_write_text, check_writable

    target = tmp_path / "a" / "b" / "out.txt"
    check_writable(target)
    assert not (tmp_path / "a").exists()  # the check creates nothing
    atomic_write_text(target, "x")
    assert target.read_text() == "x"


def test_a_failed_write_leaves_no_folder_it_made(tmp_path, monkeypatch):
    import os

    from exotools import atomic

    def refuse(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", refuse)
    (tmp_path / "kept").mkdir()
    with pytest.raises(OSError):
        atomic.atomic_write_text(tmp_path / "kept" / "a" / "b" / "out.txt", "x")
    assert [p.name for p in tmp_path.iterdir()] == ["kept"]
    assert list((tmp_path / "kept").iterdir()) == []


def test_an_unwritable_ancestor_is_refused_before_any_folder_is_made():
    from exotools.atomic import check_writable

    with pytest.raises(ExotoolsError, match="folder '/proc' is not writable"):
        check_writable("/proc/exotools_missing/deeper/model.urdf")
