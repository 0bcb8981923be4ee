"""Energy regulation laws, the gate window and the command saturation (no ROS).

Each discontinuity is its own small pure function of floats:

- :func:`in_window`: the gate ``theta in [window_lower, window_upper]`` of paper eq. 3;
- :func:`bang_bang`: paper eq. 3, ``tau_E`` in {-1, 0, 1};
- :func:`continuous`: the smooth law ``tau_E = theta_dot (E_target - E)``;
- :func:`saturate`: the symmetric clip of a motor displacement.

The controller applies ``tau_theta = alpha * tau_E`` [N m] on the modal coordinate ``theta``, so
the energy rate the regulator causes is ``theta_dot * alpha * tau_E`` [W].

Selecting a regulator by name goes through :data:`REGULATORS`, a registry of *factories*: each
returns a fresh callable ``law(energy, theta, theta_dot, dt, gains) -> (tau_E, alpha)``. A factory
(rather than the bare function) lets a law keep state of its own (e.g. an adaptive ``alpha``),
created anew when the controller is reset or the selection changes; returning ``alpha`` lets such
a law report the gain it used. Adding a regulator is one law and one registry entry here; the
node's ``regulator`` parameter accepts every registered name.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from softleg_control.controller import ControllerGains

__all__ = ['in_window', 'bang_bang', 'continuous', 'saturate', 'RegulatorLaw', 'REGULATORS']

RegulatorLaw = Callable[[float, float, float, float, 'ControllerGains'], tuple[float, float]]
"""``law(energy [J], theta [rad], theta_dot [rad/s], dt [s], gains) -> (tau_E, alpha [N m])``."""


def in_window(theta: float, lower: float, upper: float) -> bool:
    """Whether the swing angle ``theta`` [rad] lies in the closed gate ``[lower, upper]`` [rad]."""
    return lower <= theta <= upper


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


def saturate(value: float, limit: float) -> float:
    """``value`` clipped to ``[-limit, limit]`` (``limit >= 0``)."""
    return -limit if value < -limit else limit if value > limit else value


def _bang_bang_law(energy: float, theta: float, theta_dot: float, dt: float,
                   gains: ControllerGains) -> tuple[float, float]:
    return bang_bang(energy, theta, theta_dot, gains.energy_lower, gains.energy_upper,
                     gains.window_lower, gains.window_upper), gains.alpha


def _continuous_law(energy: float, theta: float, theta_dot: float, dt: float,
                    gains: ControllerGains) -> tuple[float, float]:
    target = 0.5 * (gains.energy_lower + gains.energy_upper)
    return continuous(energy, theta_dot, target), gains.alpha


REGULATORS: dict[str, Callable[[], RegulatorLaw]] = {
    'bang_bang': lambda: _bang_bang_law,
    'continuous': lambda: _continuous_law,
}
"""Regulator name -> factory of a fresh law (see the module docstring)."""
