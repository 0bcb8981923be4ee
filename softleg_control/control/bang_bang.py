"""The paper's bang-bang energy law (eq. 3), ``bang_bang``: a fixed gain, a three-valued action.

Inside the gate ``theta in [window_lower, window_upper]`` and out of the band ``[E-, E+]`` it
pushes along the swing when the energy is low and against it when high; the energy rate
``theta_dot * alpha * tau_E`` then points toward the band. Stateless; its settings are the
common ``alpha``, band and window of
:class:`~softleg_control.control.controller.ControllerGains`.
"""

from __future__ import annotations

from softleg_control.control.energy_law import EnergyLaw
from softleg_control.control.laws import in_window
from softleg_control.jit import njit

__all__ = ['bang_bang', 'law', 'parameters', 'LAW']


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


def law(params, state, new_state, energy, theta, theta_dot, dt):
    """``(bang_bang(...), alpha)`` on ``params = (E-, E+, window_lower, window_upper, alpha)``."""
    return bang_bang(energy, theta, theta_dot, params[0], params[1], params[2],
                     params[3]), params[4]


def parameters(gains, model=None, mode=None, modal_coordinate=None) -> tuple[float, ...]:
    """``(E-, E+, window_lower, window_upper, alpha)`` of ``gains`` [J, J, rad, rad, N m]."""
    return (gains.energy_lower, gains.energy_upper, gains.window_lower, gains.window_upper,
            gains.alpha)


LAW = EnergyLaw(law, parameters)
"""The ``bang_bang`` law."""
