"""URDF import: an `ArmModel` from the serial chain of a URDF file.

The URDF is read by yourdfpy (the optional extra ``fj-gym[urdf]``; imported
only when `from_urdf` runs). A URDF gives the kinematics and the rigid bodies;
everything else (joint springs, clearances and bearings, contact and friction
laws, motors, payload, gravity) takes the paper arm's values unless given.

How URDF maps onto the model (the model's conventions are those of the URDF
export, `urdf.py`: joint origin xyz/rpy in the parent link frame, rpy =
Rz·Ry·Rx, axis in the joint frame, link frame = joint frame, COM and COM
inertia in link axes):

- The movable joints must be exactly six revolute joints on one path from the
  root link. ``continuous`` joints are accepted as revolute: the model's joint
  angles are unbounded and it holds no joint limits, so the two types are the
  same joint to it. Prismatic, floating and planar joints, and any surplus
  revolute joint (a 7-DOF arm, a gripper), must be locked with
  ``locked_joints={name: position}``: a locked joint becomes a fixed joint at
  that position [rad or m].
- Fixed (and locked) joints are merged: a link fixed to a moving link joins
  that link's rigid body (mass, COM and inertia combined exactly); the next
  moving joint's origin is composed through them. Links fixed to the root are
  the base, which does not move: their inertials are not used. The base frame
  (where `gravity` is written) is the root link's frame.
- The tool point is the origin of `tool_link`, a link fixed to the last
  moving link; by default the end of that link's fixed subtree (its single
  leaf, or several leaves at one point), or the last link's own origin when
  nothing is fixed to it.
- Joint axes are normalised. Joint limits, URDF <dynamics> damping and
  friction, effort and velocity limits, visuals and collisions are not read.

Unsupported URDFs raise ValueError naming the joint or link: branching moving
chains, a number of moving joints other than six, unsupported joint types,
mimic joints left moving, moving links without mass, non-physical inertias.
"""
from __future__ import annotations

import math
import os

import numpy as np

from .arm import N_JOINTS, ArmModel, checked_number, checked_vector
from .inertia import inertia_violations
from .kinematics import rpy_matrix, tool_payload_lumped

#: URDF joint types that the model's joints are (continuous = revolute without limits).
REVOLUTE_TYPES = ("revolute", "continuous")
#: Joint types that can be locked at a position (revolute angle [rad], prismatic displacement [m]).
LOCKABLE_TYPES = ("revolute", "continuous", "prismatic")
#: ArmModel fields that the URDF gives: not accepted as overrides.
URDF_FIELDS = ("origin_xyz", "origin_rpy", "axis", "tool_xyz", "mass", "com", "inertia")

_AXIS_TOL = 1e-12


def rotation_rpy(rotation) -> np.ndarray:
    """URDF roll, pitch, yaw [rad] of a rotation matrix: R = Rz(yaw) Ry(pitch) Rx(roll).

    Robust at pitch = ±π/2: yaw is taken from the first column, then roll and pitch from
    Rz(yaw)ᵀR = Ry(pitch)Rx(roll), so `rpy_matrix(rotation_rpy(R))` reproduces R to rounding
    however ill-determined yaw itself is.
    """
    rotation = np.asarray(rotation, dtype=float)
    yaw = math.atan2(rotation[1, 0], rotation[0, 0])
    cy, sy = math.cos(yaw), math.sin(yaw)
    rest = np.array([[cy, sy, 0.0], [-sy, cy, 0.0], [0.0, 0.0, 1.0]]) @ rotation  # Ry(pitch) Rx(roll)
    pitch = math.atan2(-rest[2, 0], rest[0, 0])
    roll = math.atan2(-rest[1, 2], rest[1, 1])
    return np.array([roll, pitch, yaw])


def home_joint_inertia(arm) -> np.ndarray:
    """Diagonal of the rigid mass matrix at q = 0, M_jj(0) (6,) [kg·m²], payload included.

    M_jj is the inertia of everything beyond joint j about joint j's axis (composite rigid body):
    Σ_{k≥j} aⱼᵀ I_k aⱼ + m_k |aⱼ × (c_k − p_j)|², all in base coordinates at the home pose. It sets the
    paper arm's default spring damping (see `from_urdf`), here in the model layer, below the dynamics.
    """
    mass, com, inertia = tool_payload_lumped(arm)
    rotation, position = np.eye(3), np.zeros(3)
    axes, points, coms, inertias = [], [], [], []
    for j in range(N_JOINTS):
        position = position + rotation @ arm.origin_xyz[j]
        rotation = rotation @ rpy_matrix(arm.origin_rpy[j])
        axes.append(rotation @ arm.axis[j])
        points.append(position)
        coms.append(position + rotation @ com[j])
        inertias.append(rotation @ inertia[j] @ rotation.T)
    out = np.zeros(N_JOINTS)
    for j in range(N_JOINTS):
        for k in range(j, N_JOINTS):
            lever = np.cross(axes[j], coms[k] - points[j])
            out[j] += axes[j] @ inertias[k] @ axes[j] + mass[k] * (lever @ lever)
    return out


def from_urdf(path, *, tool_link: str | None = None, locked_joints: dict | None = None, clearance_mm=0.25,
              payload_kg: float = 0.0, damping_ratio: float = 0.03, **overrides) -> ArmModel:
    """An ArmModel from a URDF's serial chain of six revolute joints (see the module docstring).

    Args:
        path: the URDF file.
        tool_link: name of the link whose origin is the tool point (impact point, payload, tool
            position); it must be fixed to the last moving link. Default: see the module docstring.
        locked_joints: {joint name: position} [rad for revolute, m for prismatic]: these joints
            become fixed at that position (a 7-DOF arm's surplus joint, gripper fingers).
        clearance_mm: radial clearance per joint [mm], scalar or 6 values (paper arm: 0.25).
        payload_kg: point mass at the tool point [kg] (paper arm: 0).
        damping_ratio: sets the spring damping d_j = 2ζ·sqrt(k_j M_jj(0)), M_jj the rigid link-side
            inertia at the home pose, as the paper preset does (unless `damping` is given).
        overrides: any other ArmModel field; each defaults to the paper arm's value: stiffness
            [N·m/rad], damping [N·m·s/rad], bearing_radius [m], young_modulus [Pa], poisson,
            restitution, contact_law, approach_speed_floor [m/s], friction (mu_*, v_* [m/s]), motor
            constants (gear_ratio, rotor_inertia [kg·m²], motor_viscous [N·m·s/rad],
            torque_constant [N·m/A], resistance [Ω], inductance [H], voltage_limit [V],
            current_limit [A]), gravity [m/s²] in the root link's frame (default −9.81 along z).

    Raises:
        ValueError naming the joint or link for an unsupported or non-physical URDF, or the argument;
        FileNotFoundError for a missing file; ImportError when yourdfpy is not installed.
    """
    for name in URDF_FIELDS:
        if name in overrides:
            raise ValueError(f"{name}: comes from the URDF; edit the URDF, or change the result with "
                             f"arm.replace({name}=...)")
    if "clearance" in overrides:
        raise ValueError("clearance: pass clearance_mm [mm] (scalar or 6 values)")
    unknown = sorted(set(overrides) - {f for f in ArmModel.__dataclass_fields__} - {"metadata"})
    if unknown:
        raise ValueError(f"unknown ArmModel fields: {unknown}")
    clearance = checked_vector(clearance_mm, "clearance_mm")
    for j in range(N_JOINTS):
        if not (np.isfinite(clearance[j]) and clearance[j] >= 0):
            raise ValueError(f"clearance_mm: joint {j + 1}: clearance must be finite and >= 0 "
                             f"(got {clearance[j]!r} mm)")
    payload_kg = checked_number(payload_kg, "payload_kg")
    damping_ratio = checked_number(damping_ratio, "damping_ratio")
    if not (np.isfinite(damping_ratio) and damping_ratio >= 0):
        raise ValueError(f"damping_ratio: must be finite and >= 0 (got {damping_ratio!r})")

    robot = _read_robot(path)
    chain = _serial_chain(robot, dict(locked_joints or {}), tool_link)
    metadata = {
        "source": f"URDF {os.fspath(path)}", "robot": robot.name, "joints": chain["joints"],
        "links": chain["links"], "tool_link": chain["tool_link"], "locked_joints": chain["locked"],
        "base_links": chain["base_links"],
        "defaults": "paper arm values for everything the URDF lacks (springs, bearings, contact, motors)",
        **overrides.pop("metadata", {}),
    }
    fields = dict(chain["fields"], payload_kg=payload_kg, clearance=clearance * 1e-3, metadata=metadata)
    fields.update(overrides)
    arm = ArmModel(**fields)
    if "damping" in overrides:
        return arm
    damping = 2.0 * damping_ratio * np.sqrt(arm.stiffness * home_joint_inertia(arm))
    arm.metadata["damping"] = f"d_j = 2*{damping_ratio}*sqrt(k_j*M_jj(q=0))"
    return arm.replace(damping=damping)


# ------------------------------------------------------------------ reading
def _read_robot(path):
    """The yourdfpy Robot of the file (meshes are not loaded)."""
    try:
        import yourdfpy
    except ImportError as error:
        raise ImportError("from_urdf needs yourdfpy: pip install 'fj-gym[urdf]'") from error
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise FileNotFoundError(f"URDF not found: {path}")
    try:
        urdf = yourdfpy.URDF.load(path, build_scene_graph=False, build_collision_scene_graph=False,
                                  load_meshes=False, load_collision_meshes=False)
    except Exception as error:  # lxml and yourdfpy raise many kinds; one clear line here
        raise ValueError(f"{path}: not a readable URDF ({type(error).__name__}: {error})") from None
    return urdf.robot


def _transform(rotation=None, translation=None) -> np.ndarray:
    out = np.eye(4)
    if rotation is not None:
        out[:3, :3] = rotation
    if translation is not None:
        out[:3, 3] = translation
    return out


def _origin(matrix) -> np.ndarray:
    return np.eye(4) if matrix is None else np.asarray(matrix, dtype=float)


def _unit_axis(joint) -> np.ndarray:
    axis = np.asarray(joint.axis if joint.axis is not None else (1.0, 0.0, 0.0), dtype=float)
    norm = float(np.linalg.norm(axis))
    if not (np.all(np.isfinite(axis)) and norm > _AXIS_TOL):
        raise ValueError(f"joint {joint.name!r}: axis must be a nonzero finite vector (got {axis.tolist()})")
    return axis / norm


def _axis_rotation(axis, angle) -> np.ndarray:
    """Rotation by `angle` [rad] about the unit `axis` (Rodrigues)."""
    x, y, z = axis
    skew = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + math.sin(angle) * skew + (1.0 - math.cos(angle)) * (skew @ skew)


def _locked_motion(joint, position: float) -> np.ndarray:
    """The joint's motion at `position` as a 4x4 transform (applied after its origin)."""
    axis = _unit_axis(joint)
    if joint.type == "prismatic":
        return _transform(translation=position * axis)
    return _transform(rotation=_axis_rotation(axis, position))


def _serial_chain(robot, locked: dict, tool_link: str | None) -> dict:
    """ArmModel kinematic and inertial fields of the robot's serial chain, and what was merged.

    Long: one walk from the root to the tool, checking each joint as it is met (so an error names
    the joint or link where the chain stops being one this model holds) and merging fixed and
    locked bodies on the way; split, the checks would need the walk's state passed around.
    """
    links = {link.name: link for link in robot.links}
    joints = {joint.name: joint for joint in robot.joints}
    children: dict[str, list] = {name: [] for name in links}
    parent_joint = {}
    for joint in robot.joints:
        for end in (joint.parent, joint.child):
            if end not in links:
                raise ValueError(f"joint {joint.name!r}: link {end!r} is not defined")
        if joint.child in parent_joint:
            raise ValueError(f"link {joint.child!r} is the child of two joints "
                             f"({parent_joint[joint.child].name!r}, {joint.name!r}): not a tree")
        parent_joint[joint.child] = joint
        children[joint.parent].append(joint)
    roots = [name for name in links if name not in parent_joint]
    if len(roots) != 1:
        raise ValueError(f"the URDF must have one root link, found {roots}")

    for name, position in locked.items():
        if name not in joints:
            raise ValueError(f"locked_joints: no joint named {name!r} (joints: {sorted(joints)})")
        if joints[name].type not in LOCKABLE_TYPES:
            raise ValueError(f"locked_joints: joint {name!r} is {joints[name].type!r}; only "
                             f"{', '.join(LOCKABLE_TYPES)} joints can be locked")
        locked[name] = checked_number(position, f"locked_joints[{name!r}]")
        if not math.isfinite(locked[name]):
            raise ValueError(f"locked_joints[{name!r}]: must be finite (got {position!r})")

    def moves(joint) -> bool:
        return joint.type != "fixed" and joint.name not in locked

    moving = [joint for joint in robot.joints if moves(joint)]
    for joint in moving:
        if joint.type not in REVOLUTE_TYPES:
            raise ValueError(f"joint {joint.name!r}: type {joint.type!r} is not supported (the model's joints "
                             f"are revolute); lock it at a position with locked_joints={{{joint.name!r}: ...}}")
        if joint.mimic is not None:
            raise ValueError(f"joint {joint.name!r} mimics joint {joint.mimic.joint!r}: the model's joints are "
                             f"independent; lock it with locked_joints={{{joint.name!r}: ...}}")

    # The moving joints must lie on one path from the root: walk it.
    def moving_above(link_name):
        """The first moving joint on the way from this link to the root (None: the base)."""
        while link_name in parent_joint:
            joint = parent_joint[link_name]
            if moves(joint):
                return joint
            link_name = joint.parent
        return None

    below: dict = {}
    for joint in moving:
        above = moving_above(joint.parent)
        key = above.name if above is not None else None
        if key in below:
            owner = f"link {above.child!r}" if above is not None else f"the base (root link {roots[0]!r})"
            raise ValueError(f"branching tree: joints {below[key].name!r} and {joint.name!r} both move on "
                             f"{owner}; the model is a serial chain: lock one branch with locked_joints")
        below[key] = joint
    order, key = [], None
    while key in below:
        order.append(below[key])
        key = below[key].name
    if len(order) != N_JOINTS:
        names = [joint.name for joint in order]
        hint = (f"lock {len(order) - N_JOINTS} of them with locked_joints={{name: angle}}"
                if len(order) > N_JOINTS else "the model needs six")
        raise ValueError(f"found {len(order)} moving revolute joints {names}; the model has {N_JOINTS}: {hint}")

    # Rigid bodies: each moving link with every link fixed (or locked) to it.
    def fixed_subtree(link_name):
        """(link name, 4x4 transform from the body frame to that link) for the body rooted here."""
        out, stack = [], [(link_name, np.eye(4))]
        while stack:
            name, pose = stack.pop()
            out.append((name, pose))
            for joint in children[name]:
                if joint.type == "fixed":
                    stack.append((joint.child, pose @ _origin(joint.origin)))
                elif joint.name in locked:
                    motion = _locked_motion(joint, locked[joint.name])
                    stack.append((joint.child, pose @ _origin(joint.origin) @ motion))
        return out

    base = fixed_subtree(roots[0])
    bodies = [fixed_subtree(joint.child) for joint in order]
    origin_xyz, origin_rpy, axis, mass, com, inertia = (np.zeros((N_JOINTS, 3)), np.zeros((N_JOINTS, 3)),
                                                        np.zeros((N_JOINTS, 3)), np.zeros(N_JOINTS),
                                                        np.zeros((N_JOINTS, 3)), np.zeros((N_JOINTS, 3, 3)))
    previous = base
    for j, joint in enumerate(order):
        poses = dict(previous)
        pose = poses[joint.parent] @ _origin(joint.origin)  # the joint frame in the previous body's frame
        origin_xyz[j] = pose[:3, 3]
        origin_rpy[j] = rotation_rpy(pose[:3, :3])
        axis[j] = _unit_axis(joint)
        mass[j], com[j], inertia[j] = _body_inertial(bodies[j], links, joint)
        previous = bodies[j]
    tool_name, tool_xyz = _tool_point(bodies[-1], children, tool_link, order[-1], links)
    return {
        "fields": dict(origin_xyz=origin_xyz, origin_rpy=origin_rpy, axis=axis, tool_xyz=tool_xyz, mass=mass,
                       com=com, inertia=inertia),
        "joints": [joint.name for joint in order],
        "links": [[name for name, _ in body] for body in bodies],
        "base_links": [name for name, _ in base],
        "tool_link": tool_name,
        "locked": dict(locked),
    }


def _body_inertial(body, links, joint):
    """Mass [kg], COM [m] and COM inertia [kg·m²] of the links of one body, in its frame."""
    parts = []
    for name, pose in body:
        inertial = links[name].inertial
        if inertial is None or inertial.mass is None:
            continue
        part_mass = float(inertial.mass)
        if not (math.isfinite(part_mass) and part_mass >= 0):
            raise ValueError(f"link {name!r}: mass must be finite and >= 0 (got {inertial.mass!r})")
        if part_mass == 0.0:
            continue
        tensor = np.asarray(inertial.inertia if inertial.inertia is not None else np.zeros((3, 3)), dtype=float)
        if np.any(tensor != 0.0):  # a zero tensor is a point mass
            problems = inertia_violations(tensor)
            if problems:
                raise ValueError(f"link {name!r}: invalid inertia tensor: {'; '.join(problems)}")
        frame = pose @ _origin(inertial.origin)
        rotation = frame[:3, :3]
        tensor = tensor if np.array_equal(rotation, np.eye(3)) else rotation @ tensor @ rotation.T
        parts.append((part_mass, frame[:3, 3].copy(), tensor))
    if not parts:
        raise ValueError(f"link {joint.child!r} (moved by joint {joint.name!r}): no mass: neither it nor a link "
                         f"fixed to it has an <inertial> with mass > 0")
    if len(parts) == 1:  # kept bit for bit (the round trip of the URDF export is exact)
        total, centre, combined = parts[0]
    else:
        total = sum(part[0] for part in parts)
        centre = sum(part[0] * part[1] for part in parts) / total
        combined = np.zeros((3, 3))
        for part_mass, part_com, tensor in parts:
            r = part_com - centre
            combined += tensor + part_mass * (np.dot(r, r) * np.eye(3) - np.outer(r, r))
        combined = 0.5 * (combined + combined.T)
    problems = inertia_violations(combined)
    if problems:
        merged = " with the links fixed to it" if len(body) > 1 else ""
        raise ValueError(f"link {joint.child!r} (moved by joint {joint.name!r}){merged}: invalid inertia tensor: "
                         f"{'; '.join(problems)}")
    return total, centre, combined


def _tool_point(body, children, tool_link, joint, links):
    """(tool link name, tool point [m] in the last moving link's frame)."""
    poses = dict(body)
    if tool_link is not None:
        if tool_link not in links:
            raise ValueError(f"tool_link: no link named {tool_link!r}")
        if tool_link not in poses:
            raise ValueError(f"tool_link: link {tool_link!r} is not fixed to the last moving link "
                             f"{joint.child!r} (moved by joint {joint.name!r})")
        return tool_link, poses[tool_link][:3, 3].copy()
    leaves = [name for name, _ in body if name != joint.child and not children[name]]
    if not leaves:
        return joint.child, np.zeros(3)
    points = np.array([poses[name][:3, 3] for name in leaves])
    if np.abs(points - points[0]).max() > 1e-12:
        raise ValueError(f"tool_link: the last moving link {joint.child!r} has several end links at different "
                         f"points ({', '.join(sorted(leaves))}): name the tool with tool_link=")
    return leaves[0], points[0].copy()
