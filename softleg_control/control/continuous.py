"""The smooth energy law ``continuous``: ``tau_E = theta_dot (E_target - E)``, a fixed gain.

``E_target`` is the centre ``(E- + E+) / 2`` of the band. The energy rate
``theta_dot * alpha * tau_E = alpha theta_dot^2 (E_target - E)`` has the sign of
``E_target - E`` for ``alpha > 0``. Stateless; no gate window.
"""

from __future__ import annotations

from softleg_control.control.energy_law import EnergyLaw

__all__ = ['law', 'parameters', 'LAW']


def law(params, state, new_state, energy, theta, theta_dot, dt):
    """``(theta_dot (E_target - E), alpha)`` [rad/s J, N m] on ``params = (E_target, alpha)``."""
    return theta_dot * (params[0] - energy), params[1]


def parameters(gains, model=None, mode=None, modal_coordinate=None) -> tuple[float, ...]:
    """``((E- + E+) / 2, alpha)`` of ``gains`` [J, N m]."""
    return 0.5 * (gains.energy_lower + gains.energy_upper), gains.alpha


LAW = EnergyLaw(law, parameters)
"""The ``continuous`` law."""
