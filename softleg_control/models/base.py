"""The mechanical-model protocol: what the Eigenmanifold engine, the controller and the plant need.

A model is a conservative mechanical system with ``n`` generalized coordinates ``q``::

    M(q) q_ddot = f(q, q_dot) + tau        E(q, q_dot) = 1/2 q_dot^T M(q) q_dot + V(q)

(``f`` holds gravity, the springs at rest displacement and the Coriolis/centrifugal terms),
measured and actuated through ``m`` series-elastic joints ``y``. A new robot is a subclass of
:class:`MechanicalModel` that provides, with these shapes (coordinate axis first for vectors,
so ``theta, r = q`` unpacks; floats or broadcast arrays in every entry):

1. ``name`` (registry key), ``coordinates`` (names of ``q``, shape ``(n,)``), ``units`` (their
   units), ``joints`` (default joint names, shape ``(m,)``), ``modes`` (mode name -> index of
   its modal coordinate, the dominant coordinate of its linear mode; the first is the default)
   and ``params`` (an instance of the frozen dataclass ``Parameters``, hashable: the model's
   identity in saved files);
2. ``symmetry``: ``None``, or the signs ``s`` of a reflection ``q - q* -> s (q - q*)`` that maps
   the equations of motion onto themselves (declared, never assumed: the engine uses it to halve
   its bases and quadratures only where the model says so);
3. :meth:`mass_matrix` ``(q) -> (..., n, n)`` (rows indexable as ``M[i][j]``; nested tuples
   for float input are fine, and fast in the control loop) and :meth:`potential`
   ``(q) -> (...)`` [J];
4. :meth:`acceleration` ``(q, q_dot, tau=None) -> (n, ...)``: ``q_ddot`` of the free model plus the
   generalized forces ``tau`` (shape ``(n, ...)``, units of force along each coordinate);
5. :meth:`from_joints` ``(y, y_dot) -> (q, q_dot)`` and :meth:`to_joints` ``(q, q_dot) -> (y,
   y_dot)``: the measurement map and its inverse (``y`` shape ``(m,)``);
6. :meth:`joint_torques` ``(q, tau_q) -> (m,)``: joint torques [N m] that produce the
   generalized forces ``tau_q`` (virtual work, ``tau_q = A(q)^T tau_y`` with ``A = dy/dq``);
   :attr:`joint_stiffness` ``(m,)`` [N m/rad] of the series springs, so a joint torque ``tau``
   is the motor displacement ``tau / k`` (:meth:`displacements`);
7. :meth:`check` ``(q)``: raise :class:`~softleg_control.errors.SingularStateError` at or beyond
   a singularity, :class:`~softleg_control.errors.StateError` for non-finite input; and
   :meth:`margin` ``(y) -> float``: the distance of a joint configuration to the nearest
   singularity [rad] (the smallest knee bend, for robots made of softleg's legs);
8. :meth:`rest_guess` ``() -> (n,)``: a start for the equilibrium search.

Optionally, :meth:`control_kernel`: the model's compiled control step (the leg's:
:mod:`softleg_control.models.leg_kernels`), which the controller runs on every sample it can.

From these the base class derives the rest numerically: :meth:`kinetic_energy`,
:meth:`energy`, :meth:`state_derivative`, :meth:`equilibrium` (a root of ``q_ddot(q, 0) = 0``,
never assumed) and :meth:`linear_modes` (``K v = omega^2 M v`` with ``K`` the stiffness at the
equilibrium). Subclasses may override any of them with a closed form (tested equal).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from softleg_control.errors import ParameterError

__all__ = ['MechanicalModel', 'LinearModes']

_EQUILIBRIUM_TOL = 1e-14     # scipy.optimize.root xtol (relative step)
_STIFFNESS_STEP = 1e-3       # finite-difference step of the stiffness, times the coordinate scale


@dataclass(frozen=True)
class LinearModes:
    """The linearization at the equilibrium: ``K v = omega^2 M v``.

    Attributes
    ----------
    frequencies : ndarray
        Angular frequencies ``omega`` [rad/s], ascending, shape (n,).
    shapes : ndarray
        Mode shapes as columns, ``M``-orthonormal, shape (n, n) (units of ``q``).
    names : tuple of str
        Name of each mode (``MechanicalModel.modes``: the mode whose modal coordinate dominates
        the shape), '' where no name claims it.
    """

    frequencies: np.ndarray
    shapes: np.ndarray
    names: tuple[str, ...]

    def frequency(self, mode: str) -> float:
        """Angular frequency [rad/s] of the named mode.

        Raises
        ------
        ParameterError
            If no linear mode carries that name.
        """
        if mode not in self.names:
            raise ParameterError(f'no linear mode named {mode!r}; modes: {list(self.names)}')
        return float(self.frequencies[self.names.index(mode)])


class MechanicalModel(ABC):
    """Base class of softleg's models (see the module docstring for the contract)."""

    name: ClassVar[str]
    Parameters: ClassVar[type]
    coordinates: ClassVar[tuple[str, ...]]
    units: ClassVar[tuple[str, ...]]
    joints: ClassVar[tuple[str, ...]]
    modes: ClassVar[dict[str, int]]
    params: Any

    _equilibrium: np.ndarray | None = None
    _linear_modes: LinearModes | None = None

    @property
    def symmetry(self) -> tuple[int, ...] | None:
        """Signs of the reflection ``q - q* -> s (q - q*)`` the model has, or None."""
        return None

    @classmethod
    @abstractmethod
    def from_parameters(cls, params: Mapping[str, Any]) -> MechanicalModel:
        """The model from flat node parameters (``leg.*`` ...); missing keys take defaults."""

    # ------------------------------------------------------------------ the instance provides

    @abstractmethod
    def mass_matrix(self, q):
        """Mass matrix ``M(q)``, shape (..., n, n)."""

    @abstractmethod
    def potential(self, q):
        """Potential energy ``V(q)`` [J] (springs at zero motor displacement, gravity)."""

    @abstractmethod
    def acceleration(self, q, q_dot, tau=None):
        """``q_ddot``, shape (n, ...), of state ``(q, q_dot)`` under generalized forces ``tau``."""

    @abstractmethod
    def from_joints(self, y, y_dot):
        """``(q, q_dot)`` of joint positions ``y`` [rad] and rates ``y_dot`` [rad/s]."""

    @abstractmethod
    def to_joints(self, q, q_dot):
        """``(y [rad], y_dot [rad/s])`` of the state ``(q, q_dot)``."""

    @abstractmethod
    def joint_torques(self, q, tau_q):
        """Joint torques [N m], shape (m,), producing the generalized forces ``tau_q`` at ``q``."""

    @property
    @abstractmethod
    def joint_stiffness(self) -> tuple[float, ...]:
        """Stiffness of each joint's series spring [N m/rad], shape (m,)."""

    @abstractmethod
    def check(self, q) -> None:
        """Raise ``SingularStateError`` / ``StateError`` where ``q`` is singular or non-finite."""

    @abstractmethod
    def margin(self, y) -> float:
        """Distance of joint positions ``y`` [rad] to the nearest singularity [rad]."""

    @abstractmethod
    def rest_guess(self) -> np.ndarray:
        """Starting point of the equilibrium search, shape (n,)."""

    def control_kernel(self) -> tuple[Any, np.ndarray] | None:
        """The model's compiled control step and its constants, or None (Python only).

        ``(step, constants)``: ``step`` a numba function of the contract of
        :mod:`softleg_control.control.kernels`, ``constants`` the float64 array it reads.
        """
        return None

    # ------------------------------------------------------------------ derived, generic

    def displacements(self, tau_joints) -> tuple[float, ...]:
        """Motor displacements ``tau_i / k_i`` [rad] that add the joint torques [N m]."""
        return tuple(t / k for t, k in zip(tau_joints, self.joint_stiffness, strict=True))

    def kinetic_energy(self, q, q_dot):
        """Kinetic energy ``1/2 q_dot^T M(q) q_dot`` [J]."""
        v = np.moveaxis(np.asarray(q_dot, dtype=float), 0, -1)
        mass = np.asarray(self.mass_matrix(q), dtype=float)
        return 0.5 * np.einsum('...i,...ij,...j->...', v, mass, v)

    def energy(self, q, q_dot):
        """Total energy ``T + V`` [J]."""
        return self.kinetic_energy(q, q_dot) + self.potential(q)

    def state_derivative(self, state, tau=None) -> np.ndarray:
        """Time derivative of ``state = (q, q_dot)`` (shape (2 n, ...)) for ODE solvers."""
        n = len(self.coordinates)
        q, q_dot = state[:n], state[n:]
        return np.concatenate([np.asarray(q_dot, dtype=float),
                               np.asarray(self.acceleration(q, q_dot, tau), dtype=float)])

    def equilibrium(self) -> np.ndarray:
        """Equilibrium ``q*``, shape (n,): the root of ``q_ddot(q, 0) = 0`` near the rest guess.

        ``scipy.optimize.root`` (hybrid Powell) to a relative step of 1e-14; cached.

        Raises
        ------
        ParameterError
            If no equilibrium is found (the springs cannot carry the robot).
        """
        if self._equilibrium is None:
            from scipy.optimize import root

            guess = np.asarray(self.rest_guess(), dtype=float)
            zero = np.zeros_like(guess)

            def rest_acceleration(q):
                return np.asarray(self.acceleration(tuple(q), tuple(zero)), dtype=float)

            try:
                solution = root(rest_acceleration, guess, method='hybr',
                                options={'xtol': _EQUILIBRIUM_TOL})
                ok = solution.success or np.max(np.abs(solution.fun)) < 1e-10
            except (ValueError, ArithmeticError) as err:
                raise ParameterError(f'{self.name}: no equilibrium near {guess.tolist()}: {err}'
                                     ) from None
            if not ok:
                raise ParameterError(f'{self.name}: no equilibrium near {guess.tolist()}: '
                                     f'{solution.message}')
            self._equilibrium = solution.x
        return self._equilibrium.copy()

    def equilibrium_energy(self) -> float:
        """Energy [J] at rest at the equilibrium."""
        return float(self.potential(tuple(self.equilibrium())))

    def stiffness_matrix(self) -> np.ndarray:
        """Stiffness ``K = -M dq_ddot/dq`` at the equilibrium, symmetrized, shape (n, n).

        Central differences with Richardson extrapolation (error O(h^4), h = 1e-3 times the
        coordinate's scale): about 1e-12 relative.
        """
        q0 = self.equilibrium()
        n = q0.size
        zero = (0.0,) * n

        def derivative(j, h):
            plus, minus = q0.copy(), q0.copy()
            plus[j] += h
            minus[j] -= h
            a_plus = np.asarray(self.acceleration(tuple(plus), zero), dtype=float)
            a_minus = np.asarray(self.acceleration(tuple(minus), zero), dtype=float)
            return (a_plus - a_minus) / (2.0 * h)

        jac = np.empty((n, n))
        for j in range(n):
            h = _STIFFNESS_STEP * max(1.0, abs(q0[j]))
            jac[:, j] = (4.0 * derivative(j, 0.5 * h) - derivative(j, h)) / 3.0
        stiffness = -np.asarray(self.mass_matrix(tuple(q0)), dtype=float) @ jac
        return 0.5 * (stiffness + stiffness.T)

    def linear_modes(self) -> LinearModes:
        """Linear modes at the equilibrium (:class:`LinearModes`); cached.

        Raises
        ------
        ParameterError
            If the equilibrium is unstable (some ``omega^2 <= 0``).
        """
        if self._linear_modes is None:
            import scipy.linalg

            q0 = tuple(self.equilibrium())
            mass = np.asarray(self.mass_matrix(q0), dtype=float)
            omega_sq, shapes = scipy.linalg.eigh(self.stiffness_matrix(), mass)
            if omega_sq[0] <= 0.0:
                raise ParameterError(
                    f'{self.name}: the equilibrium is unstable, omega^2 = {omega_sq[0]!r} '
                    f'rad^2/s^2 in the mode {shapes[:, 0].tolist()}')
            names = []
            for column in shapes.T:
                dominant = int(np.argmax(np.abs(column)))
                names.append(next((name for name, i in self.modes.items() if i == dominant),
                                  ''))
            self._linear_modes = LinearModes(np.sqrt(omega_sq), shapes, tuple(names))
        return self._linear_modes

    def modal_index(self, mode: str | None = None) -> int:
        """Index in ``q`` of the modal coordinate of ``mode`` (default: the first of ``modes``).

        Raises
        ------
        ParameterError
            If the mode is unknown.
        """
        if mode is None:
            mode = next(iter(self.modes))
        if mode not in self.modes:
            raise ParameterError(f'{self.name} has no mode {mode!r}; modes: {list(self.modes)}')
        return self.modes[mode]

    def mode_name(self, modal: int) -> str:
        """Name of the mode whose modal coordinate is ``q[modal]``."""
        return next(name for name, i in self.modes.items() if i == modal)

    def linear_frequency(self, mode: str | None = None) -> float:
        """Angular frequency [rad/s] of the linear mode named ``mode`` (default the first)."""
        if mode is None:
            mode = next(iter(self.modes))
        return self.linear_modes().frequency(mode)

