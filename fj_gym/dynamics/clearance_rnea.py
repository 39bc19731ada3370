"""Inverse dynamics of the arm with one composite body per joint (numba).

`build_chain` models a joint with clearance as three 1-DOF bodies: two
massless prismatic bodies along the bearing-plane directions u, w, then the
revolute link body. The generic `rnea_into` then spends two thirds of its work
propagating motion through, and forces back through, bodies that carry no
mass. Here each joint is one body with a composite 3-DOF joint

    parent frame --(fixed R0, p0)--> bearing frame --(translate e = e_u·u + e_w·w)-->
        --(rotate q about the joint axis a)--> link frame,

so a 6-joint arm is 6 bodies instead of up to 18. The motion of the two
prismatic coordinates enters the forward pass as an offset of the joint
origin, and their generalized forces u·f, w·f come out of the backward pass
from the joint force that is transmitted to the parent anyway. The result is
the same τ as `rnea_into` on the chain (to rounding), for any mix of joints
with clearance and ideal joints.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from .chain import PRISMATIC, REVOLUTE, _axis_rotation_into, _cross, _mul, _mul_t, make_workspace


def eccentricity_directions(chain, rev_index, ecc_index) -> np.ndarray:
    """Per joint, the eccentricity directions (R0·u, R0·w) in parent-link axes, shape (J, 2, 3);
    zeros for an ideal joint. This is the only constant `clearance_rnea_into` needs beyond
    the chain and its index arrays; everything else is read from the chain, because each
    array added to the system is passed along on every compiled call that takes it.

    Checks that the chain has the layout the composite-joint recursion assumes:
    a serial chain in which every joint is either one revolute body, or a
    massless prismatic u body (carrying the joint's fixed transform), a massless
    prismatic w body and a revolute body with identity fixed transforms,
    consecutive and in joint order, together covering every coordinate.
    """
    parent, joint_type, axis, rot_fix, pos_fix, mass = chain[:6]
    n_body = parent.shape[0]
    if not np.array_equal(parent, np.arange(n_body) - 1):
        raise ValueError("composite joints need a serial chain (parent[b] = b - 1)")
    directions = np.zeros((rev_index.shape[0], 2, 3))
    next_body = 0
    for j in range(rev_index.shape[0]):
        r = int(rev_index[j])
        iu, iw = int(ecc_index[j, 0]), int(ecc_index[j, 1])
        if iu >= 0:
            if (iu, iw, r) != (next_body, next_body + 1, next_body + 2):
                raise ValueError(f"joint {j}: bodies (u, w, link) = {(iu, iw, r)} are not consecutive from {next_body}")
            if joint_type[iu] != PRISMATIC or joint_type[iw] != PRISMATIC or mass[iu] != 0.0 or mass[iw] != 0.0:
                raise ValueError(f"joint {j}: eccentricity bodies must be massless and prismatic")
            for b in (iw, r):
                if not (np.array_equal(rot_fix[b], np.eye(3)) and not pos_fix[b].any()):
                    raise ValueError(f"joint {j}: body {b} must have an identity fixed transform")
            directions[j, 0] = rot_fix[iu] @ axis[iu]
            directions[j, 1] = rot_fix[iu] @ axis[iw]  # the w body's axes are the u body's
        elif iw >= 0 or r != next_body:
            raise ValueError(f"joint {j}: link body {r} is not next in the chain ({next_body})")
        if joint_type[r] != REVOLUTE:
            raise ValueError(f"joint {j}: body {r} must be revolute")
        next_body = r + 1
    if next_body != n_body:
        raise ValueError(f"chain has {n_body} bodies but the joints cover {next_body}")
    return directions


@njit(cache=True)
def clearance_rnea_into(chain, rev_index, ecc_index, ecc_directions, ws, q, qd, qdd, gravity, tool_body, tool_point,
                        tool_force_world, tau):
    """τ = M(q)q̈ + C(q,q̇)q̇ + g(q) − J_toolᵀ F_tool written into tau [N·m or N].

    The same result and contract as `rnea_into(chain, ws, q, qd, qdd, ...)`
    for a chain built by `build_chain`, with its coordinate indices rev_index
    (J,) and ecc_index (J, 2) and `eccentricity_directions` of it: q, q̇, q̈
    and tau are chain coordinates (angles [rad], eccentricities [m] and their
    rates), tool_force_world (3,) [N] acts at tool_point [m] in the frame of
    chain body tool_body, which must be a link (revolute) body; tool_body < 0
    means no tool force. ws is the chain's workspace (`make_workspace`); rows
    0..J−1 of its rotation, origin and wrench arrays are overwritten.
    Allocates nothing.

    Long: one forward and one backward pass over the links, with the eccentricity bodies folded
    in on the way; it runs in every residual evaluation and keeps the motion in scalar locals
    (it allocates nothing), which a split would have to pass through calls or scratch arrays.
    """
    axis, rot_fix, pos_fix = chain.axis, chain.rot_fix, chain.pos_fix
    mass, com, inertia = chain.mass, chain.com, chain.inertia
    rot, pos, wrench = ws[0], ws[1], ws[3]
    n_joint = rev_index.shape[0]
    # Motion of the parent link frame in its own axes: ω, origin velocity v,
    # α, origin acceleration a (the base accelerates at −g instead of gravity acting).
    wx = wy = wz = vx = vy = vz = alx = aly = alz = 0.0
    ax_, ay_, az_ = -gravity[0], -gravity[1], -gravity[2]
    for j in range(n_joint):
        b = rev_index[j]  # the link body
        iu = ecc_index[j, 0]
        origin = iu if iu >= 0 else b  # the body that carries the joint's fixed transform (R0, p0)
        r = rot[j]
        _axis_rotation_into(axis[b], q[b], rot_fix[origin], r)  # parent -> link axes: R0·Rot(a, q)
        # Link origin d = p0 + R0 e in parent axes, and the eccentricity rate and
        # acceleration there (R0 u, R0 w are constants).
        dx, dy, dz = pos_fix[origin, 0], pos_fix[origin, 1], pos_fix[origin, 2]
        edx = edy = edz = eddx = eddy = eddz = 0.0
        if iu >= 0:
            iw = ecc_index[j, 1]
            u0, u1, u2 = ecc_directions[j, 0, 0], ecc_directions[j, 0, 1], ecc_directions[j, 0, 2]
            w0, w1, w2 = ecc_directions[j, 1, 0], ecc_directions[j, 1, 1], ecc_directions[j, 1, 2]
            eu, ew = q[iu], q[iw]
            dx, dy, dz = dx + u0 * eu + w0 * ew, dy + u1 * eu + w1 * ew, dz + u2 * eu + w2 * ew
            eu, ew = qd[iu], qd[iw]
            edx, edy, edz = u0 * eu + w0 * ew, u1 * eu + w1 * ew, u2 * eu + w2 * ew
            eu, ew = qdd[iu], qdd[iw]
            eddx, eddy, eddz = u0 * eu + w0 * ew, u1 * eu + w1 * ew, u2 * eu + w2 * ew
        pos[j, 0], pos[j, 1], pos[j, 2] = dx, dy, dz
        # Carry the parent motion to the link origin, which moves at ė relative to
        # the parent: v + ω×d + ė, a + α×d + ω×(ω×d + 2ė) + ë (Coriolis of ė included).
        cx, cy, cz = _cross(wx, wy, wz, dx, dy, dz)
        vx, vy, vz = vx + cx + edx, vy + cy + edy, vz + cz + edz
        tx, ty, tz = _cross(alx, aly, alz, dx, dy, dz)
        sx, sy, sz = _cross(wx, wy, wz, cx + 2.0 * edx, cy + 2.0 * edy, cz + 2.0 * edz)
        ax_, ay_, az_ = ax_ + tx + sx + eddx, ay_ + ty + sy + eddy, az_ + tz + sz + eddz
        # Into link axes, then add the joint rotation.
        wx, wy, wz = _mul_t(r, wx, wy, wz)
        vx, vy, vz = _mul_t(r, vx, vy, vz)
        alx, aly, alz = _mul_t(r, alx, aly, alz)
        ax_, ay_, az_ = _mul_t(r, ax_, ay_, az_)
        kx, ky, kz = axis[b, 0], axis[b, 1], axis[b, 2]
        rate, accel = qd[b], qdd[b]
        gx, gy, gz = _cross(wx, wy, wz, kx * rate, ky * rate, kz * rate)
        alx, aly, alz = alx + kx * accel + gx, aly + ky * accel + gy, alz + kz * accel + gz
        wx, wy, wz = wx + kx * rate, wy + ky * rate, wz + kz * rate
        # Link's own wrench (moment about its origin, force), link axes.
        m = mass[b]
        if m > 0.0:
            c = com[b]
            t1x, t1y, t1z = _cross(alx, aly, alz, c[0], c[1], c[2])
            t2x, t2y, t2z = _cross(wx, wy, wz, c[0], c[1], c[2])
            t3x, t3y, t3z = _cross(wx, wy, wz, t2x, t2y, t2z)
            fx, fy, fz = m * (ax_ + t1x + t3x), m * (ay_ + t1y + t3y), m * (az_ + t1z + t3z)
            iwx, iwy, iwz = _mul(inertia[b], wx, wy, wz)
            iax, iay, iaz = _mul(inertia[b], alx, aly, alz)
            gx, gy, gz = _cross(wx, wy, wz, iwx, iwy, iwz)
            hx, hy, hz = _cross(c[0], c[1], c[2], fx, fy, fz)
            wrench[j, 0], wrench[j, 1], wrench[j, 2] = iax + gx + hx, iay + gy + hy, iaz + gz + hz
            wrench[j, 3], wrench[j, 4], wrench[j, 5] = fx, fy, fz
        else:
            wrench[j, :] = 0.0
    if tool_body >= 0 and (tool_force_world[0] != 0.0 or tool_force_world[1] != 0.0 or tool_force_world[2] != 0.0):
        tool_joint = -1
        for j in range(n_joint):
            if rev_index[j] == tool_body:
                tool_joint = j
        if tool_joint < 0:
            raise ValueError("tool_body must be a link (revolute) body of the chain")
        # World force into tool-link axes one joint at a time (cheaper than composing rotations).
        fx, fy, fz = tool_force_world[0], tool_force_world[1], tool_force_world[2]
        for j in range(tool_joint + 1):
            fx, fy, fz = _mul_t(rot[j], fx, fy, fz)
        hx, hy, hz = _cross(tool_point[0], tool_point[1], tool_point[2], fx, fy, fz)
        wrench[tool_joint, 0] -= hx
        wrench[tool_joint, 1] -= hy
        wrench[tool_joint, 2] -= hz
        wrench[tool_joint, 3] -= fx
        wrench[tool_joint, 4] -= fy
        wrench[tool_joint, 5] -= fz
    # Backward pass; (n, f) is the wrench the child link exerts through its joint,
    # in this link's axes about this link's origin.
    nx = ny = nz = fx = fy = fz = 0.0
    for j in range(n_joint - 1, -1, -1):
        nx, ny, nz = nx + wrench[j, 0], ny + wrench[j, 1], nz + wrench[j, 2]
        fx, fy, fz = fx + wrench[j, 3], fy + wrench[j, 4], fz + wrench[j, 5]
        b = rev_index[j]
        tau[b] = axis[b, 0] * nx + axis[b, 1] * ny + axis[b, 2] * nz
        r = rot[j]
        fx, fy, fz = _mul(r, fx, fy, fz)
        mx, my, mz = _mul(r, nx, ny, nz)
        hx, hy, hz = _cross(pos[j, 0], pos[j, 1], pos[j, 2], fx, fy, fz)
        nx, ny, nz = mx + hx, my + hy, mz + hz
        iu = ecc_index[j, 0]
        if iu >= 0:
            # The massless u, w bodies pass the force on unchanged: their
            # generalized forces are its components along u and w.
            u_dir, w_dir = ecc_directions[j, 0], ecc_directions[j, 1]
            tau[iu] = u_dir[0] * fx + u_dir[1] * fy + u_dir[2] * fz
            tau[ecc_index[j, 1]] = w_dir[0] * fx + w_dir[1] * fy + w_dir[2] * fz


@njit(cache=True)
def clearance_rnea(chain, rev_index, ecc_index, ecc_directions, q, qd, qdd, gravity, tool_body, tool_point,
                   tool_force_world):
    """Allocating convenience form of clearance_rnea_into."""
    tau = np.empty(q.shape[0])
    clearance_rnea_into(chain, rev_index, ecc_index, ecc_directions, make_workspace(q.shape[0]), q, qd, qdd,
                        gravity, tool_body, tool_point, tool_force_world, tau)
    return tau
