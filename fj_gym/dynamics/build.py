"""Turn an ArmModel into the plain arrays that the compiled dynamics use."""
from __future__ import annotations

from collections import namedtuple

import numpy as np

from ..model.kinematics import clearance_plane, rpy_matrix, tool_payload_lumped
from .chain import PRISMATIC, REVOLUTE, Chain
from .contact import FLORES, LANKARANI_NIKRAVESH

CONTACT_LAW_IDS = {"lankarani-nikravesh": LANKARANI_NIKRAVESH, "flores": FLORES}

ChainLayout = namedtuple("ChainLayout", ["chain", "rev_index", "ecc_index", "tool_body", "tool_point"])


def build_chain(arm, ideal: bool = False) -> ChainLayout:
    """Serial chain of 1-DOF bodies for the arm.

    A joint with clearance c > 0 becomes three bodies: two massless prismatic
    bodies along the bearing-plane directions (u, w) carrying the eccentricity,
    then the revolute link body. A joint with c = 0 (or ideal=True) is a single
    revolute body: the eccentricity is locked, not stiffly penalised.

    Returns the chain tuple, the coordinate index of each revolute joint, the
    coordinate indices of each eccentricity pair (-1 for ideal joints), and the
    tool body and point.
    """
    mass, com, inertia = tool_payload_lumped(arm)
    parent, joint_type, axis, rot_fix, pos_fix, masses, coms, inertias = ([] for _ in range(8))
    rev_index = np.full(6, -1, dtype=np.int64)
    ecc_index = np.full((6, 2), -1, dtype=np.int64)

    def add(kind, ax, rot, pos, m=0.0, c=np.zeros(3), inert=np.zeros((3, 3))):
        parent.append(len(parent) - 1)
        joint_type.append(kind)
        axis.append(np.asarray(ax, dtype=float))
        rot_fix.append(rot)
        pos_fix.append(np.asarray(pos, dtype=float))
        masses.append(float(m))
        coms.append(np.asarray(c, dtype=float))
        inertias.append(np.asarray(inert, dtype=float))
        return len(parent) - 1

    for j in range(6):
        rot = rpy_matrix(arm.origin_rpy[j])
        pos = arm.origin_xyz[j]
        if not ideal and arm.clearance[j] > 0.0:
            u_dir, w_dir = clearance_plane(arm.axis[j])
            ecc_index[j, 0] = add(PRISMATIC, u_dir, rot, pos)
            ecc_index[j, 1] = add(PRISMATIC, w_dir, np.eye(3), np.zeros(3))
            rot, pos = np.eye(3), np.zeros(3)
        rev_index[j] = add(REVOLUTE, arm.axis[j], rot, pos, mass[j], com[j], inertia[j])
    chain = Chain(
        np.array(parent, dtype=np.int64), np.array(joint_type, dtype=np.int64), np.array(axis),
        np.array(rot_fix), np.array(pos_fix), np.array(masses), np.array(coms), np.array(inertias),
    )
    return ChainLayout(chain, rev_index, ecc_index, int(rev_index[5]), np.array(arm.tool_xyz, dtype=float))
