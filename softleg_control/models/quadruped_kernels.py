"""The quadruped's float maps in numba, and the controller's step composed of them.

:class:`QuadrupedModel`'s float path (sequences of floats in, tuples out) is these functions:
:func:`from_joints`, :func:`potential`, :func:`kinetic_energy`, :func:`energy`,
:func:`mass_matrix` (massless links) and :func:`joint_torques`, on the quadruped's constants
(:func:`constants`), compiled where numba is and their Python text (``py_func``) where it is not
or inside :func:`softleg_control.jit.python_calls` (``@njit``, no ``fastmath``: the same IEEE
operations in the same order either way). :data:`control_step` is the controller's normal path
on them for massless links (:func:`softleg_control.control.kernels.control_step_of`: the
contract and the step every model shares). Where the model raises (a leg length outside ``(0,
r_max)``, a non-finite value) these return False (NaN for the energies): the model raises the
error, the controller's step is declined and its Python path reports it.

The legs' lengths are CPython's ``math.hypot`` (:func:`hypot`, its 3.11 algorithm: numba's
``math.hypot`` is the C library's, which differs in the last bit for about 1 pair in 200).
"""

from __future__ import annotations

import math

import numpy as np

from softleg_control.control.kernels import control_step_of
from softleg_control.jit import njit

__all__ = ['constants', 'hypot', 'check', 'from_joints', 'kinetic_energy', 'potential', 'energy',
           'mass_matrix', 'joint_torques', 'margin', 'control_step']

(LINK, R_MAX, STIFFNESS, GRAVITY, BODY_MASS, PITCH_INERTIA, REST_1, REST_2, MEAN_FOOT,
 LINK_MASS, CENTRE, HIPS) = range(12)
"""Places in :func:`constants`; the four legs' ``s a`` from :data:`HIPS` on, then the feet's
offsets from their mean (:data:`CENTRED`)."""

LEGS = 4
CENTRED = HIPS + LEGS


_T27 = 134217729.0
"""``2**27 + 1``, Veltkamp's splitting constant."""


def constants(model) -> np.ndarray:
    """The constants of a :class:`QuadrupedModel` the kernels read.

    ``[b, r_max, k, g, M, I, rest1, rest2, mean foot, ml, c, s a per leg (4), s a - mean
    (4)]`` [m, m, N m/rad, m/s^2, kg, kg m^2, rad, rad, m, kg, m, m, m] (read-only float64).
    """
    p = model.params
    values = np.array([model._b, model._r_max, model._k, model._g, p.body_mass,
                       p.pitch_inertia, *model._rest, model._mean_foot, p.leg.link_mass,
                       model._c, *model._hip_offsets,
                       *(centred for _, centred in model._feet_centred)], dtype=np.float64)
    values.flags.writeable = False
    return values


@njit(cache=True)
def hypot(x, y):
    """CPython 3.11's ``math.hypot(x, y)`` (``vector_norm`` of Modules/mathmodule.c).

    Scaled by a power of two, each square split by Veltkamp and summed with its rounding errors
    kept, then one differential correction of the square root. Floats first: numpy scalars (the
    float path's Python text reads its arguments from arrays) are several times slower.
    """
    a = abs(float(x))
    b = abs(float(y))
    if math.isinf(a) or math.isinf(b):
        return math.inf
    if math.isnan(a) or math.isnan(b):
        return math.nan
    top = a if a > b else b
    if top == 0.0:
        return top
    csum = 1.0
    frac1 = 0.0
    exponent = math.frexp(top)[1]
    if exponent < -1023:
        for v in (a, b):
            v = v / top
            v = v * v
            old = csum
            csum += v
            frac1 += (old - csum) + v
        return top * math.sqrt(csum - 1.0 + frac1)
    scale = math.ldexp(1.0, -exponent)
    frac2 = 0.0
    frac3 = 0.0
    for v in (a, b):
        v *= scale
        t = v * _T27
        hi = t - (t - v)
        lo = v - hi
        v = hi * hi
        old = csum
        csum += v
        frac1 += (old - csum) + v
        v = 2.0 * hi * lo
        old = csum
        csum += v
        frac2 += (old - csum) + v
        frac3 += lo * lo
    h = math.sqrt(csum - 1.0 + (frac1 + frac2 + frac3))
    t = h * _T27
    hi = t - (t - h)
    lo = h - hi
    v = -hi * hi
    old = csum
    csum += v
    frac1 += (old - csum) + v
    v = -2.0 * hi * lo
    old = csum
    csum += v
    frac2 += (old - csum) + v
    v = -lo * lo
    old = csum
    csum += v
    frac3 += (old - csum) + v
    v = csum - 1.0 + (frac1 + frac2 + frac3)
    return (h + v / (2.0 * h)) / scale


@njit(cache=True)
def _hips(c, q, hips):
    """Per leg the hip over its foot ``(px, pz, r)`` [m] into ``hips`` (4, 3).

    False where :meth:`QuadrupedModel.check` raises (a non-finite coordinate, a leg length
    outside ``(0, r_max)``).
    """
    x = q[0]
    z = q[1]
    psi = q[2]
    if not math.isfinite(x + z + psi):
        return False
    cos = math.cos(psi)
    sin = math.sin(psi)
    for i in range(LEGS):
        sa = c[HIPS + i]
        px = x + sa * cos - sa
        pz = z + sa * sin
        r = hypot(px, pz)
        if not 0.0 < r < c[R_MAX]:
            return False
        hips[i, 0] = px
        hips[i, 1] = pz
        hips[i, 2] = r
    return True


@njit(cache=True)
def check(c, q):
    """Whether :meth:`QuadrupedModel.check` takes ``q`` (its legs' lengths in ``(0, r_max)``)."""
    return _hips(c, q, np.empty((LEGS, 3)))


@njit(cache=True)
def margin(y):
    """:meth:`QuadrupedModel.margin`: the smallest knee bend ``y1 - y2`` [rad] of the legs."""
    smallest = y[0] - y[1]
    for i in range(1, LEGS):
        bend = y[2 * i] - y[2 * i + 1]
        if bend < smallest:
            smallest = bend
    return smallest


@njit(cache=True)
def from_joints(c, y, y_dot, q, q_dot):
    """:meth:`QuadrupedModel.from_joints` into ``q``, ``q_dot``; False for a non-finite entry.

    The Procrustes angle over the centred feet ``atan2(-sum fz qx, sum fx qx)`` (``sum qx =
    0``), and the rates' normal equations ``[[n, 0, -Sz], [0, n, Sx], [-Sz, Sx, S2]] (wx, wz,
    psi_dot) = (R0, R1, R2)`` (``Sx = sum fx``, ``S2 = sum |f|^2``) solved in closed form:
    ``psi_dot = (R2 + (Sz R0 - Sx R1) / n) / (S2 - (Sx^2 + Sz^2) / n)``, the denominator the
    feet's spread ``sum |f - f_mean|^2 > 0``.
    """
    total = 0.0   # sum(y) + sum(y_dot), as the Python path tests them
    for i in range(2 * LEGS):
        total += y[i]
    rates = 0.0
    for i in range(2 * LEGS):
        rates += y_dot[i]
    if not math.isfinite(total + rates):
        return False
    b = c[LINK]
    sx = 0.0
    sz = 0.0
    s2 = 0.0
    sqx = 0.0
    sqz = 0.0
    r0 = 0.0
    r1 = 0.0
    r2 = 0.0
    for i in range(LEGS):
        y1 = y[2 * i]
        y2 = y[2 * i + 1]
        v1 = y_dot[2 * i]
        v2 = y_dot[2 * i + 1]
        s1 = math.sin(y1)
        c1 = math.cos(y1)
        s2_ = math.sin(y2)
        c2 = math.cos(y2)
        fx = c[HIPS + i] - b * (s1 + s2_)
        fz = -b * (c1 + c2)
        pdx = b * (c1 * v1 + c2 * v2)
        pdz = -b * (s1 * v1 + s2_ * v2)
        centred = c[CENTRED + i]
        sx += fx
        sz += fz
        s2 += fx * fx + fz * fz
        sqx += fx * centred
        sqz += fz * centred
        r0 += pdx
        r1 += pdz
        r2 += fx * pdz - fz * pdx
    n = float(LEGS)
    psi = math.atan2(-sqz, sqx)
    cos = math.cos(psi)
    sin = math.sin(psi)
    mx = sx / n
    mz = sz / n
    q[0] = c[MEAN_FOOT] - (cos * mx - sin * mz)
    q[1] = -(sin * mx + cos * mz)
    q[2] = psi
    psi_dot = (r2 + (sz * r0 - sx * r1) / n) / (s2 - (sx * sx + sz * sz) / n)
    wx = (r0 + sz * psi_dot) / n
    wz = (r1 - sx * psi_dot) / n
    q_dot[0] = cos * wx - sin * wz
    q_dot[1] = sin * wx + cos * wz
    q_dot[2] = psi_dot
    return True


@njit(cache=True)
def kinetic_energy(c, q_dot):
    """``1/2 (M |(x_dot, z_dot)|^2 + I psi_dot^2)`` [J]: the body's (all, for massless links)."""
    x_dot = q_dot[0]
    z_dot = q_dot[1]
    psi_dot = q_dot[2]
    return 0.5 * (c[BODY_MASS] * (x_dot * x_dot + z_dot * z_dot)
                  + c[PITCH_INERTIA] * psi_dot * psi_dot)


@njit(cache=True)
def potential(c, q):
    """:meth:`QuadrupedModel.potential` [J]; NaN where the model raises."""
    hips = np.empty((LEGS, 3))
    if not _hips(c, q, hips):
        return math.nan
    psi = q[2]
    two_b = 2.0 * c[LINK]
    link_mass = c[LINK_MASS]
    spring = 0.0
    heights = 0.0
    for i in range(LEGS):
        theta = math.atan2(hips[i, 0], hips[i, 1])
        half = math.acos(hips[i, 2] / two_b)
        e1 = theta + half + psi - c[REST_1]
        e2 = theta - half + psi - c[REST_2]
        spring += e1 * e1 + e2 * e2
        if link_mass:
            heights += (c[CENTRE] + c[LINK]) * math.cos(theta + half) + c[CENTRE] * math.cos(
                theta - half)
    v = c[BODY_MASS] * c[GRAVITY] * q[1] + 0.5 * c[STIFFNESS] * spring
    return v + link_mass * c[GRAVITY] * heights if link_mass else v


@njit(cache=True)
def energy(c, q, q_dot):
    """:meth:`QuadrupedModel.energy` [J] (massless links); NaN where the model raises."""
    return kinetic_energy(c, q_dot) + potential(c, q)


@njit(cache=True)
def mass_matrix(c, q, mass):
    """:meth:`QuadrupedModel.mass_matrix` ``diag(M, M, I)`` (massless links) into ``mass``.

    False where the model raises.
    """
    if not check(c, q):
        return False
    mass[:, :] = 0.0
    mass[0, 0] = c[BODY_MASS]
    mass[1, 1] = c[BODY_MASS]
    mass[2, 2] = c[PITCH_INERTIA]
    return True


@njit(cache=True)
def joint_torques(c, q, tau_q, tau_joints):
    """:meth:`QuadrupedModel.joint_torques` ``A (A^T A)^-1 tau_q`` [N m] into ``tau_joints``.

    Per leg, with ``theta`` the hip's direction over the foot and ``h`` half the knee bend
    (``cos h = r / 2b``): ``sin x1 = sin(theta + h)`` ... by the sum formulas, ``b sin(x1 -
    x2) = 2 b sin h cos h``, and the rows ``dy1/dq = (-c2, s2, ...)`` of ``A = dy/dq``
    without a trigonometric call beyond the hip's :func:`hypot` and one ``sqrt``; ``A^T A``
    by Cramer. False where the model raises (non-finite forces, a refused state).
    """
    t0 = tau_q[0]
    t1 = tau_q[1]
    t2 = tau_q[2]
    if not math.isfinite(t0 + t1 + t2):
        return False
    hips = np.empty((LEGS, 3))
    if not _hips(c, q, hips):
        return False
    psi = q[2]
    cos = math.cos(psi)
    sin = math.sin(psi)
    two_b = 2.0 * c[LINK]
    rows = np.empty((2 * LEGS, 3))
    n00 = n01 = n02 = n11 = n12 = n22 = 0.0
    for i in range(LEGS):
        px = hips[i, 0]
        pz = hips[i, 1]
        r = hips[i, 2]
        sa = c[HIPS + i]
        ch = r / two_b
        sh = math.sqrt(1.0 - ch * ch)
        st = px / r
        ct = pz / r
        s1 = st * ch + ct * sh
        c1 = ct * ch - st * sh
        s2 = st * ch - ct * sh
        c2 = ct * ch + st * sh
        bs = two_b * sh * ch
        hx = -sa * sin
        hz = sa * cos
        a0 = -s2 / bs
        a1 = -c2 / bs
        a2 = (-s2 * hx - c2 * hz) / bs + 1.0
        b0 = s1 / bs
        b1 = c1 / bs
        b2 = (s1 * hx + c1 * hz) / bs + 1.0
        rows[2 * i, 0] = a0
        rows[2 * i, 1] = a1
        rows[2 * i, 2] = a2
        rows[2 * i + 1, 0] = b0
        rows[2 * i + 1, 1] = b1
        rows[2 * i + 1, 2] = b2
        n00 += a0 * a0 + b0 * b0
        n01 += a0 * a1 + b0 * b1
        n02 += a0 * a2 + b0 * b2
        n11 += a1 * a1 + b1 * b1
        n12 += a1 * a2 + b1 * b2
        n22 += a2 * a2 + b2 * b2
    c00 = n11 * n22 - n12 * n12
    c01 = n02 * n12 - n01 * n22
    c02 = n01 * n12 - n02 * n11
    det = n00 * c00 + n01 * c01 + n02 * c02
    w0 = (t0 * c00 + t1 * c01 + t2 * c02) / det
    w1 = (t0 * c01 + t1 * (n00 * n22 - n02 * n02) + t2 * (n01 * n02 - n00 * n12)) / det
    w2 = (t0 * c02 + t1 * (n01 * n02 - n00 * n12) + t2 * (n00 * n11 - n01 * n01)) / det
    for k in range(2 * LEGS):
        tau_joints[k] = rows[k, 0] * w0 + rows[k, 1] * w1 + rows[k, 2] * w2
    return True


control_step = control_step_of(__name__, n=3, m=2 * LEGS, stiffness=STIFFNESS, margin=margin,
                               from_joints=from_joints, energy=energy, mass_matrix=mass_matrix,
                               joint_torques=joint_torques)
"""The controller's normal path on the quadruped (:func:`.control_step_of`)."""
