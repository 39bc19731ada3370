"""URDF import (`fj_gym.model.from_urdf`): the round trip of the paper arm, public arms no one here
wrote cross-checked against Pinocchio and MuJoCo, their clearance closed loop, and the errors.

The public arms come from the `example-robot-data` package (its URDFs, not its loaders): the
UR5 (six revolute joints, fixed tool frames), the Franka Panda (seven revolute joints and two
prismatic fingers: one joint and the fingers locked) and the Kinova Jaco j2s6s200 (continuous
joints, massive finger links fixed to link 6). Each reference engine loads the same URDF file
with its own parser, the whole tree, locked joints included; the locked joints are set to their
lock positions and the free joints' rows and columns compared.
"""
from __future__ import annotations

import importlib.metadata
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("yourdfpy")

from fj_gym.dynamics import rigid_bias, rigid_gravity, rigid_mass_matrix
from fj_gym.model import ArmModel, from_urdf
from fj_gym.model.kinematics import rpy_matrix
from fj_gym.model.urdf import urdf_string
from fj_gym.model.urdf_import import home_joint_inertia, rotation_rpy
from fj_gym.presets import paper_arm

N_STATES = 20
RTOL = 1e-12  # against the independent engines; measured: < 4e-15 relative


def _states(seed, n=N_STATES):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield rng.uniform(-np.pi, np.pi, 6), rng.uniform(-3.0, 3.0, 6)


def _relative_error(ours, ref) -> float:
    ours, ref = np.asarray(ours), np.asarray(ref)
    assert ours.shape == ref.shape
    scale = np.abs(ref).max()
    assert scale > 0.0, "degenerate reference"
    return float(np.abs(ours - ref).max() / scale)


# ------------------------------------------------------------------ helpers
def test_rotation_rpy_reproduces_rotations_also_at_gimbal_lock():
    rng = np.random.default_rng(5)
    rotations = [np.linalg.qr(rng.normal(size=(3, 3)))[0] for _ in range(200)]
    rotations = [r if np.linalg.det(r) > 0 else -r for r in rotations]
    for pitch in (np.pi / 2, -np.pi / 2, np.pi / 2 - 1e-9, -np.pi / 2 + 1e-7):
        rotations += [rpy_matrix((roll, pitch, yaw)) for roll, yaw in rng.uniform(-np.pi, np.pi, (20, 2))]
    worst = max(np.abs(rpy_matrix(rotation_rpy(r)) - r).max() for r in rotations)
    assert worst < 1e-15 * 10


def test_home_joint_inertia_is_the_rigid_mass_matrix_diagonal():
    rng = np.random.default_rng(3)
    arm = paper_arm(payload_kg=2.0).replace(origin_rpy=rng.uniform(-np.pi, np.pi, (6, 3)),
                                             com=rng.uniform(-0.1, 0.1, (6, 3)))
    expected = np.diag(rigid_mass_matrix(arm, np.zeros(6)))
    assert _relative_error(home_joint_inertia(arm), expected) < 1e-14


# --------------------------------------------------------------- round trip
def _written(tmp_path, text, name="arm.urdf"):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize("payload_kg", [0.0, 2.5])
def test_paper_arm_round_trip_is_exact(tmp_path, payload_kg):
    """Export, import: the same bodies and joints bit for bit, so the same rigid dynamics.

    An exported payload is lumped into link 6's inertial, so it comes back as part of link 6."""
    arm = paper_arm(payload_kg=payload_kg)
    back = from_urdf(_written(tmp_path, urdf_string(arm)))
    for name in ("origin_xyz", "origin_rpy", "axis", "tool_xyz", "gravity", "clearance", "stiffness",
                 "bearing_radius", "gear_ratio", "torque_constant"):
        np.testing.assert_array_equal(getattr(back, name), getattr(arm, name), err_msg=name)
    if payload_kg == 0.0:
        for name in ("mass", "com", "inertia"):
            np.testing.assert_array_equal(getattr(back, name), getattr(arm, name), err_msg=name)
        # The default damping follows the paper preset's rule; M_jj(0) is summed in another order.
        np.testing.assert_allclose(back.damping, arm.damping, rtol=1e-14)
    for q, qd in _states(11):
        np.testing.assert_array_equal(rigid_mass_matrix(back, q), rigid_mass_matrix(arm, q))
        np.testing.assert_array_equal(rigid_gravity(back, q), rigid_gravity(arm, q))
        np.testing.assert_array_equal(rigid_bias(back, q, qd), rigid_bias(arm, q, qd))
    assert back.metadata["joints"] == [f"joint{j}" for j in range(1, 7)]
    assert back.metadata["tool_link"] == "tool0"


def test_class_method_and_continuous_joints_and_arguments(tmp_path):
    """`continuous` is the model's revolute joint; the arguments reach the ArmModel."""
    arm = paper_arm()
    text = urdf_string(arm).replace('type="revolute"', 'type="continuous"')
    back = from_urdf(_written(tmp_path, text), clearance_mm=[0.1, 0.2, 0.3, 0.0, 0.5, 0.25],
                              payload_kg=1.5, stiffness=2e4, damping=5.0, contact_law="flores")
    np.testing.assert_array_equal(back.origin_rpy, arm.origin_rpy)
    np.testing.assert_allclose(back.clearance, [1e-4, 2e-4, 3e-4, 0.0, 5e-4, 2.5e-4], rtol=1e-15)
    assert back.payload_kg == 1.5 and back.contact_law == "flores"
    np.testing.assert_array_equal(back.stiffness, 2e4)
    np.testing.assert_array_equal(back.damping, 5.0)


def test_fixed_links_and_inertial_frames_are_merged_exactly(tmp_path):
    """The paper arm rewritten: each link's mass split over the link and a fixed child (inertial
    frames rotated), and a fixed mount frame between each pair of joints. Same dynamics."""
    rng = np.random.default_rng(8)
    offsets = rng.uniform(-0.05, 0.05, (6, 3))
    # Each link's pieces sit at COM ± offset; its inertia gains 2m|offset|²·1 so that each piece's
    # own tensor, I/2 minus its parallel-axis term, still satisfies the triangle inequality.
    base = paper_arm()
    arm = base.replace(inertia=base.inertia + 2.0 * (base.mass * (offsets ** 2).sum(1))[:, None, None] * np.eye(3))
    fmt = lambda v: " ".join(repr(float(x)) for x in np.ravel(v))  # noqa: E731
    lines = ['<?xml version="1.0"?>', '<robot name="split">', '<link name="base"/>']

    def inertial(mass, com, tensor, rotation):
        t = (rotation.T @ tensor @ rotation).tolist()  # written in a frame rotated by `rotation`
        return (f'<inertial><origin xyz="{fmt(com)}" rpy="{fmt(rotation_rpy(rotation))}"/>'
                f'<mass value="{float(mass)!r}"/><inertia ixx="{t[0][0]!r}" ixy="{t[0][1]!r}" ixz="{t[0][2]!r}" '
                f'iyy="{t[1][1]!r}" iyz="{t[1][2]!r}" izz="{t[2][2]!r}"/></inertial>')

    parent = "base"
    for j in range(6):
        mount = rpy_matrix(rng.uniform(-np.pi, np.pi, 3))
        mount_xyz = rng.uniform(-0.1, 0.1, 3)
        # joint j's origin T = mount · rest, so rest = mount⁻¹ T
        rest_rotation = mount.T @ rpy_matrix(arm.origin_rpy[j])
        rest_xyz = mount.T @ (arm.origin_xyz[j] - mount_xyz)
        lines += [f'<link name="mount{j}"/>',
                  f'<joint name="fix{j}" type="fixed"><parent link="{parent}"/><child link="mount{j}"/>'
                  f'<origin xyz="{fmt(mount_xyz)}" rpy="{fmt(rotation_rpy(mount))}"/></joint>']
        # two pieces whose combined mass, COM and COM inertia are link j's
        m, c, inertia = arm.mass[j], arm.com[j], arm.inertia[j]
        offset = offsets[j]
        c1, c2 = c + offset, c - offset  # equal halves, COM kept
        shift = 0.5 * m * (offset @ offset * np.eye(3) - np.outer(offset, offset))
        piece = 0.5 * (inertia - 2.0 * shift)
        assert np.linalg.eigvalsh(piece).min() > 0
        piece_frame = rpy_matrix(rng.uniform(-np.pi, np.pi, 3))
        piece_xyz = rng.uniform(-0.1, 0.1, 3)
        # piece 2 in its own frame (fixed to link j at piece_xyz, piece_frame), inertial frame unrotated
        piece_com, piece_inertia = piece_frame.T @ (c2 - piece_xyz), piece_frame.T @ piece @ piece_frame
        lines += [f'<link name="link{j}">{inertial(0.5 * m, c1, piece, rpy_matrix(rng.uniform(-3, 3, 3)))}</link>',
                  f'<joint name="joint{j}" type="revolute"><parent link="mount{j}"/><child link="link{j}"/>'
                  f'<origin xyz="{fmt(rest_xyz)}" rpy="{fmt(rotation_rpy(rest_rotation))}"/>'
                  f'<axis xyz="{fmt(arm.axis[j])}"/><limit lower="-9" upper="9" effort="1" velocity="1"/></joint>',
                  f'<link name="piece{j}">'
                  f'{inertial(0.5 * m, piece_com, piece_inertia, np.eye(3))}'
                  f'</link>',
                  f'<joint name="piece_fix{j}" type="fixed"><parent link="link{j}"/><child link="piece{j}"/>'
                  f'<origin xyz="{fmt(piece_xyz)}" rpy="{fmt(rotation_rpy(piece_frame))}"/></joint>']
        parent = f"link{j}"
    lines += ['<link name="tool"/>', '<joint name="tool_fix" type="fixed"><parent link="link5"/>'
              f'<child link="tool"/><origin xyz="{fmt(arm.tool_xyz)}" rpy="0.3 0.2 0.1"/></joint>', "</robot>"]
    back = from_urdf(_written(tmp_path, "\n".join(lines)), tool_link="tool")
    assert sorted(back.metadata["links"][2]) == ["link2", "mount3", "piece2"]
    np.testing.assert_allclose(back.tool_xyz, arm.tool_xyz, atol=1e-15)
    worst = 0.0
    for q, qd in _states(12):
        worst = max(worst, _relative_error(rigid_mass_matrix(back, q), rigid_mass_matrix(arm, q)),
                    _relative_error(rigid_gravity(back, q), rigid_gravity(arm, q)),
                    _relative_error(rigid_bias(back, q, qd), rigid_bias(arm, q, qd)))
    assert worst < RTOL


# ------------------------------------------------------------------- errors
def _paper_text():
    return urdf_string(paper_arm())


def _edit_joint(text, name, **attributes):
    root = ET.fromstring(text)
    joint = next(j for j in root.findall("joint") if j.get("name") == name)
    for key, value in attributes.items():
        joint.set(key, value)
    return ET.tostring(root, encoding="unicode")


def _add(text, xml):
    return text.replace("</robot>", xml + "\n</robot>")


_EXTRA_LINK = ('<link name="extra"><inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" '
               'iyz="0" izz="0.01"/></inertial></link>')


@pytest.mark.parametrize("edit, kwargs, message", [
    (lambda t: _edit_joint(t, "joint3", type="prismatic"), {},
     r"joint 'joint3': type 'prismatic' is not supported .*locked_joints=\{'joint3'"),
    (lambda t: _edit_joint(t, "joint2", type="floating"), {}, r"joint 'joint2': type 'floating' is not supported"),
    (lambda t: _edit_joint(t, "joint6", type="fixed"), {},
     r"found 5 moving revolute joints \['joint1', .*'joint5'\]; the model has 6"),
    (lambda t: _add(t, _EXTRA_LINK + '<joint name="joint7" type="revolute"><parent link="tool0"/>'
                    '<child link="extra"/><axis xyz="0 0 1"/></joint>'), {},
     r"found 7 moving revolute joints .*'joint7'\]; the model has 6: lock 1 of them"),
    (lambda t: _add(t, _EXTRA_LINK + '<joint name="side" type="revolute"><parent link="link3"/>'
                    '<child link="extra"/><axis xyz="0 0 1"/></joint>'), {},
     r"branching tree: joints 'joint4' and 'side' both move on link 'link3'"),
    (lambda t: re.sub(r'<link name="link4">.*?</link>', '<link name="link4"/>', t, flags=re.S), {},
     r"link 'link4' \(moved by joint 'joint4'\): no mass"),
    (lambda t: t.replace('izz="0.019"', 'izz="0.5"'), {},
     r"link 'link1': invalid inertia tensor: principal moments violate the triangle inequality"),
    (lambda t: _add(t, _EXTRA_LINK + '<joint name="j7" type="revolute"><parent link="tool0"/>'
                    '<child link="extra"/><axis xyz="0 0 1"/><mimic joint="joint6"/></joint>'),
     {"locked_joints": {"joint1": 0.0}}, r"joint 'j7' mimics joint 'joint6'"),
    (lambda t: t, {"locked_joints": {"nope": 0.0}}, r"locked_joints: no joint named 'nope'"),
    (lambda t: t, {"locked_joints": {"tool_joint": 0.0}}, r"locked_joints: joint 'tool_joint' is 'fixed'"),
    (lambda t: t, {"tool_link": "link3"}, r"tool_link: link 'link3' is not fixed to the last moving link 'link6'"),
    (lambda t: _add(t, '<link name="flange"/><joint name="f" type="fixed"><parent link="link6"/>'
                    '<child link="flange"/><origin xyz="0 0 0.3"/></joint>'), {},
     r"tool_link: the last moving link 'link6' has several end links at different points \(flange, tool0\)"),
    (lambda t: t, {"mass": np.ones(6)}, r"mass: comes from the URDF"),
    (lambda t: t, {"stiffnes": 1.0}, r"unknown ArmModel fields: \['stiffnes'\]"),
    (lambda t: t, {"clearance_mm": -0.1}, r"clearance_mm: joint 1: clearance must be finite and >= 0"),
    (lambda t: t, {"clearance_mm": 30.0}, r"joint 1: clearance .* must be smaller than the bearing radius"),
    (lambda t: _add(t, '<link name="loose"/>'), {}, r"one root link, found \['base_link', 'loose'\]"),
    (lambda t: "this is not XML", {}, r"arm.urdf: not a readable URDF"),
])
def test_unsupported_urdfs_name_the_joint_or_link(tmp_path, edit, kwargs, message):
    path = _written(tmp_path, edit(_paper_text()))
    with pytest.raises(ValueError, match=message):
        from_urdf(path, **kwargs)


def test_the_model_imports_without_the_urdf_reader_and_from_urdf_says_what_to_install(tmp_path, monkeypatch):
    code = "import sys, fj_gym.model; print('yourdfpy' in sys.modules, 'trimesh' in sys.modules)"
    result = subprocess.run([sys.executable, "-c", code], cwd=Path(__file__).resolve().parents[1], capture_output=True,
                            text=True, check=True)
    assert result.stdout.split() == ["False", "False"]  # the reader loads when from_urdf runs
    monkeypatch.setitem(sys.modules, "yourdfpy", None)  # as if it were not installed
    with pytest.raises(ImportError, match=r"pip install 'fj-gym\[urdf\]'"):
        from_urdf(_written(tmp_path, _paper_text()))


def test_a_missing_file_is_named(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"URDF not found: .*missing\.urdf"):
        from_urdf(tmp_path / "missing.urdf")


# -------------------------------------------------------------- public arms
def _robots_dir():
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        pytest.skip("example-robot-data is not installed")
    path = dist.locate_file("cmeel.prefix/share/example-robot-data/robots")
    if not path.is_dir():
        pytest.skip(f"example-robot-data: no robots folder at {path}")
    return path


# name: (URDF in example-robot-data, from_urdf arguments, a pose inside the joint limits to move about)
PUBLIC_ARMS = {
    "ur5": ("ur_description/urdf/ur5_robot.urdf", {"tool_link": "tool0"}, (0.3, -1.5, 0.0, -1.55, 0.5, 0.1)),
    # 7 DOF: the redundant upper-arm roll (joint 3) is locked, here off zero to exercise the
    # locked rotation; the fingers are locked half open.
    "panda": ("panda_description/urdf/panda.urdf",
              {"tool_link": "panda_hand_tcp",
               "locked_joints": {"panda_joint3": 0.3, "panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02}},
              (0.0, -0.5, -2.0, 0.3, 1.8, 0.5)),
    "kinova": ("kinova_description/robots/kinova.urdf", {"tool_link": "j2s6s200_end_effector"},
               (0.0, 2.9, 1.3, -2.1, 1.4, 0.0)),
}


def _public_arm(name, **kwargs):
    relative, arguments, _ = PUBLIC_ARMS[name]
    path = _robots_dir() / relative
    return path, from_urdf(path, **arguments, **kwargs), arguments.get("locked_joints", {})


def _positions(arm, locked, q, qd):
    """Joint name → (position, velocity): the arm's six joints at q, q̇, the locked ones at rest."""
    out = {name: (value, 0.0) for name, value in locked.items()}
    out.update({name: (q[k], qd[k]) for k, name in enumerate(arm.metadata["joints"])})
    return out


def _pinocchio_terms(model, data, arm, locked, q, qd):
    pin = pytest.importorskip("pinocchio")
    q_full, v_full = pin.neutral(model), np.zeros(model.nv)
    for joint_id in range(1, model.njoints):
        joint = model.joints[joint_id]
        position, velocity = _positions(arm, locked, q, qd)[model.names[joint_id]]
        if joint.nq == 2:  # continuous joint: (cos, sin)
            q_full[joint.idx_q:joint.idx_q + 2] = np.cos(position), np.sin(position)
        else:
            q_full[joint.idx_q] = position
        v_full[joint.idx_v] = velocity
    rows = [model.joints[model.getJointId(name)].idx_v for name in arm.metadata["joints"]]
    mass = pin.crba(model, data, q_full).copy()
    mass = np.triu(mass) + np.triu(mass, 1).T  # CRBA fills the upper triangle
    gravity = pin.computeGeneralizedGravity(model, data, q_full).copy()
    bias = pin.rnea(model, data, q_full, v_full, np.zeros(model.nv)).copy()
    return mass[np.ix_(rows, rows)], gravity[rows], bias[rows]


def _mujoco_model(path):
    """MuJoCo's URDF import of the file, meshes removed (the inertials are given; MuJoCo must not
    derive them from geometry or balance them, and static bodies are kept apart, not fused)."""
    mujoco = pytest.importorskip("mujoco")
    root = ET.parse(path).getroot()
    for link in root.findall("link"):
        for tag in ("visual", "collision"):
            for element in link.findall(tag):
                link.remove(element)
    extension = ET.SubElement(root, "mujoco")
    ET.SubElement(extension, "compiler", {"fusestatic": "false", "discardvisual": "true",
                                          "inertiafromgeom": "false", "balanceinertia": "false"})
    return mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode"))


def _mujoco_terms(model, data, arm, locked, q, qd):
    import mujoco

    positions = _positions(arm, locked, q, qd)
    for joint_id in range(model.njnt):
        position, velocity = positions[model.joint(joint_id).name]
        data.qpos[model.jnt_qposadr[joint_id]] = position
        data.qvel[model.jnt_dofadr[joint_id]] = velocity
    rows = [model.jnt_dofadr[model.joint(name).id] for name in arm.metadata["joints"]]
    mujoco.mj_forward(model, data)
    mass = np.zeros((model.nv, model.nv))
    try:
        mujoco.mj_fullM(model, data, mass)  # MuJoCo >= 4
    except TypeError:
        mujoco.mj_fullM(model, mass, data.qM)
    bias = data.qfrc_bias.copy()  # C(q, q̇)q̇ + g
    data.qvel[:] = 0.0
    mujoco.mj_forward(model, data)
    return mass[np.ix_(rows, rows)], data.qfrc_bias[rows].copy(), bias[rows]


def _worst_errors(arm, reference_terms, seed):
    worst, velocity_share = np.zeros(3), 0.0
    for q, qd in _states(seed):
        m_ref, g_ref, b_ref = reference_terms(q, qd)
        worst = np.maximum(worst, [_relative_error(rigid_mass_matrix(arm, q), m_ref),
                                   _relative_error(rigid_gravity(arm, q), g_ref),
                                   _relative_error(rigid_bias(arm, q, qd), b_ref)])
        velocity_share = max(velocity_share, np.abs(b_ref - g_ref).max() / np.abs(g_ref).max())
    # the velocity terms must be exercised, not swamped by gravity
    assert velocity_share > 0.1
    return worst


@pytest.mark.pinocchio
@pytest.mark.parametrize("name", list(PUBLIC_ARMS))
def test_public_arm_rigid_dynamics_match_pinocchio(name):
    pin = pytest.importorskip("pinocchio")
    path, arm, locked = _public_arm(name)
    model = pin.buildModelFromUrdf(str(path))
    np.testing.assert_array_equal(model.gravity.linear, arm.gravity)
    data = model.createData()
    worst = _worst_errors(arm, lambda q, qd: _pinocchio_terms(model, data, arm, locked, q, qd), seed=21)
    assert worst.max() < RTOL, f"relative errors M, g, Cq̇+g: {worst}"


@pytest.mark.parametrize("name", list(PUBLIC_ARMS))
def test_public_arm_rigid_dynamics_match_mujoco(name):
    mujoco = pytest.importorskip("mujoco")
    path, arm, locked = _public_arm(name)
    model = _mujoco_model(path)
    np.testing.assert_array_equal(model.opt.gravity, arm.gravity)
    data = mujoco.MjData(model)
    worst = _worst_errors(arm, lambda q, qd: _mujoco_terms(model, data, arm, locked, q, qd), seed=22)
    assert worst.max() < RTOL, f"relative errors M, g, Cq̇+g: {worst}"


def test_the_panda_needs_its_surplus_joints_locked():
    path = _robots_dir() / PUBLIC_ARMS["panda"][0]
    with pytest.raises(ValueError, match=r"joint 'panda_finger_joint1': type 'prismatic' is not supported"):
        from_urdf(path)
    fingers = {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}
    with pytest.raises(ValueError, match=r"found 7 moving revolute joints .*lock 1 of them"):
        from_urdf(path, locked_joints=fingers)
    with pytest.raises(ValueError, match=r"several end links .*panda_hand_tcp"):
        from_urdf(path, locked_joints={**fingers, "panda_joint7": 0.0})
    arm = from_urdf(path, locked_joints={**fingers, "panda_joint7": 0.0}, tool_link="panda_hand_tcp")
    assert arm.metadata["joints"] == [f"panda_joint{j}" for j in range(1, 7)]
    assert "panda_hand" in arm.metadata["links"][5]  # the hand rides on link 6 once joint 7 is locked


@pytest.mark.parametrize("name", list(PUBLIC_ARMS))
def test_public_arm_closed_loop_with_clearance_is_finite(name):
    """No PID, 0.25 mm clearance in every joint, the paper motion about a pose of the arm's own and
    an impact sized to these arms (20 N; the paper arm's 200 N is an integrator failure on the UR5
    and the Kinova at the default step control): the run finishes, finite, with journal impacts."""
    from fj_gym.task.arm_episode import run_arm
    from fj_gym.task.scenario import make_scenario

    _, plant, _ = _public_arm(name)
    _, nominal, _ = _public_arm(name, clearance_mm=0.0)
    scenario = make_scenario("short", duration_s=0.6, impact_time_s=0.36, ramp_s=0.24, impact_peak_N=20.0,
                             q0=PUBLIC_ARMS[name][2])
    traj = run_arm(scenario, plant, nominal)
    assert not traj.diverged, traj.diverged_cause
    assert traj.t[-1] == pytest.approx(scenario.duration_s)
    for field in ("q", "spring_torque", "voltage", "current", "normal_force", "tool_position"):
        assert np.all(np.isfinite(getattr(traj, field))), field
    assert traj.contact_events.sum() > 0, "the clearances must be exercised"
    assert np.abs(traj.q - traj.x_d).max() < 0.05  # tracks the reference [rad]


def test_evaluate_arm_on_the_paper_arms_is_evaluate():
    """The own-arm scoring path, given the paper preset's arms, reproduces the task's own bit for bit."""
    from fj_gym.task.arm_episode import evaluate_arm
    from fj_gym.task.episode import evaluate
    from fj_gym.task.scenario import make_scenario

    scenario = make_scenario("short", duration_s=0.6, impact_time_s=0.36, ramp_s=0.24)
    records = []
    for metrics, _ in (evaluate(scenario, (2.0, 1.0, 2.0)),
                       evaluate_arm(scenario, scenario.arm(), scenario.nominal_arm(), (2.0, 1.0, 2.0))):
        record = metrics.to_dict()
        record["extra"].pop("wall_s")
        records.append(record)
    assert not records[0]["diverged"] and records[0] == records[1]


def test_a_public_arm_is_scored_with_pid():
    """The UR5 with PID gains gets a finite cost J, normalised by its own no-PID run (J = 1)."""
    from fj_gym.task.arm_episode import evaluate_arm
    from fj_gym.task.scenario import make_scenario

    _, plant, _ = _public_arm("ur5")
    _, nominal, _ = _public_arm("ur5", clearance_mm=0.0)
    scenario = make_scenario("short", duration_s=0.6, impact_time_s=0.36, ramp_s=0.24, impact_peak_N=20.0)
    untuned, _ = evaluate_arm(scenario, plant, nominal)
    assert not untuned.diverged and untuned.cost == pytest.approx(1.0)
    tuned, traj = evaluate_arm(scenario, plant, nominal, (2.0, 1.0, 2.0))
    assert not tuned.diverged and np.isfinite(tuned.cost) and tuned.cost != untuned.cost
