"""The lumped model: masses, variants and the device's limits."""

from __future__ import annotations

import numpy as np
import pytest

from exotools.errors import ModelError
from exotools.model.loaders import load_pinocchio
from exotools.model.params import joint_names
from exotools.model.urdf import build_urdf


def _inertias(urdf: str) -> dict[str, tuple[float, np.ndarray, np.ndarray]]:
    model = load_pinocchio(urdf)
    return {
        model.names[i]: (float(it.mass), np.array(it.lever), np.array(it.inertia))
        for i, it in enumerate(model.inertias)
    }


def test_nominal_total_mass_is_135_kg(pin_model):
    assert sum(inertia.mass for inertia in pin_model.inertias) == pytest.approx(135.0, abs=1e-6)


def test_device_frame_alone_weighs_75_kg(spec):
    dev = spec.device
    legs = sum(
        dev.link_mass(r)
        for r in ("hip_frontal", "hip_transverse", "thigh", "shin", "ankle", "foot")
    )
    assert dev.link_mass("pelvis") + 2 * legs == pytest.approx(75.0)


def test_joint_order_and_names(pin_model):
    assert list(pin_model.names[2:]) == joint_names()
    assert [pin_model.joints[i].idx_q for i in range(2, 14)] == list(range(7, 19))


def test_patient_mass_scales_total_mass(spec):
    heavy = spec.with_options(patient_mass_kg=85.0)
    model = load_pinocchio(build_urdf(heavy))
    assert sum(inertia.mass for inertia in model.inertias) == pytest.approx(160.0, abs=1e-6)


def test_legs_are_mirror_images(pin_model):
    import pinocchio as pin

    data = pin_model.createData()
    pin.framesForwardKinematics(pin_model, data, pin.neutral(pin_model))
    left = data.oMf[pin_model.getFrameId("left_sole")].translation
    right = data.oMf[pin_model.getFrameId("right_sole")].translation
    np.testing.assert_allclose(left * [1, -1, 1], right, atol=1e-12)
    assert left[2] == pytest.approx(-(0.38 + 0.408 + 0.16))


@pytest.mark.parametrize(
    ("option", "value"),
    [("pelvis_mass_delta_kg", 30.0), ("pelvis_mass_delta_kg", -20.0)],
)
def test_pelvis_mass_variant_changes_only_pelvis_mass(spec, urdf, option, value):
    base = _inertias(urdf)
    varied = _inertias(build_urdf(spec.with_options(**{option: value})))
    for name, (m, c, inertia) in base.items():
        vm, vc, vi = varied[name]
        if name == "root_joint":
            assert vm == pytest.approx(m + value, abs=1e-6)
            np.testing.assert_allclose(vc, c, atol=1e-9)  # the COM stays where it was
            np.testing.assert_allclose(vi, inertia * vm / m, rtol=1e-8)  # same shape, scaled
        else:
            assert vm == m
            np.testing.assert_array_equal(vc, c)
            np.testing.assert_array_equal(vi, inertia)


@pytest.mark.parametrize("offset", [0.10, -0.04])
def test_pelvis_com_variant_moves_only_pelvis_com(spec, urdf, offset):
    base = _inertias(urdf)
    varied = _inertias(build_urdf(spec.with_options(pelvis_com_offset_m=offset)))
    for name, (m, c, inertia) in base.items():
        vm, vc, vi = varied[name]
        assert vm == pytest.approx(m, abs=1e-9)
        np.testing.assert_allclose(vi, inertia, atol=1e-9)
        expected = c + ([offset, 0, 0] if name == "root_joint" else 0.0)
        np.testing.assert_allclose(vc, expected, atol=1e-9)


def test_overweight_patient_is_refused_unless_overridden(spec):
    with pytest.raises(ModelError, match="exceeds the device limit of 90 kg"):
        spec.with_options(patient_mass_kg=95.0)
    model = load_pinocchio(
        build_urdf(spec.with_options(patient_mass_kg=95.0, allow_overweight=True))
    )
    assert sum(inertia.mass for inertia in model.inertias) == pytest.approx(170.0, abs=1e-6)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"patient_mass_kg": 0.0}, "positive"),
        ({"patient_mass_kg": -5.0}, "positive"),
        ({"patient_height_m": 1.2}, "1.4-2.1"),
        ({"patient_height_m": 2.3}, "1.4-2.1"),
        ({"pelvis_mass_delta_kg": -80.0}, "no mass"),
    ],
)
def test_bad_parameters_are_named(spec, kwargs, message):
    with pytest.raises(ModelError, match=message):
        build_urdf(spec.with_options(**kwargs))


def test_urdf_has_limits_transmissions_and_sole_frames(urdf, spec):
    import xml.etree.ElementTree as ET

    root = ET.fromstring(urdf)
    joints = {j.get("name"): j for j in root.findall("joint")}
    for name in joint_names():
        limit = joints[name].find("limit")
        role = name.split("_", 1)[1]
        assert float(limit.get("effort")) == spec.device.joints[role].effort_nm
    assert {t.find("joint").get("name") for t in root.iter("transmission")} == set(joint_names())
    assert joints["left_sole_fixed"].get("type") == "fixed"
    collisions = [
        link.get("name") for link in root.findall("link") if link.find("collision") is not None
    ]
    assert collisions == ["left_foot", "right_foot"]
    assert any("human_description" in m.get("filename") for m in root.iter("mesh"))
