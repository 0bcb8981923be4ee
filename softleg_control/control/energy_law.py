"""The energy-law plug-in: one Python function, its compiled twin, its settings (no ROS).

An energy law decides the controller's energy action ``(tau_E, alpha)`` each step; the
controller applies ``tau_theta = alpha * tau_E`` [N m] on the modal coordinate. A law is one
module that builds an :class:`EnergyLaw` record and one entry in the registry
(:data:`~softleg_control.control.regulators.REGULATORS`, or the entry-point group
``softleg.laws`` of another package). The record holds:

1. ``function(params, state, new_state, energy, theta, theta_dot, dt) -> (tau_E, alpha)``, a
   module-level function of floats and float64 arrays, written in the subset numba compiles
   (no ``fastmath``), and the one source of both paths:

   - ``params``, shape (p,): what :attr:`~EnergyLaw.parameters` made of the gains;
   - ``state``, shape (s,) with ``s =`` :attr:`~EnergyLaw.memory`: the law's state after the
     previous step (zeros after a reset), read only;
   - ``new_state``, shape (s,): a copy of ``state`` on entry; the law writes the entries that
     change (the controller keeps it as the law's state);
   - ``energy`` [J] on the manifold, ``theta`` the modal coordinate from its equilibrium
     (units of the coordinate), ``theta_dot`` its rate (per second), ``dt`` [s] > 0 since
     the previous sample;
   - returns ``tau_E`` (the action) and ``alpha`` [N m] (the gain it used); it must not
     raise for finite inputs (the controller's step never does).

   The Python step calls ``function`` with tuples and lists of floats; the compiled step
   (:mod:`softleg_control.control.kernels`) calls :attr:`~EnergyLaw.compiled` (``function``
   compiled by numba for :func:`signature`) through its address :attr:`~EnergyLaw.kernel`,
   with arrays, and the outputs agree to the last bit (``test/test_fuzz_controller.py``,
   ``test/test_new_energy_law.py``).
2. ``parameters(gains, model, mode, modal_coordinate) -> tuple of float``: the law's
   ``params`` from the controller's gains (the energy band absolute) and the robot (a
   :class:`~softleg_control.models.base.MechanicalModel`, or None; the mode and modal
   coordinate as :meth:`~softleg_control.models.base.MechanicalModel.mode`); computed when the
   gains change, not per step; raises ``ParameterError`` for gains the law cannot use on that
   robot (the nodes refuse them).
3. ``settings``: a frozen dataclass of :func:`~softleg_control.validation.setting` fields (or
   None), the law's own parameters; they join the common ones in
   :class:`~softleg_control.control.controller.ControllerGains`, so the nodes declare,
   validate and change them live (names unique across laws).
4. ``memory``: ``s``, the length of the law's state (0 for a stateless law).
5. ``torques``: the gains fields [N m] the law may apply on the modal coordinate, checked
   against the efforts a model declares; ``swing``: the name of a setting that, when not 0,
   is the swing amplitude the law targets (the fit domain is sized on it), or None.

The compiled twin is cached by numba in the folder of :mod:`softleg_control.compiled_cache`;
the control steps call it through a function pointer, never inline it, so an edit of the law's
module reaches the compiled path (numba keys the twin's cache on that module's file; the
helpers it calls from softleg's own modules key the cache folder).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from softleg_control.jit import NUMBA, intrinsic
from softleg_control.models.base import MechanicalModel

__all__ = ['EnergyLaw', 'Regulator', 'LawFunction', 'signature', 'law_at']

LawFunction = Callable[..., tuple[float, float]]
"""``function(params, state, new_state, energy, theta, theta_dot, dt) -> (tau_E, alpha)``."""


def signature():
    """The numba signature every law's compiled twin has (module docstring, item 1).

    ``UniTuple(float64, 2)(float64[::1] x 3, float64 x 4)``; needs numba.
    """
    from numba.core import types

    vector = types.float64[::1]
    f8 = types.float64
    return types.UniTuple(f8, 2)(vector, vector, vector, f8, f8, f8, f8)


@dataclass(frozen=True)
class EnergyLaw:
    """A registered energy law (module docstring: the contract of each field).

    Calling the record gives a fresh :class:`Regulator`: ``REGULATORS[name](model=...,
    mode=..., modal_coordinate=...)``.

    Attributes
    ----------
    function : callable
        The law, ``function(params, state, new_state, energy, theta, theta_dot, dt) ->
        (tau_E, alpha)``.
    parameters : callable
        ``parameters(gains, model, mode, modal_coordinate) -> tuple of float``.
    settings : type or None
        Frozen dataclass of the law's own :func:`~softleg_control.validation.setting` fields.
    memory : int
        Length of the law's state, >= 0.
    torques : tuple of str
        Gains fields [N m] applied on the modal coordinate (checked against the efforts).
    swing : str or None
        The setting naming a swing amplitude the law targets when not 0.
    """

    function: LawFunction
    parameters: Callable[..., tuple[float, ...]]
    settings: type | None = None
    memory: int = 0
    torques: tuple[str, ...] = ('alpha',)
    swing: str | None = None

    def __call__(self, model: MechanicalModel | None = None, mode: int | str | None = None,
                 modal_coordinate: str | None = None) -> Regulator:
        """A fresh :class:`Regulator` of this law for ``model``, its ``mode`` and coordinate."""
        return Regulator(self, model, mode, modal_coordinate)

    @functools.cached_property
    def compiled(self) -> Any:
        """:attr:`function` compiled by numba for :func:`signature` (its dispatcher, cached).

        Compiled, or loaded from numba's cache, at the first access; None without numba.
        """
        if not NUMBA:
            return None
        import numba

        function = getattr(self.function, 'py_func', self.function)
        return numba.njit(signature(), cache=True)(function)

    @functools.cached_property
    def kernel(self) -> int | None:
        """Address of :attr:`compiled`'s code (int), None without numba.

        The compiled control steps call it through :func:`law_at`: one compiled step serves
        every law.
        """
        if self.compiled is None:
            return None
        code = self.compiled.overloads[signature().args]
        return code.library.get_pointer_to_function(code.fndesc.llvm_func_name)


class Regulator:
    """An :class:`EnergyLaw` bound to a robot, with its state: the controller's Python step.

    ``regulator(energy, theta, theta_dot, dt, gains) -> (tau_E, alpha)`` runs the law's
    :attr:`EnergyLaw.function` on :meth:`parameters` of ``gains`` and keeps the state.

    Parameters
    ----------
    law : EnergyLaw
        The law.
    model : MechanicalModel, optional
        The robot; laws that need none of it accept None.
    mode : int or str, optional
        The mode excited (index or declared name; default the model's).
    modal_coordinate : str, optional
        Its modal coordinate (default the mode's own).
    """

    def __init__(self, law: EnergyLaw, model: MechanicalModel | None = None,
                 mode: int | str | None = None, modal_coordinate: str | None = None) -> None:
        self.law = law
        self.model = model
        self.mode = mode
        self.modal_coordinate = modal_coordinate
        self.state = [0.0] * law.memory
        """The law's state after the last step, ``memory`` floats."""
        self._gains: Any = None
        self._params: tuple[float, ...] = ()

    def parameters(self, gains) -> tuple[float, ...]:
        """The law's ``params`` of ``gains`` (kept while the gains object is the same).

        Raises
        ------
        ParameterError
            If the law cannot use ``gains`` on the robot.
        """
        if gains is not self._gains:
            self._params = tuple(map(float, self.law.parameters(
                gains, self.model, self.mode, self.modal_coordinate)))
            self._gains = gains
        return self._params

    def __call__(self, energy: float, theta: float, theta_dot: float, dt: float,
                 gains) -> tuple[float, float]:
        """``(tau_E, alpha [N m])`` of one step; the state moves on."""
        new_state = list(self.state)
        tau_e, alpha = self.law.function(self.parameters(gains), self.state, new_state, energy,
                                         theta, theta_dot, dt)
        self.state = new_state
        return tau_e, alpha



def _law_at(context, address):
    """Numba intrinsic: the law compiled at ``address`` (int64) as a first-class function.

    numba's first-class function value holds three addresses; a call goes through
    ``jit_addr`` (numba's own calling convention, exceptions included) when it is not null.
    """
    from numba.core import cgutils, types

    function = types.FunctionType(signature())

    def codegen(context, builder, sig, args):
        law = cgutils.create_struct_proxy(function)(context, builder)
        law.jit_addr = builder.inttoptr(args[0], cgutils.voidptr_t)
        return law._getvalue()

    return function(types.int64), codegen


law_at = intrinsic(_law_at)
"""``law_at(address)`` in compiled code: the law of :attr:`EnergyLaw.kernel` to call."""
