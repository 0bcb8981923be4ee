"""The adaptive energy law ``adaptive``: a PI law on the energy error sets the push's gain.

The paper's fixed ``alpha`` settles where the injected power equals the dissipated one, below
``E-`` on the real leg. The adaptive law adjusts the injection amplitude ``u`` [N m] online by a PI
law on the energy error ``e = E* - E`` [J], with ``E*`` the band centre ``(E- + E+) / 2`` or, when
``amplitude_target > 0``, the energy of the exact swing normal mode of that amplitude
(:func:`~softleg_control.control.modal.normal_mode_energy`, computed once per amplitude)::

    u     = clip(u_I + k_P e, -u_max, u_max)
    u_I  += k_I e dt    unless u is clipped and e pushes it further (conditional integration),
                        then u_I clipped to [0, u_max]
    tau_E = sign(theta_dot) inside the window [window_lower, window_upper], 0 outside
    alpha = u           (signed: u < 0 removes energy)

and ``tau_theta = alpha tau_E = u sign(theta_dot)``, the paper's push (eq. 3) with a signed,
varying gain. The bound is ``u_max = min(alpha_max, k max_displacement)``
(:func:`adaptive_limit`): ``tau_theta`` reaches the joints as ``tau_i = tau_theta / 2`` each
(``J^T``, ``theta = (x1 + x2) / 2``), a displacement ``u / (2 k)``, so the energy term takes at
most half of each motor's range ``max_displacement`` and leaves the other half to the PD term. The
law needs no knowledge of the dissipation.

The integral term learns the steady injection that balances the dissipation, which is >= 0 for
a passive leg; hence ``u_I >= 0``: energy above the target is removed by the proportional term
(``u = k_P e < 0`` when ``u_I = 0``). Without that floor a large push winds ``u_I`` far negative
while the energy is high, and the swing is braked to rest before the integral unwinds (seen in
the push study: 14.9 s instead of 8.3 s to recover from 40 N at 0.18 rad).

Why it converges. Averaged over a swing, the energy obeys ``dE/dt = c u - D(E)``: the push
gives ``theta_dot u sign(theta_dot) = u |theta_dot|`` inside the window, so
``c = <|theta_dot| 1_window> > 0`` [rad/s] (the mean of ``|theta_dot|`` over the window times the
fraction of the time spent in it), and ``D(E) >= 0`` is the dissipated power, increasing with the
swing. About an equilibrium ``(E0, u0)``, ``c u0 = D(E0)``, with ``d = D'(E0) >= 0`` and the
deviations ``dE``, ``du_I``: ``dE' = c (k_P e + du_I) - d dE``, ``e = -dE``, ``du_I' = k_I e``;
differentiating, ``dE'' + (d + c k_P) dE' + c k_I dE = 0``, characteristic polynomial
``s^2 + (d + c k_P) s + c k_I``. A second-order polynomial with positive coefficients is
Hurwitz: the loop is stable for every ``k_P, k_I > 0``, with or without dissipation (``d = 0``).
The averaging needs the loop slower than the swing: on the hardware profile the balance
``u ~ 1.5 N m`` against ``D ~ 0.5 W`` gives ``c ~ 0.33 rad/s``, so with the defaults
``k_P = 2``, ``k_I = 1.5`` the loop's natural frequency ``sqrt(c k_I) ~ 0.7 rad/s`` is well
below the swing's 4.9 rad/s.
At an equilibrium ``u_I`` is constant, hence ``e = 0``: ``E = E*`` whatever ``D`` is (the fixed
law's steady error is gone), provided ``D(E*) <= c u_max`` (otherwise ``u`` stays at the bound and
``E`` settles below ``E*``, as close as the motors allow). For ``D >= 0`` the equilibrium has
``u_I = D(E*) / c >= 0``, inside the floor of ``u_I``; at the floor the loop is proportional
(``dE/dt = c k_P e - D``, ``E`` falls to below ``E*``, where ``e > 0`` lifts ``u_I`` off it again).
The conditional integration keeps ``u_I`` from winding up while ``u`` is clipped, and ``u_I``
itself stays in ``[0, u_max]``, so ``|alpha| <= u_max`` at every step
(``test/test_adaptive.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from softleg_control.control.energy_law import EnergyLaw
from softleg_control.control.laws import in_window, saturate
from softleg_control.control.modal import modal_reach, normal_mode_energy
from softleg_control.errors import ParameterError
from softleg_control.jit import njit
from softleg_control.models.base import MechanicalModel
from softleg_control.validation import setting

__all__ = ['adaptive_step', 'adaptive_limit', 'energy_target', 'AdaptiveSettings', 'law',
           'parameters', 'LAW', 'ALPHA_MAX', 'ADAPTATION_KP', 'ADAPTATION_KI']


ALPHA_MAX = 10.0
"""Default bound of the adaptive gain [N m]: 1.3x the largest gain the adaptive law uses with
the ``hardware`` damping scaled by 4 (``REPORT.md``, "Beyond the paper"); below the
displacement limit ``k max_displacement = 12.5 N m`` of the default leg."""

ADAPTATION_KP = 2.0
"""Default proportional gain of the adaptive law [N m/J]."""

ADAPTATION_KI = 1.5
"""Default integral gain of the adaptive law [N m/(J s)]."""


@dataclass(frozen=True)
class AdaptiveSettings:
    """The adaptive law's own settings (parameters of the controller node of the same names).

    Attributes
    ----------
    alpha_max : float
        Bound of the adaptive gain [N m] (with the displacement limit, :func:`adaptive_limit`).
    adaptation_kp, adaptation_ki : float
        PI gains on the energy error, [N m/J] and [N m/(J s)].
    amplitude_target : float
        Amplitude of the mode (units of its modal coordinate) the law targets through the exact
        normal mode's energy; 0 targets the centre of the energy band.
    """

    alpha_max: float = setting(ALPHA_MAX, 'N m', 0.0, 1e6,
                               'adaptive regulator: bound of |alpha| (also k max_displacement)')
    adaptation_kp: float = setting(ADAPTATION_KP, 'N m/J', 0.0, 1e3,
                                   'adaptive regulator: proportional gain on E* - E')
    adaptation_ki: float = setting(ADAPTATION_KI, 'N m/(J s)', 0.0, 1e3,
                                   'adaptive regulator: integral gain on E* - E')
    amplitude_target: float = setting(0.0, 'rad', 0.0, 1e6,
                                      'adaptive regulator: swing amplitude to reach '
                                      '(0 = centre of the energy band)')


def adaptive_limit(alpha_max: float, max_displacement: float, reach: float) -> float:
    """Bound ``u_max = min(alpha_max, max_displacement / (2 reach))`` [N m] of the adaptive gain.

    ``reach`` [rad/(N m)] is the largest motor displacement a unit generalized force on the
    modal coordinate causes (:func:`modal_reach`; ``1 / (2 k)`` for the leg, so the bound is
    ``k max_displacement``): the energy term then takes at most half of each motor's range
    ``max_displacement`` [rad] (module docstring).
    """
    return min(alpha_max, 0.5 * max_displacement / reach)


def energy_target(gains, model: MechanicalModel | None,
                  mode: int | str | None = None, modal_coordinate: str | None = None) -> float:
    """Target energy ``E*`` [J] of the adaptive law.

    The band centre ``(E- + E+) / 2`` when ``gains.amplitude_target`` is 0, else the energy of
    the normal mode of that amplitude (:func:`normal_mode_energy`) of the model's ``mode``.

    Raises
    ------
    ParameterError
        If the amplitude target is unreachable, or set without a model.
    """
    if gains.amplitude_target == 0.0:
        return 0.5 * (gains.energy_lower + gains.energy_upper)
    if model is None:
        raise ParameterError(f'amplitude_target = {gains.amplitude_target!r} rad needs the '
                             'model to convert it to an energy')
    return normal_mode_energy(model, gains.amplitude_target, mode, modal_coordinate)


@njit(cache=True)
def adaptive_step(energy: float, theta: float, theta_dot: float, dt: float, integral: float,
                  target: float, limit: float, kp: float, ki: float, window_lower: float,
                  window_upper: float) -> tuple[float, float, float]:
    """One step of the adaptive PI law (module docstring).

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
        (:func:`adaptive_limit`).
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
        ``[0, limit]`` (the floor: module docstring; a limit lowered live bounds it at once).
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


def law(params, state, new_state, energy, theta, theta_dot, dt):
    """:func:`adaptive_step` on ``state = (u_I,)`` and ``params`` of :func:`parameters`."""
    tau_e, u, integral = adaptive_step(energy, theta, theta_dot, dt, state[0], params[0],
                                       params[1], params[2], params[3], params[4], params[5])
    new_state[0] = integral
    return tau_e, u


def parameters(gains, model: MechanicalModel | None = None, mode: int | str | None = None,
               modal_coordinate: str | None = None) -> tuple[float, ...]:
    """``(E*, u_max, k_P, k_I, window_lower, window_upper)`` of ``gains`` and the robot.

    :func:`energy_target` and the bound :func:`adaptive_limit` by the robot's
    :func:`~softleg_control.control.modal.modal_reach` (``alpha_max`` alone without a model).

    Raises
    ------
    ParameterError
        If the amplitude target is unreachable, or set without a model.
    """
    target = energy_target(gains, model, mode, modal_coordinate)
    limit = gains.alpha_max if model is None else adaptive_limit(
        gains.alpha_max, gains.max_displacement, modal_reach(model, mode, modal_coordinate))
    return (target, limit, gains.adaptation_kp, gains.adaptation_ki, gains.window_lower,
            gains.window_upper)


LAW = EnergyLaw(law, parameters, AdaptiveSettings, memory=1, torques=('alpha_max',),
                swing='amplitude_target')
"""The ``adaptive`` law: its integral ``u_I`` [N m] is its state."""
