"""The energy laws, the gate window and the command saturation as pure functions of floats.

Each discontinuity is its own small pure function (no ROS, no model):

- :func:`in_window`: the gate ``theta in [window_lower, window_upper]`` of paper eq. 3;
- :func:`bang_bang`: paper eq. 3, ``tau_E`` in {-1, 0, 1};
- :func:`continuous`: the smooth law ``tau_E = theta_dot (E_target - E)``;
- :func:`adaptive_step`: one step of the adaptive law
  (:mod:`~softleg_control.control.regulators`);
- :func:`saturate`: the symmetric clip of a motor displacement.

``in_window``, ``bang_bang``, ``saturate`` and ``adaptive_step`` are compiled by numba
(``@njit``, no ``fastmath``): the Python controller calls them as functions of floats, and the
compiled control step (:mod:`softleg_control.control.kernels`) calls the very same ones. The
regulators (:mod:`~softleg_control.control.regulators`) build the controller's laws on them.
"""

from __future__ import annotations

import math

from softleg_control.jit import njit

__all__ = ['in_window', 'bang_bang', 'continuous', 'saturate', 'adaptive_step']


@njit(cache=True)
def in_window(theta: float, lower: float, upper: float) -> bool:
    """Whether the swing angle ``theta`` [rad] lies in the closed gate ``[lower, upper]`` [rad]."""
    return lower <= theta <= upper


@njit(cache=True)
def bang_bang(energy: float, theta: float, theta_dot: float, energy_lower: float,
              energy_upper: float, window_lower: float, window_upper: float) -> float:
    """Bang-bang energy action ``tau_E`` in {-1, 0, 1}, paper eq. 3.

    ::

        0   if theta not in [window_lower, window_upper] or E in [E-, E+]
        1   if in the window and ((E < E- and theta_dot > 0) or (E > E+ and theta_dot < 0))
        -1  otherwise

    Inside the window the energy rate ``theta_dot * tau_E`` is > 0 for ``E < E-`` and < 0 for
    ``E > E+`` (0 when ``theta_dot = 0``), so the energy moves toward the band.

    Parameters
    ----------
    energy : float
        Energy ``E(X, Xdot)`` on the manifold [J].
    theta, theta_dot : float
        Modal coordinate [rad] and its rate [rad/s].
    energy_lower, energy_upper : float
        Band ``[E-, E+]`` [J].
    window_lower, window_upper : float
        Gate ``[x_m-, x_m+]`` on theta [rad].
    """
    if not in_window(theta, window_lower, window_upper) or energy_lower <= energy <= energy_upper:
        return 0.0
    if (energy < energy_lower and theta_dot > 0.0) or (energy > energy_upper and theta_dot < 0.0):
        return 1.0
    return -1.0


def continuous(energy: float, theta_dot: float, energy_target: float) -> float:
    """Smooth energy action ``tau_E = theta_dot (E_target - E)`` [rad/s J].

    The energy rate ``theta_dot * alpha * tau_E = alpha theta_dot^2 (E_target - E)`` has the sign
    of ``E_target - E`` for ``alpha > 0``.

    Parameters
    ----------
    energy : float
        Energy ``E(X, Xdot)`` on the manifold [J].
    theta_dot : float
        Modal rate [rad/s].
    energy_target : float
        Target energy [J].
    """
    return theta_dot * (energy_target - energy)


@njit(cache=True)
def saturate(value: float, limit: float) -> float:
    """``value`` clipped to ``[-limit, limit]`` (``limit >= 0``)."""
    return -limit if value < -limit else limit if value > limit else value


@njit(cache=True)
def adaptive_step(energy: float, theta: float, theta_dot: float, dt: float, integral: float,
                  target: float, limit: float, kp: float, ki: float, window_lower: float,
                  window_upper: float) -> tuple[float, float, float]:
    """One step of the adaptive PI law (:mod:`~softleg_control.control.regulators`).

    Parameters
    ----------
    energy : float
        Energy ``E(X, Xdot)`` on the manifold [J].
    theta, theta_dot : float
        Modal coordinate [rad] and its rate [rad/s].
    dt : float
        Time since the previous step [s], >= 0.
    integral : float
        Integral term ``u_I`` [N m] before the step.
    target : float
        Target energy ``E*`` [J].
    limit : float
        Bound ``u_max`` [N m], >= 0
        (:func:`~softleg_control.control.regulators.adaptive_limit`).
    kp, ki : float
        Gains ``k_P`` [N m/J], ``k_I`` [N m/(J s)], >= 0.
    window_lower, window_upper : float
        Gate on theta [rad].

    Returns
    -------
    tau_E : float
        ``sign(theta_dot)`` inside the window, 0 outside (and at ``theta_dot = 0``).
    u : float
        The gain used, ``clip(u_I + k_P e, -limit, limit)`` [N m] (signed).
    integral : float
        ``u_I`` after the step: ``u_I + k_I e dt``, or ``u_I`` unchanged when ``u`` is clipped
        and ``e`` has the sign that pushes it further (anti-windup); then clipped to
        ``[0, limit]`` (the floor: :mod:`~softleg_control.control.regulators`; a limit lowered
        live bounds it at once).
    """
    error = target - energy
    raw = integral + kp * error
    u = saturate(raw, limit)
    if not (u != raw and error * raw > 0.0):
        integral += ki * error * dt
    integral = min(max(integral, 0.0), limit)
    tau_e = math.copysign(1.0, theta_dot) if theta_dot != 0.0 and in_window(
        theta, window_lower, window_upper) else 0.0
    return tau_e, u, integral
