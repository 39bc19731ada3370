"""ArmModel validation, the paper-preset inertia repair and the contact stiffness
(SPEC §1.2, §1.3)."""
from __future__ import annotations

import math
import re

import numpy as np
import pytest

from fj_gym.model import ArmModel, contact_stiffness, inertia_violations, repair_inertia
from fj_gym.presets import TABLE1_INERTIA, paper_arm

PER_JOINT = ("clearance", "bearing_radius", "young_modulus", "poisson", "restitution",
             "stiffness", "damping", "gear_ratio", "rotor_inertia", "motor_viscous",
             "torque_constant", "resistance", "inductance", "voltage_limit", "current_limit")


@pytest.fixture(scope="module")
def arm():
    return paper_arm()


def _raises(match, build):
    """build() must raise ValueError matching `match`, raised by the model or its preset itself (not deep
    inside the dynamics)."""
    with pytest.raises(ValueError, match=match) as excinfo:
        build()
    origin = str(excinfo.traceback[-1].path).replace("\\", "/")
    assert "fj_gym/model" in origin or origin.endswith("fj_gym/presets.py"), \
        f"ValueError raised outside fj_gym/model and fj_gym/presets.py: {origin}"
    return excinfo


def _set(array, index, value):
    array = np.array(array, dtype=float)
    array[index] = value
    return array


# ----------------------------------------------------------------- inertia
def test_raw_table1_is_invalid_and_errors_name_link_and_condition(arm):
    # link 2 (as printed) is not symmetric
    inertia = _set(arm.inertia, 1, TABLE1_INERTIA[1])
    _raises(r"link 2: invalid inertia tensor: not symmetric", lambda: arm.replace(inertia=inertia))
    # link 3 (as printed) is not symmetric
    inertia = _set(arm.inertia, 2, TABLE1_INERTIA[2])
    _raises(r"link 3: invalid inertia tensor: not symmetric", lambda: arm.replace(inertia=inertia))
    # link 5 (as printed) violates the triangle inequality
    for link in (5, 6):
        inertia = _set(arm.inertia, link - 1, TABLE1_INERTIA[link - 1])
        _raises(rf"link {link}: invalid inertia tensor: .*triangle inequality",
                lambda: arm.replace(inertia=inertia))
    # the full raw table fails too (first offender: link 2)
    _raises(r"link 2: .*not symmetric", lambda: arm.replace(inertia=TABLE1_INERTIA))


def test_non_positive_definite_inertia(arm):
    inertia = _set(arm.inertia, 3, np.diag([-0.1, 0.3, 0.3]))
    _raises(r"link 4: invalid inertia tensor: not positive definite", lambda: arm.replace(inertia=inertia))
    inertia = _set(arm.inertia, 0, np.zeros((3, 3)))
    _raises(r"link 1: invalid inertia tensor: not positive definite", lambda: arm.replace(inertia=inertia))


def test_slightly_asymmetric_inertia_names_link(arm):
    bad = arm.inertia[5].copy()
    bad[0, 1] += 1e-6
    inertia = _set(arm.inertia, 5, bad)
    _raises(r"link 6: invalid inertia tensor: not symmetric", lambda: arm.replace(inertia=inertia))


@pytest.mark.parametrize("value", [0.0, -1.0])
def test_non_positive_mass(arm, value):
    _raises(r"link 3: mass must be > 0", lambda: arm.replace(mass=_set(arm.mass, 2, value)))


# ---------------------------------------------------------------- clearance
def test_negative_clearance(arm):
    _raises(r"joint 2: clearance must be >= 0", lambda: paper_arm(clearance_mm=[0.25, -0.01, 0.25, 0.25, 0.25, 0.25]))
    _raises(r"joint 2: clearance must be >= 0", lambda: arm.replace(clearance=_set(arm.clearance, 1, -1e-5)))


@pytest.mark.parametrize("factor", [1.0, 1.5])
def test_clearance_not_smaller_than_bearing_radius(arm, factor):
    clearance = _set(arm.clearance, 4, factor * arm.bearing_radius[4])
    _raises(r"joint 5: clearance .* must be smaller than the bearing radius",
            lambda: arm.replace(clearance=clearance))


def test_zero_clearance_is_a_valid_ideal_joint(arm):
    ideal = arm.replace(clearance=_set(arm.clearance, 0, 0.0))
    assert ideal.contact_stiffness[0] == 0.0
    assert ideal.contact_stiffness[1] > 0.0


# -------------------------------------------------------------- NaN / inf
ARRAY_FIELDS = ("origin_xyz", "origin_rpy", "axis", "tool_xyz", "mass", "com", "inertia", "gravity")


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("name", ARRAY_FIELDS)
def test_non_finite_array_field(arm, name, bad):
    value = np.array(getattr(arm, name), dtype=float)
    value.flat[value.size - 1] = bad
    _raises(rf"{name}: .*finite", lambda: arm.replace(**{name: value}))


@pytest.mark.parametrize("bad", [math.nan, math.inf])
@pytest.mark.parametrize("name", PER_JOINT)
def test_non_finite_per_joint_field(arm, name, bad):
    value = _set(getattr(arm, name), 3, bad)
    _raises(rf"joint 4: {name} must be finite", lambda: arm.replace(**{name: value}))


@pytest.mark.parametrize("bad", [math.nan, math.inf])
@pytest.mark.parametrize("name", ["payload_kg", "approach_speed_floor", "mu_static", "mu_dynamic",
                                  "v_static", "v_dynamic"])
def test_non_finite_scalar_field(arm, name, bad):
    _raises(rf"{name}: must be finite", lambda: arm.replace(**{name: bad}))


# ------------------------------------------------------------------ shapes
@pytest.mark.parametrize("name, shape", [
    ("origin_xyz", (6, 2)), ("origin_rpy", (5, 3)), ("axis", (6,)), ("tool_xyz", (2,)),
    ("mass", (5,)), ("com", (6, 3, 1)), ("inertia", (6, 3)), ("inertia", (5, 3, 3)), ("gravity", (6,)),
])
def test_wrong_array_shape(arm, name, shape):
    _raises(rf"{name}: expected shape .*, got {re.escape(str(shape))}", lambda: arm.replace(**{name: np.ones(shape)}))


@pytest.mark.parametrize("name", PER_JOINT)
def test_wrong_per_joint_length(arm, name):
    _raises(rf"{name}: expected a scalar or 6 values", lambda: arm.replace(**{name: np.ones(5)}))


def test_wrong_clearance_mm_length():
    _raises(r"clearance_mm: expected a scalar or 6 values", lambda: paper_arm(clearance_mm=[0.1, 0.2]))


# ---------------------------------------------------------- contact / misc
@pytest.mark.parametrize("law", ["hertz", "", "Lankarani-Nikravesh"])
def test_bad_contact_law(arm, law):
    _raises(r"contact_law: must be one of", lambda: arm.replace(contact_law=law))


@pytest.mark.parametrize("law", ["lankarani-nikravesh", "flores"])
def test_good_contact_laws(arm, law):
    assert arm.replace(contact_law=law).contact_law == law


@pytest.mark.parametrize("value", [0.0, -0.5, 1.0 + 1e-9, 2.0])
def test_bad_restitution(arm, value):
    _raises(r"joint 6: restitution must be in \(0, 1\]",
            lambda: arm.replace(restitution=_set(arm.restitution, 5, value)))


def test_restitution_one_is_valid(arm):
    assert arm.replace(restitution=1.0).restitution[0] == 1.0


def test_axis_must_be_unit(arm):
    _raises(r"joint 3: axis must be a unit vector", lambda: arm.replace(axis=_set(arm.axis, (2, 1), 1.1)))


@pytest.mark.parametrize("changes, match", [
    ({"payload_kg": -1.0}, r"payload_kg: must be >= 0"),
    ({"approach_speed_floor": 0.0}, r"approach_speed_floor: must be > 0"),
    ({"mu_dynamic": 0.09}, r"friction: need 0 <= mu_dynamic <= mu_static"),
    ({"mu_dynamic": -0.01}, r"friction: need 0 <= mu_dynamic <= mu_static"),
    ({"v_static": 2e-3}, r"friction: need 0 < v_static < v_dynamic"),
    ({"v_static": 0.0}, r"friction: need 0 < v_static < v_dynamic"),
])
def test_bad_scalar_parameters(arm, changes, match):
    _raises(match, lambda: arm.replace(**changes))


@pytest.mark.parametrize("name, value, match", [
    ("bearing_radius", 0.0, r"joint 2: (bearing_radius must be > 0|clearance .* smaller than the bearing radius)"),
    ("poisson", 0.5, r"joint 2: poisson must be in \[0, 0.5\)"),
    ("poisson", -0.1, r"joint 2: poisson must be in \[0, 0.5\)"),
    *[(name, 0.0, rf"joint 2: {name} must be > 0") for name in
      ("young_modulus", "gear_ratio", "rotor_inertia", "torque_constant", "resistance", "inductance",
       "voltage_limit", "current_limit", "stiffness")],
    ("damping", -1.0, r"joint 2: damping must be >= 0"),
    ("motor_viscous", -1.0, r"joint 2: motor_viscous must be >= 0"),
])
def test_bad_per_joint_values(arm, name, value, match):
    _raises(match, lambda: arm.replace(**{name: _set(getattr(arm, name), 1, value)}))


def test_bearing_radius_non_positive_with_ideal_joint(arm):
    changes = {"clearance": _set(arm.clearance, 1, 0.0), "bearing_radius": _set(arm.bearing_radius, 1, -0.01)}
    _raises(r"joint 2: bearing_radius must be > 0", lambda: arm.replace(**changes))


def test_replace_rejects_unknown_field(arm):
    _raises(r"unknown ArmModel fields", lambda: arm.replace(not_a_field=1.0))


def test_replace_returns_validated_copy(arm):
    other = arm.replace(payload_kg=2.0)
    assert other is not arm and other.payload_kg == 2.0 and arm.payload_kg == 0.0
    other.mass[0] = 99.0
    assert arm.mass[0] != 99.0


# --------------------------------------------------------- paper repair
def test_paper_repair_links_5_and_6(arm):
    for j in (4, 5):
        np.testing.assert_allclose(arm.inertia[j], np.diag([0.256, 0.512, 0.256]), rtol=0, atol=1e-15)
        np.testing.assert_allclose(np.sort(np.linalg.eigvalsh(arm.inertia[j])), [0.256, 0.256, 0.512],
                                   rtol=0, atol=1e-14)


def test_paper_repair_symmetrises_links_2_and_3(arm):
    for j in (1, 2):
        raw = TABLE1_INERTIA[j]
        assert np.abs(raw - raw.T).max() > 0.1  # printed tensors are not symmetric
        np.testing.assert_allclose(arm.inertia[j], 0.5 * (raw + raw.T), rtol=0, atol=1e-15)
        np.testing.assert_array_equal(arm.inertia[j], arm.inertia[j].T)
    # Links 1 and 4 are valid as printed and must be left alone.
    for j in (0, 3):
        np.testing.assert_array_equal(arm.inertia[j], TABLE1_INERTIA[j])


def test_paper_repair_recorded_in_metadata(arm):
    log = arm.metadata["inertia_repairs"]
    assert isinstance(log, list) and len(log) == 4
    joined = "\n".join(log)
    for link in (2, 3):
        assert re.search(rf"link {link}: symmetri", joined), joined
    for link in (5, 6):
        assert re.search(rf"link {link}: triangle inequality.*0\.132.*0\.256", joined), joined
    for link in (1, 4):
        assert f"link {link}:" not in joined


def test_repaired_tensors_pass_and_raw_tensors_fail(arm):
    for j in range(6):
        assert inertia_violations(arm.inertia[j]) == [], f"link {j + 1}"
    raw_problems = [inertia_violations(TABLE1_INERTIA[j]) for j in range(6)]
    assert raw_problems[0] == [] and raw_problems[3] == []
    assert any("not symmetric" in p for p in raw_problems[1])
    assert any("not symmetric" in p for p in raw_problems[2])
    assert any("triangle inequality" in p for p in raw_problems[4])
    assert any("triangle inequality" in p for p in raw_problems[5])


def _random_rotation(rng):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.diag(r))


def test_repair_is_minimal_and_closes_the_inequality_exactly():
    rng = np.random.default_rng(5)
    for _ in range(50):
        rot = _random_rotation(rng)
        small = rng.uniform(0.01, 0.2, 2)
        large = small.sum() * rng.uniform(1.01, 3.0)
        moments = np.array([small[0], small[1], large])
        raw = rot @ np.diag(moments) @ rot.T
        raw = 0.5 * (raw + raw.T)
        assert inertia_violations(raw)
        repaired, steps = repair_inertia(raw)
        assert inertia_violations(repaired) == []
        assert len(steps) == 1 and "triangle inequality" in steps[0]
        # Same principal axes: R^T I R is diagonal.
        in_axes = rot.T @ repaired @ rot
        assert np.abs(in_axes - np.diag(np.diag(in_axes))).max() < 1e-12 * large
        new = np.diag(in_axes)
        deficit = large - small.sum()
        # Large moment unchanged, both small ones raised by the same amount,
        # and by exactly enough: I_1 + I_2 = I_3 (no over-repair).
        assert new[2] == pytest.approx(large, rel=1e-12)
        np.testing.assert_allclose(new[:2] - small, [deficit / 2, deficit / 2], rtol=1e-9, atol=1e-13)
        assert new[0] + new[1] == pytest.approx(new[2], rel=1e-12)


def test_repair_leaves_valid_tensor_unchanged():
    rng = np.random.default_rng(6)
    rot = _random_rotation(rng)
    valid = rot @ np.diag([0.2, 0.3, 0.4]) @ rot.T
    valid = 0.5 * (valid + valid.T)
    repaired, steps = repair_inertia(valid)
    assert steps == []
    np.testing.assert_allclose(repaired, valid, rtol=0, atol=1e-15)


def test_repair_refuses_non_positive_definite():
    with pytest.raises(ValueError, match="not positive definite"):
        repair_inertia(np.diag([-0.1, 0.3, 0.3]))


def test_inertia_violations_shape_and_finite():
    assert any("shape" in p for p in inertia_violations(np.eye(2)))
    assert any("finite" in p for p in inertia_violations(np.diag([np.nan, 1.0, 1.0])))


# ------------------------------------------------------ contact stiffness
def _hertz_reference(r_b, r_j, e_b, nu_b, e_j, nu_j):
    """SPEC §1.3: K = 4/(3(σ_B + σ_J)) sqrt(R_B R_J/(R_B − R_J)), σ = (1 − ν²)/E."""
    sigma_b = (1.0 - nu_b ** 2) / e_b
    sigma_j = (1.0 - nu_j ** 2) / e_j
    return 4.0 / (3.0 * (sigma_b + sigma_j)) * math.sqrt(r_b * r_j / (r_b - r_j))


@pytest.mark.parametrize("c_mm", [0.1, 0.2, 0.25, 0.3, 0.4, 0.5])
def test_contact_stiffness_matches_spec_formula_and_range(c_mm):
    r_b, c = 10e-3, c_mm * 1e-3
    k = contact_stiffness(r_b, r_b - c, 207e9, 0.3)
    assert k == pytest.approx(_hertz_reference(r_b, r_b - c, 207e9, 0.3, 207e9, 0.3), rel=1e-12)
    # SPEC §1.3: "about 0.7–1.5·10¹¹ N/m^1.5" for steel, R_B = 10 mm, c = 0.1–0.5 mm.
    # (c = 0.5 mm gives 0.66e11, so "about 0.7" is read with a 10% margin.)
    assert 0.63e11 <= k <= 1.55e11


def test_contact_stiffness_decreases_with_clearance_and_arm_property():
    clearances = np.array([0.1, 0.2, 0.3, 0.4, 0.5])
    ks = [contact_stiffness(10e-3, 10e-3 - c * 1e-3, 207e9, 0.3) for c in clearances]
    assert np.all(np.diff(ks) < 0)
    arm = paper_arm(clearance_mm=[0.1, 0.2, 0.3, 0.4, 0.5, 0.0], bearing_radius=10e-3)
    np.testing.assert_allclose(arm.contact_stiffness[:5], ks, rtol=1e-12)
    assert arm.contact_stiffness[5] == 0.0
    np.testing.assert_allclose(arm.journal_radius, 10e-3 - np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.0]) * 1e-3)


def test_arm_model_is_constructible_directly(arm):
    """ArmModel(...) validates in __post_init__ (not only through replace)."""
    fields = dict(origin_xyz=arm.origin_xyz, origin_rpy=arm.origin_rpy, axis=arm.axis, tool_xyz=arm.tool_xyz,
                  mass=arm.mass, com=arm.com, inertia=TABLE1_INERTIA)
    _raises(r"link 2: invalid inertia tensor", lambda: ArmModel(**fields))
    fields["inertia"] = arm.inertia
    assert isinstance(ArmModel(**fields), ArmModel)
