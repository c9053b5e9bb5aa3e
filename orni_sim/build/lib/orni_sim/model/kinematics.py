"""Attitude kinematics helpers (pure math).  Quaternions are (w, x, y, z), Hamilton convention.

``q_ned_frd`` rotates body-FRD vectors into NED: v_ned = R(q) v_frd.
"""
from __future__ import annotations

import math

from orni_sim.model import kernels as _kernels


def quat_to_dcm(q):
    """3x3 nested tuple R(q) (body -> world)."""
    w, x, y, z = q
    return ((1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
            (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
            (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)))


def quat_from_euler(phi, theta, psi):
    """ZYX (yaw psi, pitch theta, roll phi) Euler angles (rad) -> quaternion (w, x, y, z)."""
    cr, sr = math.cos(phi / 2), math.sin(phi / 2)
    cp, sp = math.cos(theta / 2), math.sin(theta / 2)
    cy, sy = math.cos(psi / 2), math.sin(psi / 2)
    return (cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy)


def quat_to_euler(q):
    """Quaternion -> (phi, theta, psi) ZYX Euler angles (rad): the kernel ``kernels.quat_to_euler``
    (its plain-Python form, the same code; the lane loop runs it compiled)."""
    w, x, y, z = q
    return _kernels.plain.quat_to_euler(w, x, y, z)


def quat_mul(a, b):
    """Hamilton product a * b."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw)


def quat_normalize(q):
    n = math.sqrt(sum(c * c for c in q))
    return tuple(c / n for c in q)


def quat_rotate(q, v):
    """R(q) v."""
    R = quat_to_dcm(q)
    return tuple(R[i][0] * v[0] + R[i][1] * v[1] + R[i][2] * v[2] for i in range(3))
