"""Rotations for the pose task, in CasADi SX: exp, log and the orientation error.

docs/controllers.md, "Pose task": the orientation coordinates of x are the rotation
vector r = log R of the tool frame; the orientation rows of x_dot are the world-frame
angular velocity omega. The controllers need Delta x = log(R R_d^T) and its exact time
derivative (eqs. P1, P2 there). These are built directly as SX (not translated from
SymPy) because they branch: every formula has a cheap series near its removable
singularity, and ``log`` takes its axis from the symmetric part of R past 90 degrees,
where the skew part (sin theta times the axis) loses its digits. Every branch stays
finite on every input (denominators are clamped), since the printed C evaluates both
sides of a select.
"""

from __future__ import annotations

import casadi as ca

TINY = 1e-20  # clamps the denominators of the branch not taken (a float normal); values
# themselves are never clamped


def _skew(w: ca.SX) -> ca.SX:
    return ca.vertcat(ca.horzcat(0, -w[2], w[1]),
                      ca.horzcat(w[2], 0, -w[0]),
                      ca.horzcat(-w[1], w[0], 0))


def rotation_matrix(r: ca.SX) -> ca.SX:
    """exp([r]x) by Rodrigues: I + A [r]x + B [r]x^2, A = sin t / t, B = 2 sin^2(t/2) / t^2.

    B in the half-angle form has no cancellation; below t^2 = 1e-6 both come from their
    series (next terms t^4/120 and t^4/720, below float rounding)."""
    t2 = ca.dot(r, r)
    t = ca.sqrt(t2)
    half = ca.sin(0.5 * t)
    small = t2 < 1e-6
    A = ca.if_else(small, 1 - t2 / 6, ca.sin(t) / ca.fmax(t, TINY))
    B = ca.if_else(small, 0.5 - t2 / 24, 2 * half * half / ca.fmax(t2, TINY))
    K = _skew(r)
    return ca.SX.eye(3) + A * K + B * ca.mtimes(K, K)


def rotation_vector(R: ca.SX) -> ca.SX:
    """log R as a rotation vector r = theta a, theta in [0, pi].

    The skew part gives v = sin(theta) a and the trace cos(theta). Up to 90 degrees
    r = (theta / sin theta) v (series below sin theta = 1e-4); past 90 degrees the axis
    is the largest column of the symmetric part (1 - cos theta) a a^T, signed like v,
    which stays exact up to and at theta = pi."""
    v = 0.5 * ca.vertcat(R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1])
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1)
    s2 = ca.dot(v, v)
    s = ca.sqrt(s2)
    theta = ca.atan2(s, c)
    ratio = ca.if_else(s2 < 1e-8, 1 + s2 / 6, theta / ca.fmax(s, TINY))
    B = 0.5 * (R + R.T) - c * ca.SX.eye(3)
    # the column of the largest diagonal entry (ties to the first), by two selects: a
    # logical and of two comparisons would be a float used as a truth value in C
    first = B[0, 0] >= B[1, 1]
    col = ca.if_else(ca.if_else(first, B[0, 0], B[1, 1]) >= B[2, 2],
                     ca.if_else(first, B[:, 0], B[:, 1]), B[:, 2])
    col = ca.if_else(ca.dot(col, v) < 0, -col, col)
    axis = col / ca.sqrt(ca.fmax(ca.dot(col, col), TINY))
    return ca.if_else(c >= 0, ratio * v, theta * axis)


def left_jacobian_inverse(phi: ca.SX) -> ca.SX:
    """J_l^-1(phi) = I - [phi]x / 2 + D [phi]x^2, D = (1 - (t/2) cot(t/2)) / t^2:
    d/dt log E = J_l^-1(log E) w for E_dot = [w]x E (series D = 1/12 + t^2/720 below
    t^2 = 1e-2, where the direct form cancels in float)."""
    t2 = ca.dot(phi, phi)
    half = 0.5 * ca.sqrt(t2)
    direct = (1 - half * ca.cos(half) / ca.fmax(ca.sin(half), TINY)) / ca.fmax(t2, TINY)
    D = ca.if_else(t2 < 1e-2, 1.0 / 12 + t2 / 720 + t2 * t2 / 30240, direct)
    K = _skew(phi)
    return ca.SX.eye(3) - 0.5 * K + D * ca.mtimes(K, K)


def task_error(x: ca.SX, x_dot: ca.SX, x_d: ca.SX, x_dot_d: ca.SX) -> tuple[ca.SX, ca.SX]:
    """(Delta x, d/dt Delta x) of a pose task whose last three coordinates are a rotation
    vector and the last three rows of x_dot an angular velocity (eqs. P1, P2):

    position rows: x - x_d and x_dot - x_dot_d;
    orientation:   e = log(R R_d^T),  e_dot = J_l^-1(e) (w - R R_d^T w_d).
    """
    p = x.shape[0] - 3
    R, R_d = rotation_matrix(x[p:]), rotation_matrix(x_d[p:])
    E = ca.mtimes(R, R_d.T)
    e = rotation_vector(E)
    w_e = x_dot[p:] - ca.mtimes(E, x_dot_d[p:])
    e_dot = ca.mtimes(left_jacobian_inverse(e), w_e)
    return (ca.vertcat(x[:p] - x_d[:p], e), ca.vertcat(x_dot[:p] - x_dot_d[:p], e_dot))
