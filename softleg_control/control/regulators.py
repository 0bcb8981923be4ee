"""Energy regulation laws of the controller, selected by name (no ROS).

The laws are built on the pure functions of :mod:`softleg_control.control.laws` (the gate
window, paper eq. 3's bang-bang, the smooth law, the adaptive step, the command saturation),
which the compiled control step (:mod:`softleg_control.control.kernels`) calls too.

The controller applies ``tau_theta = alpha * tau_E`` [N m] on the modal coordinate ``theta``, so
the energy rate the regulator causes is ``theta_dot * alpha * tau_E`` [W].

Selecting a regulator by name goes through :data:`REGULATORS`, a registry of :class:`Regulator`
records: a *factory* and the law's own *settings*. Each factory
returns a fresh callable ``law(energy, theta, theta_dot, dt, gains) -> (tau_E, alpha)``. A factory
(rather than the bare function) lets a law keep state of its own (the adaptive ``alpha``),
created anew when the controller is reset or the selection changes; returning ``alpha`` lets such
a law report the gain it used. A factory takes the keywords ``model`` (the controller's
:class:`~softleg_control.models.base.MechanicalModel`), ``mode`` (the mode it excites: index or
declared name) and ``modal_coordinate`` (its modal coordinate's name); laws that need none of
them ignore them. ``theta`` is the modal coordinate measured from its
equilibrium value, ``u = x_m - x_m*`` (the swing angle for the massless leg). Adding a
regulator is one law and one registry entry here; the node's ``regulator`` parameter accepts every
registered name. A law with parameters of its own declares them as a frozen dataclass of
:func:`~softleg_control.validation.setting` fields (:class:`AdaptiveSettings`); the controller's
:class:`~softleg_control.control.controller.ControllerGains` is composed of the common fields
and every registered law's settings, so the nodes declare, validate and change them live like
any other parameter, and a new law touches only this module. A law reads its settings from the
gains object it is given.

Adaptive regulator (``adaptive``)
---------------------------------
The paper's fixed ``alpha`` settles where the injected power equals the dissipated one, below
``E-`` on the real leg. The adaptive law adjusts the injection amplitude ``u`` [N m] online by a PI
law on the energy error ``e = E* - E`` [J], with ``E*`` the band centre ``(E- + E+) / 2`` or, when
``amplitude_target > 0``, the energy of the exact swing normal mode of that amplitude
(:func:`normal_mode_energy`, computed once per amplitude)::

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

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from softleg_control.control.laws import adaptive_step, bang_bang, continuous
from softleg_control.errors import NormalModeError, ParameterError
from softleg_control.manifold.normal_modes import nnm_family
from softleg_control.models import build_model
from softleg_control.models.base import MechanicalModel
from softleg_control.validation import setting

__all__ = ['adaptive_limit', 'modal_reach', 'modal_torques', 'normal_mode_energy',
           'normal_mode_reach', 'energy_target', 'AdaptiveLaw', 'AdaptiveSettings', 'Regulator',
           'RegulatorLaw', 'REGULATORS']

ControllerGains = Any
"""The controller's gains (:class:`~softleg_control.control.controller.ControllerGains`): the
common settings and every registered law's own, as attributes."""

RegulatorLaw = Callable[[float, float, float, float, ControllerGains], tuple[float, float]]
"""``law(energy [J], theta [rad], theta_dot [rad/s], dt [s], gains) -> (tau_E, alpha [N m])``."""


def _bang_bang_law(energy: float, theta: float, theta_dot: float, dt: float,
                   gains: ControllerGains) -> tuple[float, float]:
    return bang_bang(energy, theta, theta_dot, gains.energy_lower, gains.energy_upper,
                     gains.window_lower, gains.window_upper), gains.alpha


def _continuous_law(energy: float, theta: float, theta_dot: float, dt: float,
                    gains: ControllerGains) -> tuple[float, float]:
    target = 0.5 * (gains.energy_lower + gains.energy_upper)
    return continuous(energy, theta_dot, target), gains.alpha


def adaptive_limit(alpha_max: float, max_displacement: float, reach: float) -> float:
    """Bound ``u_max = min(alpha_max, max_displacement / (2 reach))`` [N m] of the adaptive gain.

    ``reach`` [rad/(N m)] is the largest motor displacement a unit generalized force on the
    modal coordinate causes (:func:`modal_reach`; ``1 / (2 k)`` for the leg, so the bound is
    ``k max_displacement``): the energy term then takes at most half of each motor's range
    ``max_displacement`` [rad] (module docstring).
    """
    return min(alpha_max, 0.5 * max_displacement / reach)


def modal_torques(model: MechanicalModel, mode: int | str | None = None,
                  modal_coordinate: str | None = None) -> tuple[float, ...]:
    """Joint torques [N m per N m] of a unit generalized force on the modal coordinate.

    By the model's map at its equilibrium, shape (m,); ``(1/2, 1/2)`` for the leg's swing
    (``J^T (1, 0)``). ``mode``, ``modal_coordinate`` as
    :meth:`~softleg_control.models.base.MechanicalModel.mode`.
    """
    q_star = tuple(model.equilibrium())
    unit = [0.0] * len(q_star)
    unit[model.mode(mode, modal_coordinate).modal] = 1.0
    return tuple(float(t) for t in model.joint_torques(q_star, tuple(unit)))


def modal_reach(model: MechanicalModel, mode: int | str | None = None,
                modal_coordinate: str | None = None) -> float:
    """Largest ``|tau_i| / k_i`` [rad/(N m)] of a unit generalized force on the modal coordinate.

    :func:`modal_torques` over the joint stiffnesses; ``1 / (2 k)`` for the leg.
    """
    torques = modal_torques(model, mode, modal_coordinate)
    return max(abs(t) / k for t, k in zip(torques, model.joint_stiffness, strict=True))


def normal_mode_energy(model: MechanicalModel, amplitude: float, mode: int | str | None = None,
                       modal_coordinate: str | None = None) -> float:
    """Energy [J] of the exact normal mode of ``amplitude`` of the model's ``mode``.

    By :func:`softleg_control.manifold.normal_modes.nnm_family`; cached per model (kind and
    parameters), mode, modal coordinate and amplitude.

    Raises
    ------
    ParameterError
        If the family of normal modes ends below ``amplitude`` (the reason in the message).
    """
    chosen = model.mode(mode, modal_coordinate)
    return _normal_mode_energy(model.name, model.params, chosen.index, chosen.coordinate,
                               float(amplitude))


@functools.lru_cache(maxsize=64)
def _normal_mode_energy(name: str, params, mode: int, coordinate: str, amplitude: float
                        ) -> float:
    try:
        return nnm_family(build_model(name, params), [amplitude], samples=5, mode=mode,
                          modal_coordinate=coordinate)[0].energy
    except NormalModeError as err:
        raise ParameterError(f'amplitude_target = {amplitude!r} is unreachable: {err}'
                             ) from None


def normal_mode_reach(model: MechanicalModel, energy: float, mode: int | str | None = None,
                      modal_coordinate: str | None = None) -> float:
    """Largest ``|x_m - x_m*|`` (modal coordinate's units) of the exact normal mode of ``energy``.

    The orbit of energy ``energy`` [J] (absolute) of the model's ``mode``: the larger of its two
    turning points' distances from the equilibrium (they differ where no symmetry of the model
    flips the modal coordinate). Found by iterating on the amplitude ``A`` of
    :func:`~softleg_control.manifold.normal_modes.nnm_family`: from the linear mode's
    ``A = |v_m| sqrt(2 (E - E*)) / omega`` (``v`` the ``M``-orthonormal shape), each step scales
    ``A`` by ``sqrt((E - E*) / (E(A) - E*))``, until ``E(A)`` is within ``1e-4 (E - E*)`` of
    ``energy`` (at most 12 steps). Cached per model (kind and parameters), mode, modal
    coordinate and energy.

    Raises
    ------
    ParameterError
        If ``energy`` is not above the equilibrium energy ``E*`` (no swing), or the family of
        normal modes ends before it (the reason in the message), or the iteration stalls.
    """
    chosen = model.mode(mode, modal_coordinate)
    return _normal_mode_reach(model.name, model.params, chosen.index, chosen.coordinate,
                              float(energy))


@functools.lru_cache(maxsize=64)
def _normal_mode_reach(name: str, params, mode: int, coordinate: str, energy: float) -> float:
    model = build_model(name, params)
    chosen = model.mode(mode, coordinate)
    rest = model.equilibrium_energy()
    rise = energy - rest
    if not rise > 0.0:
        raise ParameterError(f'energy {energy!r} J is not above the equilibrium energy '
                             f'{rest:.6g} J of {chosen.label}: no swing to fit over')
    amplitude = abs(chosen.shape[chosen.modal]) * math.sqrt(2.0 * rise) / chosen.frequency
    for _ in range(12):
        try:
            orbit = nnm_family(model, [amplitude], samples=5, mode=mode,
                               modal_coordinate=coordinate)[0]
        except NormalModeError as err:
            raise ParameterError(f'energy {energy!r} J has no normal mode of {chosen.label}: '
                                 f'{err}') from None
        if abs(orbit.energy - energy) <= 1e-4 * rise:
            far = orbit.modal_far - float(model.equilibrium()[chosen.modal])
            return max(abs(amplitude), abs(far))
        amplitude *= math.sqrt(rise / (orbit.energy - rest))
    raise ParameterError(f'energy {energy!r} J: the normal modes of {chosen.label} did not '
                         f'converge to it (last amplitude {amplitude:.6g}, energy '
                         f'{orbit.energy:.6g} J)')


def energy_target(gains: ControllerGains, model: MechanicalModel | None,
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


class AdaptiveLaw:
    """The ``adaptive`` regulator: :func:`adaptive_step` with its integral and cached target.

    The target energy and the bound are recomputed only when the gains object changes (the
    controller replaces it on a parameter change), not per step.

    Parameters
    ----------
    model : MechanicalModel, optional
        The robot (for ``amplitude_target`` and the bound, :func:`modal_reach`); without it
        the bound is ``alpha_max`` alone and only the energy band can be targeted.
    mode : int or str, optional
        The mode excited (index or declared name; default the model's).
    modal_coordinate : str, optional
        Its modal coordinate (default the mode's own).
    """

    def __init__(self, model: MechanicalModel | None = None, mode: int | str | None = None,
                 modal_coordinate: str | None = None) -> None:
        self.model = model
        self.mode = mode
        self.modal_coordinate = modal_coordinate
        self.integral = 0.0
        """Integral term ``u_I`` [N m]."""
        self._gains: ControllerGains | None = None
        self._target = math.nan
        self._limit = math.nan
        self._reach = None if model is None else modal_reach(model, mode, modal_coordinate)

    def target(self, gains: ControllerGains) -> tuple[float, float]:
        """``(E* [J], u_max [N m])`` for ``gains`` (cached while the gains object is the same)."""
        if gains is not self._gains:
            self._target = energy_target(gains, self.model, self.mode, self.modal_coordinate)
            self._limit = gains.alpha_max if self._reach is None else adaptive_limit(
                gains.alpha_max, gains.max_displacement, self._reach)
            self._gains = gains
        return self._target, self._limit

    def __call__(self, energy: float, theta: float, theta_dot: float, dt: float,
                 gains: ControllerGains) -> tuple[float, float]:
        """``(tau_E, alpha)`` of one step (:data:`RegulatorLaw`)."""
        target, limit = self.target(gains)
        tau_e, u, self.integral = adaptive_step(
            energy, theta, theta_dot, dt, self.integral, target, limit, gains.adaptation_kp,
            gains.adaptation_ki, gains.window_lower, gains.window_upper)
        return tau_e, u


@dataclass(frozen=True)
class Regulator:
    """A registered energy law: the factory of a fresh law and the law's own settings.

    Calling the record calls the factory: ``REGULATORS[name](model=..., mode=...,
    modal_coordinate=...)``.

    Attributes
    ----------
    factory : callable
        ``factory(model=None, mode=None, modal_coordinate=None) -> law``
        (:data:`RegulatorLaw`).
    settings : type or None
        Frozen dataclass of :func:`~softleg_control.validation.setting` fields, or None.
    """

    factory: Callable[..., RegulatorLaw]
    settings: type | None = None

    def __call__(self, model=None, mode: int | str | None = None,
                 modal_coordinate: str | None = None) -> RegulatorLaw:
        """A fresh law for ``model``, its ``mode`` and the mode's modal coordinate."""
        return self.factory(model=model, mode=mode, modal_coordinate=modal_coordinate)


def _stateless(law: RegulatorLaw) -> Callable[..., RegulatorLaw]:
    return lambda model=None, mode=None, modal_coordinate=None: law


REGULATORS: dict[str, Regulator] = {
    'bang_bang': Regulator(_stateless(_bang_bang_law)),
    'continuous': Regulator(_stateless(_continuous_law)),
    'adaptive': Regulator(AdaptiveLaw, AdaptiveSettings),
}
"""Regulator name -> :class:`Regulator` (see the module docstring)."""
