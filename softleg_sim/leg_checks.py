"""The simulated leg's checks and measurement, written once for both of its loops (no ROS).

:class:`~softleg_sim.simulation.Simulation` runs their Python text (``py_func``: a simulation
built to validate settings imports no numba), the compiled block loop
(:func:`softleg_sim.loop.lockstep_blocks`) their compiled code: the same IEEE operations in the
same order (no ``fastmath``), so the two loops give the same bits (``test/test_loop.py``).
"""

from __future__ import annotations

import math

from softleg_control.jit import njit
from softleg_sim.stepping import KNEE_BEND_LIMIT, displacement_accepted

__all__ = ['OK', 'FALL', 'SINGULAR', 'state_fault', 'command_accepted', 'measure', 'python']

OK, FALL, SINGULAR = 0, 1, 2
"""What :func:`state_fault` finds: the state runs on, the leg fell, the knee is singular."""


@njit(cache=True)
def state_fault(fall_angle, x1, x2):
    """:data:`OK`, or why the joint angles ``x1, x2`` [rad] end the run.

    :data:`FALL` when the swing angle ``theta = (x1 + x2) / 2`` is beyond ``fall_angle`` [rad]
    (or not a number), :data:`SINGULAR` when the knee bend ``phi = x1 - x2`` leaves
    ``[KNEE_BEND_LIMIT, pi - KNEE_BEND_LIMIT]`` (the straight or the folded leg).
    """
    if not abs(0.5 * (x1 + x2)) <= fall_angle:
        return FALL
    phi = x1 - x2
    if not KNEE_BEND_LIMIT <= phi <= math.pi - KNEE_BEND_LIMIT:
        return SINGULAR
    return OK


_accepted = njit(cache=True)(displacement_accepted)


@njit(cache=True)
def command_accepted(limit, c1, c2):
    """Whether the motor command ``(c1, c2)`` [rad] is finite and within ``[-limit, limit]``.

    :func:`~softleg_sim.stepping.displacement_accepted`, compiled, on the leg's two displacements.
    """
    return _accepted(limit, c1) and _accepted(limit, c2)


@njit(cache=True)
def measure(springs, sensors, n1, n2, x1, x2, d1, d2):
    """The measured joint angles and the spring torques of a joint state.

    Parameters
    ----------
    springs : tuple of float
        ``(k [N m/rad], x_rest_1 [rad], x_rest_2 [rad])``.
    sensors : tuple of float
        ``(position noise [rad], encoder resolution [rad])`` (0: none).
    n1, n2 : float
        The standard normals of this measurement's noise (unused without noise).
    x1, x2, d1, d2 : float
        True joint angles and motor positions [rad].

    Returns
    -------
    tuple of float
        ``(p1, p2)`` [rad]: the angles with noise, then quantized to the encoder's step;
        ``(e1, e2)`` [N m]: the spring torques ``k (d - (x - x_rest))``.
    """
    sigma, resolution = sensors
    p1, p2 = x1, x2
    if sigma:
        p1 += sigma * n1
        p2 += sigma * n2
    if resolution:
        p1 = resolution * math.floor(p1 / resolution + 0.5)
        p2 = resolution * math.floor(p2 / resolution + 0.5)
    k, rest1, rest2 = springs
    return p1, p2, k * (d1 - (x1 - rest1)), k * (d2 - (x2 - rest2))


def python(function):
    """The Python text of a function of this module (the function itself without numba)."""
    return getattr(function, 'py_func', function)
