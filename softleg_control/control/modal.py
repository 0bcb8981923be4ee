"""The modal coordinate's view of a robot the energy laws share (no ROS).

What a unit generalized force on the modal coordinate asks of the joints
(:func:`modal_torques`, :func:`modal_reach`), and the exact normal modes' energy of an amplitude
and reach of an energy (:func:`normal_mode_energy`, :func:`normal_mode_reach`), the targets and
fit domains of the laws and the controller.
"""

from __future__ import annotations

import functools
import math

from softleg_control.errors import NormalModeError, ParameterError
from softleg_control.manifold.normal_modes import nnm_family
from softleg_control.models import build_model
from softleg_control.models.base import MechanicalModel

__all__ = ['modal_torques', 'modal_reach', 'normal_mode_energy', 'normal_mode_reach']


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
