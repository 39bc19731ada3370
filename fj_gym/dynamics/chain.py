"""Recursive rigid-body dynamics of a serial chain of 1-DOF joints (numba).

A chain is a `Chain` namedtuple of plain arrays (one row per body, bodies in
order, each with a 1-DOF joint to its parent):

    parent[b]      int   parent body index, -1 for the base
    joint_type[b]  int   0 revolute, 1 prismatic
    axis[b]        (3,)  joint axis in the frame after the fixed transform
    rot_fix[b]     (3,3) fixed rotation parent -> joint frame
    pos_fix[b]     (3,)  fixed joint-frame origin in parent coordinates [m]
    mass[b]        [kg] (0 for the massless eccentricity bodies)
    com[b]         (3,)  centre of mass in the body frame [m]
    inertia[b]     (3,3) inertia about the COM in body axes [kg·m²]

Velocities are body-frame (ω, v_origin). `rnea` is the Luh–Walker–Paul
recursion, `mass_matrix` the composite-rigid-body algorithm. Both work on a
preallocated workspace (`make_workspace`) and allocate nothing per call,
because they run several times per integration step.
"""
from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

REVOLUTE = 0
PRISMATIC = 1

Chain = namedtuple("Chain", ["parent", "joint_type", "axis", "rot_fix", "pos_fix", "mass", "com", "inertia"])


@njit(cache=True)
def _cross(ax, ay, az, bx, by, bz):
    return ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx


@njit(cache=True)
def _mul(m, x, y, z):
    return (m[0, 0] * x + m[0, 1] * y + m[0, 2] * z,
            m[1, 0] * x + m[1, 1] * y + m[1, 2] * z,
            m[2, 0] * x + m[2, 1] * y + m[2, 2] * z)


@njit(cache=True)
def _mul_t(m, x, y, z):
    return (m[0, 0] * x + m[1, 0] * y + m[2, 0] * z,
            m[0, 1] * x + m[1, 1] * y + m[2, 1] * z,
            m[0, 2] * x + m[1, 2] * y + m[2, 2] * z)


@njit(cache=True)
def axis_rotation(axis, angle):
    """Rodrigues rotation matrix about a unit axis."""
    rot = np.empty((3, 3))
    _axis_rotation_into(axis, angle, np.eye(3), rot)
    return rot


@njit(cache=True)
def _axis_rotation_into(axis, angle, left, out):
    """out = left @ Rot(axis, angle)."""
    c = np.cos(angle)
    s = np.sin(angle)
    t = 1.0 - c
    x, y, z = axis[0], axis[1], axis[2]
    r00 = t * x * x + c
    r01 = t * x * y - s * z
    r02 = t * x * z + s * y
    r10 = t * x * y + s * z
    r11 = t * y * y + c
    r12 = t * y * z - s * x
    r20 = t * x * z - s * y
    r21 = t * y * z + s * x
    r22 = t * z * z + c
    for i in range(3):
        l0, l1, l2 = left[i, 0], left[i, 1], left[i, 2]
        out[i, 0] = l0 * r00 + l1 * r10 + l2 * r20
        out[i, 1] = l0 * r01 + l1 * r11 + l2 * r21
        out[i, 2] = l0 * r02 + l1 * r12 + l2 * r22


@njit(cache=True)
def transforms_into(chain, q, rot, pos):
    """Parent-to-body rotation rot[b] (body axes in parent) and origin pos[b]."""
    joint_type, axis, rot_fix, pos_fix = chain.joint_type, chain.axis, chain.rot_fix, chain.pos_fix
    for b in range(q.shape[0]):
        if joint_type[b] == REVOLUTE:
            _axis_rotation_into(axis[b], q[b], rot_fix[b], rot[b])
            pos[b, 0], pos[b, 1], pos[b, 2] = pos_fix[b, 0], pos_fix[b, 1], pos_fix[b, 2]
        else:
            rot[b, :, :] = rot_fix[b]
            s = q[b]
            dx, dy, dz = _mul(rot_fix[b], axis[b, 0] * s, axis[b, 1] * s, axis[b, 2] * s)
            pos[b, 0], pos[b, 1], pos[b, 2] = pos_fix[b, 0] + dx, pos_fix[b, 1] + dy, pos_fix[b, 2] + dz


@njit(cache=True)
def body_transforms(chain, q):
    n = q.shape[0]
    rot = np.empty((n, 3, 3))
    pos = np.empty((n, 3))
    transforms_into(chain, q, rot, pos)
    return rot, pos


@njit(cache=True)
def world_poses(chain, q):
    """World rotation and origin of every body frame."""
    parent = chain.parent
    rot, pos = body_transforms(chain, q)
    n = parent.shape[0]
    world_rot = np.empty((n, 3, 3))
    world_pos = np.empty((n, 3))
    for b in range(n):
        if parent[b] < 0:
            world_rot[b] = rot[b]
            world_pos[b] = pos[b]
        else:
            p = parent[b]
            world_rot[b] = world_rot[p] @ rot[b]
            world_pos[b] = world_pos[p] + world_rot[p] @ pos[b]
    return world_rot, world_pos


@njit(cache=True)
def rnea_into(chain, ws, q, qd, qdd, gravity, tool_body, tool_point, tool_force_world, tau):
    """τ = M(q)q̈ + C(q,q̇)q̇ + g(q) − J_toolᵀ F_tool written into tau [N·m or N].

    tool_force_world (3,) [N] acts at tool_point (body frame of tool_body);
    tool_body < 0 means no tool force.
    """
    parent, joint_type, axis = chain.parent, chain.joint_type, chain.axis
    mass, com, inertia = chain.mass, chain.com, chain.inertia
    rot, pos, kin, wrench, world_rot = ws[0], ws[1], ws[2], ws[3], ws[7]
    n = q.shape[0]
    transforms_into(chain, q, rot, pos)
    for b in range(n):
        p = parent[b]
        r = rot[b]
        px, py, pz = pos[b, 0], pos[b, 1], pos[b, 2]
        if p < 0:
            wx = wy = wz = vx = vy = vz = alx = aly = alz = 0.0
            ax_, ay_, az_ = -gravity[0], -gravity[1], -gravity[2]
        else:
            wx, wy, wz = kin[p, 0], kin[p, 1], kin[p, 2]
            vx, vy, vz = kin[p, 3], kin[p, 4], kin[p, 5]
            alx, aly, alz = kin[p, 6], kin[p, 7], kin[p, 8]
            ax_, ay_, az_ = kin[p, 9], kin[p, 10], kin[p, 11]
        # Parent motion carried to this origin (parent axes), then into body axes.
        cx, cy, cz = _cross(wx, wy, wz, px, py, pz)
        vx, vy, vz = vx + cx, vy + cy, vz + cz
        ex, ey, ez = _cross(alx, aly, alz, px, py, pz)
        fx, fy, fz = _cross(wx, wy, wz, cx, cy, cz)
        ax_, ay_, az_ = ax_ + ex + fx, ay_ + ey + fy, az_ + ez + fz
        wx, wy, wz = _mul_t(r, wx, wy, wz)
        vx, vy, vz = _mul_t(r, vx, vy, vz)
        alx, aly, alz = _mul_t(r, alx, aly, alz)
        ax_, ay_, az_ = _mul_t(r, ax_, ay_, az_)
        ux, uy, uz = axis[b, 0], axis[b, 1], axis[b, 2]
        rate, accel = qd[b], qdd[b]
        if joint_type[b] == REVOLUTE:
            gx, gy, gz = _cross(wx, wy, wz, ux * rate, uy * rate, uz * rate)
            alx, aly, alz = alx + ux * accel + gx, aly + uy * accel + gy, alz + uz * accel + gz
            wx, wy, wz = wx + ux * rate, wy + uy * rate, wz + uz * rate
        else:
            gx, gy, gz = _cross(wx, wy, wz, ux * rate, uy * rate, uz * rate)
            vx, vy, vz = vx + ux * rate, vy + uy * rate, vz + uz * rate
            ax_, ay_, az_ = ax_ + ux * accel + 2.0 * gx, ay_ + uy * accel + 2.0 * gy, az_ + uz * accel + 2.0 * gz
        kin[b, 0], kin[b, 1], kin[b, 2] = wx, wy, wz
        kin[b, 3], kin[b, 4], kin[b, 5] = vx, vy, vz
        kin[b, 6], kin[b, 7], kin[b, 8] = alx, aly, alz
        kin[b, 9], kin[b, 10], kin[b, 11] = ax_, ay_, az_
        if mass[b] > 0.0:
            c = com[b]
            m = mass[b]
            t1x, t1y, t1z = _cross(alx, aly, alz, c[0], c[1], c[2])
            t2x, t2y, t2z = _cross(wx, wy, wz, c[0], c[1], c[2])
            t3x, t3y, t3z = _cross(wx, wy, wz, t2x, t2y, t2z)
            fx, fy, fz = m * (ax_ + t1x + t3x), m * (ay_ + t1y + t3y), m * (az_ + t1z + t3z)
            iwx, iwy, iwz = _mul(inertia[b], wx, wy, wz)
            iax, iay, iaz = _mul(inertia[b], alx, aly, alz)
            gx, gy, gz = _cross(wx, wy, wz, iwx, iwy, iwz)
            hx, hy, hz = _cross(c[0], c[1], c[2], fx, fy, fz)
            wrench[b, 0], wrench[b, 1], wrench[b, 2] = iax + gx + hx, iay + gy + hy, iaz + gz + hz
            wrench[b, 3], wrench[b, 4], wrench[b, 5] = fx, fy, fz
        else:
            wrench[b, :] = 0.0
    if tool_body >= 0 and (tool_force_world[0] != 0.0 or tool_force_world[1] != 0.0 or tool_force_world[2] != 0.0):
        for b in range(tool_body + 1):
            p = parent[b]
            if p < 0:
                world_rot[b, :, :] = rot[b]
            else:
                world_rot[b, :, :] = world_rot[p] @ rot[b]
        fx, fy, fz = _mul_t(world_rot[tool_body], tool_force_world[0], tool_force_world[1], tool_force_world[2])
        hx, hy, hz = _cross(tool_point[0], tool_point[1], tool_point[2], fx, fy, fz)
        wrench[tool_body, 0] -= hx
        wrench[tool_body, 1] -= hy
        wrench[tool_body, 2] -= hz
        wrench[tool_body, 3] -= fx
        wrench[tool_body, 4] -= fy
        wrench[tool_body, 5] -= fz
    for b in range(n - 1, -1, -1):
        if joint_type[b] == REVOLUTE:
            tau[b] = axis[b, 0] * wrench[b, 0] + axis[b, 1] * wrench[b, 1] + axis[b, 2] * wrench[b, 2]
        else:
            tau[b] = axis[b, 0] * wrench[b, 3] + axis[b, 1] * wrench[b, 4] + axis[b, 2] * wrench[b, 5]
        p = parent[b]
        if p >= 0:
            fx, fy, fz = _mul(rot[b], wrench[b, 3], wrench[b, 4], wrench[b, 5])
            mx, my, mz = _mul(rot[b], wrench[b, 0], wrench[b, 1], wrench[b, 2])
            hx, hy, hz = _cross(pos[b, 0], pos[b, 1], pos[b, 2], fx, fy, fz)
            wrench[p, 0] += mx + hx
            wrench[p, 1] += my + hy
            wrench[p, 2] += mz + hz
            wrench[p, 3] += fx
            wrench[p, 4] += fy
            wrench[p, 5] += fz


@njit(cache=True)
def mass_matrix_into(chain, ws, q, out):
    """Composite-rigid-body algorithm: joint-space mass matrix into out (n, n)."""
    parent, joint_type, axis = chain.parent, chain.joint_type, chain.axis
    mass, com, inertia = chain.mass, chain.com, chain.inertia
    rot, pos, wrench = ws[0], ws[1], ws[3]
    comp_inertia, comp_h, comp_m = ws[4], ws[5], ws[6]
    n = q.shape[0]
    transforms_into(chain, q, rot, pos)
    # Body inertia about its own origin: I_O = I_c + m(|c|²1 − c cᵀ), first moment h = m c.
    for b in range(n):
        m = mass[b]
        comp_m[b] = m
        c = com[b]
        cc = c[0] * c[0] + c[1] * c[1] + c[2] * c[2]
        for i in range(3):
            comp_h[b, i] = m * c[i]
            for j in range(3):
                comp_inertia[b, i, j] = inertia[b, i, j] + m * ((cc if i == j else 0.0) - c[i] * c[j])
    # Accumulate composites toward the base (child axes -> parent axes, shift origin by p).
    for b in range(n - 1, 0, -1):
        p = parent[b]
        if p < 0:
            continue
        r = rot[b]
        m = comp_m[b]
        hx, hy, hz = _mul(r, comp_h[b, 0], comp_h[b, 1], comp_h[b, 2])
        px, py, pz = pos[b, 0], pos[b, 1], pos[b, 2]
        pp = px * px + py * py + pz * pz
        ph = px * hx + py * hy + pz * hz
        pv = (px, py, pz)
        hv = (hx, hy, hz)
        for i in range(3):
            for j in range(3):
                # (R I Rᵀ)_ij
                acc = 0.0
                for k in range(3):
                    rik = r[i, k]
                    if rik != 0.0:
                        for l in range(3):
                            acc += rik * comp_inertia[b, k, l] * r[j, l]
                diag = (m * pp + 2.0 * ph) if i == j else 0.0
                comp_inertia[p, i, j] += acc + diag - m * pv[i] * pv[j] - pv[i] * hv[j] - hv[i] * pv[j]
        comp_m[p] += m
        comp_h[p, 0] += hx + m * px
        comp_h[p, 1] += hy + m * py
        comp_h[p, 2] += hz + m * pz
    for i in range(n):
        ux, uy, uz = axis[i, 0], axis[i, 1], axis[i, 2]
        ic = comp_inertia[i]
        hx, hy, hz = comp_h[i, 0], comp_h[i, 1], comp_h[i, 2]
        m = comp_m[i]
        # Spatial force of the composite under unit joint motion s_i:
        # n = I_O ω + h × v, f = m v − h × ω.
        if joint_type[i] == REVOLUTE:
            nx, ny, nz = _mul(ic, ux, uy, uz)
            cx, cy, cz = _cross(hx, hy, hz, ux, uy, uz)
            fx, fy, fz = -cx, -cy, -cz
        else:
            nx, ny, nz = _cross(hx, hy, hz, ux, uy, uz)
            fx, fy, fz = m * ux, m * uy, m * uz
        j = i
        while j >= 0:
            ax, ay, az = axis[j, 0], axis[j, 1], axis[j, 2]
            if joint_type[j] == REVOLUTE:
                value = ax * nx + ay * ny + az * nz
            else:
                value = ax * fx + ay * fy + az * fz
            out[i, j] = value
            out[j, i] = value
            p = parent[j]
            if p < 0:
                break
            r = rot[j]
            fx, fy, fz = _mul(r, fx, fy, fz)
            mx, my, mz = _mul(r, nx, ny, nz)
            tx, ty, tz = _cross(pos[j, 0], pos[j, 1], pos[j, 2], fx, fy, fz)
            nx, ny, nz = mx + tx, my + ty, mz + tz
            j = p


@njit(cache=True)
def make_workspace(n):
    """Scratch arrays for one chain of n bodies: (rot, pos, kinematics, wrench, comp_inertia,
    comp_first_moment, comp_mass, world_rot)."""
    return (np.zeros((n, 3, 3)), np.zeros((n, 3)), np.zeros((n, 12)), np.zeros((n, 6)), np.zeros((n, 3, 3)),
            np.zeros((n, 3)), np.zeros(n), np.zeros((n, 3, 3)))


@njit(cache=True)
def rnea(chain, q, qd, qdd, gravity, tool_body, tool_point, tool_force_world):
    """Allocating convenience form of rnea_into."""
    tau = np.empty(q.shape[0])
    rnea_into(chain, make_workspace(q.shape[0]), q, qd, qdd, gravity, tool_body, tool_point, tool_force_world, tau)
    return tau


@njit(cache=True)
def mass_matrix(chain, q):
    """Allocating convenience form of mass_matrix_into."""
    n = q.shape[0]
    out = np.empty((n, n))
    mass_matrix_into(chain, make_workspace(n), q, out)
    return out


@njit(cache=True)
def mechanical_energy(chain, q, qd, gravity):
    """Kinetic and gravitational potential energy of the chain [J]."""
    mass_mat = mass_matrix(chain, q)
    kinetic = 0.5 * qd @ (mass_mat @ qd)
    world_rot, world_pos = world_poses(chain, q)
    potential = 0.0
    masses, com = chain.mass, chain.com
    for b in range(q.shape[0]):
        if masses[b] > 0.0:
            com_world = world_pos[b] + world_rot[b] @ com[b]
            potential -= masses[b] * (gravity[0] * com_world[0] + gravity[1] * com_world[1] + gravity[2] * com_world[2])
    return kinetic, potential
