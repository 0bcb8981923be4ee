"""The mechanical-model protocol: what the Eigenmanifold engine, the controller and the plant need.

A model is a conservative mechanical system with ``n`` generalized coordinates ``q``::

    M(q) q_ddot = f(q, q_dot) + tau        E(q, q_dot) = 1/2 q_dot^T M(q) q_dot + V(q)

(``f`` holds gravity, the springs at rest displacement and the Coriolis/centrifugal terms),
measured and actuated through ``m`` series-elastic joints ``y``. A new robot is a subclass of
:class:`MechanicalModel` that provides, with these shapes (coordinate axis first for vectors,
so ``theta, r = q`` unpacks; floats or broadcast arrays in every entry):

1. ``name`` (registry key), ``coordinates`` (names of ``q``, shape ``(n,)``), ``units`` (their
   units), ``joints`` (default joint names, shape ``(m,)``), ``modes`` (optional aliases, name
   -> index of the coordinate the named mode moves; the first is the default mode; empty: modes
   by index only, :class:`LinearModes`) and ``params`` (an instance of the frozen dataclass
   ``Parameters``, hashable: the model's identity in saved files; ``Model(params)`` builds the
   model and ``Parameters(**dataclasses.asdict(params))`` rebuilds ``params``);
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
:mod:`softleg_control.models.leg_kernels`), which the controller runs on every sample it can;
:attr:`effort_limits` (the joints' efforts, which bound the controller's action and
displacement), :meth:`controller_defaults` (controller settings sized for the robot) and
:attr:`margin_name` (what :meth:`margin` measures), :attr:`free_body` (its simulation measures a
free body's pose too: ``/body/odometry``, ``/feet/contacts``), and :attr:`companions`: where the
layers above the maths find the robot's own parts, ``kind -> 'module:attribute'``, imported only
when used (:func:`softleg_control.models.companion`): ``visuals`` (the bag's description, ``/tf``
and energy overlay: ``visuals(bag, simulator, controller, *, with_body, **kwargs)``, see
:func:`softleg_control.bags.visuals.run_visuals`), ``scene`` (the animation's drawing, a
:class:`softleg_control.bags.animation` scene class) and ``metrics`` (a bag's metrics,
``metrics(path, run)``, see :func:`softleg_control.bags.analysis.analyze_bag`) and ``urdf``
(the robot's generated description, ``urdf(params, name=...)``, ``softleg-urdf``), ``simulation``
(its simulation class: ``from_settings(settings)``, ``engines``, see
:meth:`softleg_sim.simulation.SimulatorSettings.simulation`); a plug-in model
brings its own, and a layer says in one line when a robot has none. ``docs/MODEL.md`` section
11 lists the shapes each method really receives from the engine and the controller.

From these the base class derives the rest numerically: :meth:`kinetic_energy`,
:meth:`energy`, :meth:`state_derivative`, :meth:`equilibrium` (a root of ``q_ddot(q, 0) = 0``,
never assumed), :meth:`linear_modes` (``K v = omega^2 M v`` with ``K`` the stiffness at the
equilibrium, ascending: mode ``N`` is the ``N``-th) and :meth:`mode` (a mode by index or alias,
with its modal coordinate). Subclasses may override any of them with a closed form (tested
equal).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from softleg_control.errors import ParameterError

__all__ = ['MechanicalModel', 'LinearModes', 'Mode']

_EQUILIBRIUM_TOL = 1e-14     # scipy.optimize.root xtol (relative step)
_STIFFNESS_STEP = 1e-3       # finite-difference step of the stiffness, times the coordinate scale
_SHARE_TIE = 1e-9            # modal shares closer than this are a tie (resolved by order)


@dataclass(frozen=True, eq=False)
class LinearModes:
    """The linearization at the equilibrium: ``K v = omega^2 M v``, modes by 1-based index.

    Mode ``N`` is the ``N``-th in ascending linear frequency (``N = 1 .. n``). A name a model
    declares (:attr:`MechanicalModel.modes`: name -> the coordinate the mode moves) is an alias
    of an index: names are assigned in declaration order, each to the mode, not yet claimed, in
    which its coordinate has the largest share (ties by order), so two names never share a mode.

    Attributes
    ----------
    frequencies : ndarray
        Angular frequencies ``omega`` [rad/s], ascending, shape (n,).
    shapes : ndarray
        Mode shapes as columns, ``M``-orthonormal (``V^T M V = 1``), shape (n, n) (units of
        ``q``).
    shares : ndarray
        ``shares[i, j] = |(M v_j)_i (v_j)_i|``, the share of coordinate ``i`` in mode ``j``,
        shape (n, n) (dimensionless). ``sum_i (M v)_i v_i = v^T M v = 1`` and
        ``sum_j (M v_j)_i (v_j)_i = (M V V^T)_ii = 1``: each column and each row sums to 1
        (when no product is negative), so a share is a fraction of the mode's kinetic energy,
        invariant under a change of units of any coordinate (unlike ``|v_i|``).
    names : tuple of str
        Declared name of each mode, '' where no name claims it.
    modal : tuple of int
        Index in ``q`` of each mode's modal coordinate: the declared coordinate of a named mode,
        else the coordinate of the largest share (ties by order).
    default : int
        1-based index of the default mode: the first declared name's, else 1.
    """

    frequencies: np.ndarray
    shapes: np.ndarray
    shares: np.ndarray
    names: tuple[str, ...]
    modal: tuple[int, ...]
    default: int = 1

    @classmethod
    def of(cls, omega, shapes, mass, declared: Mapping[str, int]) -> LinearModes:
        """The record of frequencies and ``M``-orthonormal shapes (in any order).

        Parameters
        ----------
        omega : array
            Angular frequencies [rad/s], shape (n,).
        shapes : array
            Shapes as columns, shape (n, n).
        mass : array
            ``M(q*)``, shape (n, n).
        declared : mapping
            :attr:`MechanicalModel.modes`.
        """
        omega = np.asarray(omega, dtype=float)
        order = np.argsort(omega, kind='stable')
        shapes = np.asarray(shapes, dtype=float)[:, order]
        shares = np.abs((np.asarray(mass, dtype=float) @ shapes) * shapes)
        names = [''] * len(order)
        modal = [_largest(column, range(len(column))) for column in shares.T]
        for name, coordinate in declared.items():
            free = [j for j in range(len(order)) if not names[j]]
            if not free:
                break
            j = _largest(shares[coordinate], free)
            names[j], modal[j] = name, coordinate
        first = next(iter(declared), None)
        default = names.index(first) + 1 if first in names else 1
        return cls(omega[order], shapes, shares, tuple(names), tuple(modal), default)

    def index(self, mode: int | str | None) -> int:
        """1-based index of ``mode``: an index (int, or its digits as text) or a declared name.

        None is :attr:`default`: the first declared name's mode, else 1.

        Raises
        ------
        ParameterError
            If ``mode`` is no index in ``1 .. n`` and no declared name.
        """
        n = len(self.frequencies)
        if mode is None:
            return self.default
        if isinstance(mode, str) and mode.strip().isdigit():
            mode = int(mode)
        if isinstance(mode, (int, np.integer)) and not isinstance(mode, bool):
            if 1 <= mode <= n:
                return int(mode)
        elif isinstance(mode, str) and mode and mode in self.names:
            return self.names.index(mode) + 1
        choices = ', '.join(f'{j + 1}' + (f' ({name})' if name else '')
                            for j, name in enumerate(self.names))
        raise ParameterError(f'no mode {mode!r}: a mode is an index 1 .. {n} in ascending linear '
                             f'frequency or a declared name; modes: {choices}')

    def frequency(self, mode: int | str | None = None) -> float:
        """Angular frequency [rad/s] of ``mode`` (:meth:`index`).

        Raises
        ------
        ParameterError
            If the mode is unknown.
        """
        return float(self.frequencies[self.index(mode) - 1])


def _largest(values, candidates) -> int:
    """The first of ``candidates`` whose value is the largest (to :data:`_SHARE_TIE`)."""
    candidates = list(candidates)
    top = max(values[j] for j in candidates)
    return next(j for j in candidates if values[j] >= top - _SHARE_TIE)


@dataclass(frozen=True, eq=False)
class Mode:
    """One linear mode chosen for the engine or the controller (:meth:`MechanicalModel.mode`).

    Attributes
    ----------
    index : int
        1-based index in ascending linear frequency.
    name : str
        Its declared name, '' if none.
    modal : int
        Index in ``q`` of the modal coordinate (the coordinate the amplitude is measured on).
    coordinate : str
        Name of the modal coordinate.
    frequency : float
        Linear angular frequency [rad/s].
    shape : ndarray
        The ``M``-orthonormal linear shape, shape (n,).
    """

    index: int
    name: str
    modal: int
    coordinate: str
    frequency: float
    shape: np.ndarray

    @property
    def label(self) -> str:
        """``the <name> mode``, else ``mode N``: how messages call the mode."""
        return f'the {self.name} mode' if self.name else f'mode {self.index}'

    @property
    def key(self) -> int | str:
        """The name, else the index: how an embedding file records the mode."""
        return self.name or self.index


class MechanicalModel(ABC):
    """Base class of softleg's models (see the module docstring for the contract)."""

    name: ClassVar[str]
    Parameters: ClassVar[type]
    coordinates: ClassVar[tuple[str, ...]]
    units: ClassVar[tuple[str, ...]]
    joints: ClassVar[tuple[str, ...]]
    modes: ClassVar[dict[str, int]] = {}
    companions: ClassVar[Mapping[str, str]] = {}
    free_body: ClassVar[bool] = False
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

    margin_name: ClassVar[str] = 'margin to the singularity'
    """What :meth:`margin` measures, for messages (``knee bend`` for softleg's legs)."""

    effort_limits: tuple[float, ...] | None = None
    """Largest torque of each joint [N m], shape (m,), where the robot declares them (a
    description's ``<limit effort>``), else None: the controller's action and displacement
    bounds are checked against them."""

    def controller_defaults(self) -> dict[str, Any]:
        """Controller settings sized for this model (``ControllerGains`` field -> value).

        The settings a node or the headless runner is not given take these values; empty (the
        base class, the leg) keeps the defaults of ``ControllerGains``. A description returns,
        e.g., a ``max_joint_angle`` beyond its joint limits.
        """
        return {}

    def survey_amplitudes(self, mode: Mode) -> tuple[float, tuple[float, ...]]:
        """Default fit-domain amplitude and table amplitudes of ``mode`` (``softleg-manifold``).

        In units of the mode's modal coordinate, from the equilibrium; the base class's suit a
        joint-angle coordinate of small swings (0.1 rad; 0.02, 0.05, 0.1 rad).
        """
        return 0.1, (0.02, 0.05, 0.1)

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

        ``scipy.optimize.root`` (hybrid Powell) in the shift from the guess, to a relative step
        of 1e-14; cached.

        Raises
        ------
        ParameterError
            If no equilibrium is found (the springs cannot carry the robot).
        """
        if self._equilibrium is None:
            from scipy.optimize import root

            guess = np.asarray(self.rest_guess(), dtype=float)
            zero = np.zeros_like(guess)

            def rest_acceleration(shift):
                q = guess + shift
                return np.asarray(self.acceleration(tuple(q), tuple(zero)), dtype=float)

            # In the shift from the guess: MINPACK's difference steps are relative to the
            # unknowns, so a coordinate of 1e-9 (a symmetric robot's) would get a step of
            # 1e-17, below the model's rounding; from zero they start at 1.5e-8.
            try:
                solution = root(rest_acceleration, zero, method='hybr',
                                options={'xtol': _EQUILIBRIUM_TOL})
                ok = solution.success or np.max(np.abs(solution.fun)) < 1e-10
            except (ValueError, ArithmeticError) as err:
                raise ParameterError(f'{self.name}: no equilibrium near {guess.tolist()}: {err}'
                                     ) from None
            if not ok:
                raise ParameterError(f'{self.name}: no equilibrium near {guess.tolist()}: '
                                     f'{solution.message}')
            self._equilibrium = guess + solution.x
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
        """Linear modes at the equilibrium (:class:`LinearModes`), ascending; cached.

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
            self._linear_modes = LinearModes.of(np.sqrt(omega_sq), shapes, mass, self.modes)
        return self._linear_modes

    def mode(self, mode: int | str | None = None, modal_coordinate: str | None = None) -> Mode:
        """The linear mode ``mode`` with its modal coordinate (:class:`Mode`).

        Parameters
        ----------
        mode : int or str, optional
            Index in ascending linear frequency (``1 .. n``, an int or its digits) or a name of
            :attr:`modes`; None: the first declared name's mode, else 1.
        modal_coordinate : str, optional
            Name of the coordinate to measure the mode's amplitude on; default the mode's
            own (:attr:`LinearModes.modal`). It must move in the linear mode.

        Raises
        ------
        ParameterError
            If the mode or the coordinate is unknown, or the coordinate does not move in the
            mode (the shape's entry is zero).
        """
        modes = self.linear_modes()
        index = modes.index(mode)
        shape = modes.shapes[:, index - 1]
        modal = modes.modal[index - 1]
        if modal_coordinate is not None:
            if modal_coordinate not in self.coordinates:
                raise ParameterError(f'modal_coordinate must be one of '
                                     f'{list(self.coordinates)}, got {modal_coordinate!r}')
            modal = self.coordinates.index(modal_coordinate)
            if not modes.shares[modal, index - 1] > _SHARE_TIE:
                raise ParameterError(
                    f'modal_coordinate {modal_coordinate!r} does not move in mode {index} '
                    f'(share {modes.shares[modal, index - 1]:.3g} of the shape '
                    f'{shape.tolist()}): its amplitude cannot name the mode')
        return Mode(index, modes.names[index - 1], modal, self.coordinates[modal],
                    float(modes.frequencies[index - 1]), shape)

    def modal_index(self, mode: int | str | None = None) -> int:
        """Index in ``q`` of the modal coordinate of ``mode`` (:meth:`mode`).

        Raises
        ------
        ParameterError
            If the mode is unknown.
        """
        return self.mode(mode).modal

    def mode_name(self, modal: int) -> str:
        """Declared name of the mode whose modal coordinate is ``q[modal]`` ('' if none)."""
        return next((name for name, i in self.modes.items() if i == modal), '')

    def linear_frequency(self, mode: int | str | None = None) -> float:
        """Angular frequency [rad/s] of the linear mode ``mode`` (:meth:`mode`)."""
        return self.linear_modes().frequency(mode)
