"""Exact normal modes of any model: brake orbits, arclength continuation, Floquet (no ROS).

A normal mode of a :class:`~softleg_control.models.base.MechanicalModel` with ``n``
coordinates ``q``, modal coordinate ``q_m`` (:meth:`MechanicalModel.modal_index`) and
equilibrium ``q*`` is named by its signed amplitude ``A``: it starts at rest at the turning
point ``q_m = q*_m + A``, the other ``n - 1`` coordinates ``u`` unknown (``docs/MODEL.md``
section 8: for the leg ``theta_turn = theta* + A``; for the massless leg ``theta* = 0`` and
``A`` is the old amplitude). Integrated until the modal velocity returns to 0 (the far turning
point, half a period), the orbit is a time-reversal-symmetric periodic (brake) orbit exactly
when every other velocity is 0 there too: ``n - 1`` conditions ``F(A, u) = 0``, solved by
Newton-Broyden (a forward-difference Jacobian at the start and after a refused step, secant
updates otherwise, none from a step shorter than the difference step: it would measure the
integration's rounding; on stiff chains Newton with the exact Jacobian, below), until its
step is below 1e-12 or ``F`` stalls at the integration's rounding floor
(:meth:`_Shooter.floor`). The modal
coordinate's turning is watched through the linear mode ``v``: ``eta = v_m v^T M* (q - q*)``
(``M*`` the mass matrix at ``q*``), ``q_m - q*_m`` on the linear mode and blind to every
other, ``M*``-orthogonal mode. Where many stiffer modes lie
above (the n-link tentacle: 1294 against 4.87 rad/s at n = 10), ``q_m`` itself carries their
ripple: a displacement ``e`` off the mode accelerates it by up to ``omega_max^2 e``, which
already at ``e ~ 1e-4 A`` hides the mode's own pull ``omega^2 A`` and puts zeros into its
velocity every fast half-period; ``eta`` has neither, and ``F`` stays smooth.

No reflection symmetry is assumed: the link-mass leg leans, and its two turning points are
not opposite. Where :attr:`MechanicalModel.symmetry` declares a reflection that flips the
modal coordinate, the quarter orbit to ``eta = 0``
(reflection-odd coordinates at ``q*``, reflection-even velocities 0 there) gives the same
orbits at half the cost (``use_symmetry``; ``test/test_normal_modes.py`` checks both agree).

The family is continued by pseudo-arclength in ``z = (A, u)`` from the linear mode, so it
passes folds in the amplitude; each requested amplitude is solved exactly where the branch
first crosses it. The massless leg of stiffness 12 N m/rad and rest knee angle 2.5 rad (other
parameters the defaults; crouched, ``r* = 0.3322 m``, swing 6.555 rad/s above radial
3.534 rad/s) folds twice: its amplitude grows to 0.8253 rad (``r_turn = 0.628 m``), turns back
to 0.8215 rad (``r_turn = 0.678 m``) and grows again until the turning point reaches the
straight leg at 0.8318 rad. Amplitude 0.824 rad is found on the first rise
(``r_turn = 0.608 m``), 0.827 rad only past both folds (``r_turn = 0.698 m``); amplitudes past
the end raise
:class:`~softleg_control.errors.NormalModeError` naming the largest amplitude reached and the
first fold.

Where the mode lies far below the stiffest one (``omega_max > 30 omega``: the n-link tentacle
from n = 5, 3635 against 3.49 rad/s at n = 20), the explicit integrator's step is bound by the
stiffest mode (DOP853 near ``h omega_max = 1.9``: 2300 steps per half period at n = 20) and a
forward-difference Jacobian costs ``n`` such integrations. There the segment is collocated
instead (:mod:`softleg_control.manifold.collocation`: Gauss-Legendre, 4 stages, order 8,
A-stable and symmetric, steps of ``h omega = 0.1`` on the mode's own time scale: 31 per half
period at any n), and the same integration gives the exact derivative of its discrete steps,
so ``dF/dz`` costs no further integration and Newton converges quadratically (no Broyden
updates). On the 5-link tentacle both paths give the same orbits (periods to 3e-15 relative,
turning points to 3e-14 rad: ``test/test_normal_modes_highdim.py``).

Floquet multipliers come from the variational equations over the integrated segment
(``d Phi / dt = Df(x) Phi``, ``Df`` by central differences, fourth-order Magnus steps on the
mode's own time scale, so that stiff modes cost no more steps; collocated: on the collocation
steps, which land on the sample times), composed by the time reversal
``R (q, q_dot) = (q, -q_dot)`` into the monodromy ``M = R Phi_h^-1 R Phi_h`` over one period
(``Phi_h`` over half a period; from the quarter orbit ``Phi_h = S Phi_q^-1 S Phi_q`` with
``S`` the reflection times ``R``).

The ground truth the polynomial embeddings (:mod:`softleg_control.manifold.embedding`) are
measured against (:func:`embedding_error`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from softleg_control.errors import NormalModeError, ParameterError, StateError
from softleg_control.manifold.collocation import Collocation, StepError, magnus_step
from softleg_control.models.base import MechanicalModel, Mode

__all__ = ['NormalMode', 'OrbitDeviation', 'embedding_error', 'nnm_family']


_SHOOT_RTOL = 1e-12
_SHOOT_ATOL = 1e-13
_NEWTON_STEPS = 12           # corrector iterations before the step is refused
_NEWTON_TOL = 1e-12          # last Newton step [units of q] of an exact (requested) orbit
_BRANCH_TOL = 1e-10          # last corrector step [units of q] of a point on the branch
_STALL = 0.5                 # |F| ratio over an iteration above which Newton has stalled
_JACOBIAN_STEP = 1e-7        # forward-difference step of F [units of q]
_VARIATIONAL_STEP = 1e-5     # central-difference step of Df, times max(1, |x_i|)
_START_AMPLITUDE = 0.02      # first amplitude of a branch [mode scale]
_MAX_STEP = 0.1              # largest arclength step in z [mode scale]
_MIN_STEP = 2e-4             # smallest arclength step before the family counts as ended
_MAX_BRANCH_STEPS = 400      # continuation steps before giving up
_NATURAL_SLOPE = 0.5         # |dA/ds| above which a step may land on a target amplitude
_SINGULAR_MARGIN = 1e-3      # MechanicalModel.margin [rad] at which an orbit is refused
_TIME_LIMIT = 2.0            # longest segment searched, in linear periods of the mode
_MAGNUS_STEP = 0.01          # h omega (the mode's) of the variational Magnus grid
_MIN_MAGNUS_STEPS = 64
_STIFF_RATIO = 30.0          # omega_max / omega above which the orbit is collocated
_STAGES = 4                  # stages of the Gauss-Legendre collocation (order 8)
_COLLOCATION_STEP = 0.1      # h omega (the mode's) of the collocation
_EVENT_ITERATIONS = 8        # Newton steps on the last step's length at the turning point
_UNIT_CIRCLE_TOL = 1e-6      # |mu| - 1 above which a non-trivial multiplier is unstable


@dataclass(frozen=True, eq=False)
class NormalMode:
    """One exact normal mode: a time-reversal-symmetric periodic (brake) orbit of the model.

    The orbit starts at rest at the turning point ``q_turn`` (``t = 0``), reaches the far
    turning point ``q_far`` at rest after half a period and returns by time reversal:
    ``q(T - t) = q(t)``, ``q_dot(T - t) = -q_dot(t)``.

    Coordinates are also attributes by name: for the leg ``orbit.theta``, ``orbit.r`` (shape
    (N,), from ``q``), ``orbit.theta_dot``, ``orbit.r_dot`` (from ``q_dot``),
    ``orbit.theta_turn``, ``orbit.r_turn`` (from ``q_turn``), ``orbit.theta_far``,
    ``orbit.r_far`` (from ``q_far``).

    Attributes
    ----------
    amplitude : float
        Signed amplitude ``A`` [units of the modal coordinate]: ``q_turn[modal] = q*_m + A``.
    energy : float
        Total energy [J] (:meth:`MechanicalModel.energy` at the turning point).
    period : float
        Period ``T`` [s].
    q_turn : ndarray
        The turning point (at rest at ``t = 0``), shape (n,).
    q_far : ndarray
        The far turning point (at rest at ``t = T / 2``), shape (n,).
    floquet : ndarray
        The ``2 n`` Floquet multipliers (eigenvalues of the monodromy matrix), complex,
        shape (2 n,): ``floquet[:2]`` are the trivial pair at 1 (the flow and the family
        direction, a Jordan block: accurate only to about the square root of the integration
        error), the others sorted by argument.
    stable : bool
        Every non-trivial multiplier on or inside the unit circle (to 1e-6): linearly stable.
    coordinates : tuple of str
        Names of ``q``, shape (n,).
    modal : int
        Index of the modal coordinate in ``q``.
    t : ndarray
        Sample times [s] over one period, from 0 to ``period`` inclusive, shape (N,).
    q, q_dot : ndarray
        The orbit at ``t`` [units of q, per second], shape (n, N).
    """

    amplitude: float
    energy: float
    period: float
    q_turn: np.ndarray
    q_far: np.ndarray
    floquet: np.ndarray
    stable: bool
    coordinates: tuple[str, ...]
    modal: int
    t: np.ndarray
    q: np.ndarray
    q_dot: np.ndarray

    @property
    def modal_far(self) -> float:
        """Modal coordinate at the far turning point [units of q_m]."""
        return float(self.q_far[self.modal])

    @property
    def r_turn(self) -> float:
        """Turning value of the first non-modal coordinate (the leg's ``r_turn`` [m])."""
        return float(self.q_turn[1 if self.modal == 0 else 0])

    def __getattr__(self, name: str):
        """``<coordinate>``, ``<coordinate>_dot``, ``_turn``, ``_far`` by coordinate name."""
        names = self.__dict__.get('coordinates', ())
        for suffix, field, scalar in (('', 'q', False), ('_dot', 'q_dot', False),
                                      ('_turn', 'q_turn', True), ('_far', 'q_far', True)):
            base = name.removesuffix(suffix) if suffix else name
            if (not suffix or name.endswith(suffix)) and base in names:
                value = self.__dict__[field][names.index(base)]
                return float(value) if scalar else value
        raise AttributeError(f'{type(self).__name__!r} object has no attribute {name!r}')


@dataclass(frozen=True)
class OrbitDeviation:
    """How far an embedding is from one exact orbit (:func:`embedding_error`).

    Attributes
    ----------
    amplitude : float
        Signed amplitude of the orbit [units of the modal coordinate].
    energy : float
        Energy of the orbit [J].
    x_error : float
        ``max_k max |X_k - q_k|`` over the non-modal coordinates ``k`` along the orbit samples
        [units of q] (for the leg ``max |X(theta, theta_dot) - r|`` [m]).
    x_dot_error : float
        ``max_k max |Xdot_k - q_dot_k|`` likewise [units of q per second].
    """

    amplitude: float
    energy: float
    x_error: float
    x_dot_error: float

    @property
    def r_error(self) -> float:
        """The leg's name of :attr:`x_error` [m]."""
        return self.x_error

    @property
    def r_dot_error(self) -> float:
        """The leg's name of :attr:`x_dot_error` [m/s]."""
        return self.x_dot_error


class _FamilyEnd(Exception):
    """One shooting or corrector attempt failed (the message says why); a smaller step may not."""


class _Shooter:
    """The shooting problem ``F(A, u) = 0`` of one mode of one model.

    The unknowns are scaled by the mode's own scale (:meth:`scaled`), so that the steps,
    tolerances and the step budget of the continuation do not depend on the units a model is
    written in.

    Parameters
    ----------
    model : MechanicalModel
        The model.
    mode : Mode
        The mode and its modal coordinate (:meth:`MechanicalModel.mode`).
    use_symmetry : bool
        Use the quarter orbit where the model declares a reflection flipping ``q_m``.
    reach : float
        The largest amplitude requested [units of q_m], > 0: the mode's scale.
    """

    def __init__(self, model: MechanicalModel, mode: Mode, use_symmetry: bool,
                 reach: float) -> None:
        self.model = model
        modal = self.modal = mode.modal
        self.n = len(model.coordinates)
        self.others = [k for k in range(self.n) if k != modal]
        self.q_star = np.asarray(model.equilibrium(), dtype=float)
        signs = model.symmetry
        self.signs = (np.asarray(signs, dtype=float)
                      if use_symmetry and signs is not None and signs[modal] == -1 else None)
        column = mode.shape
        self.slope = column[self.others] / column[modal]
        self.omega = mode.frequency
        self.omega_max = float(np.max(model.linear_modes().frequencies))
        self.limit = _TIME_LIMIT * 2.0 * math.pi / self.omega
        self.velocity_scale = np.concatenate([np.ones(self.n),
                                              np.full(self.n, self.omega_max)])
        """State scale of the variational exponentials (:func:`magnus_step`), shape (2 n,)."""
        self.collocation = None
        """The Gauss-Legendre collocation where the mode lies far below the stiffest one
        (``omega_max > 30 omega``; else None: DOP853)."""
        if self.omega_max > _STIFF_RATIO * self.omega:
            self.collocation = Collocation(model.state_derivative, self.velocity_scale, _STAGES)
        self.step = _COLLOCATION_STEP / self.omega
        self._last = None
        self.name = mode.label
        self.unit = model.units[modal]
        # The mode's scale: the requested reach on the modal coordinate (a power of two, so that
        # scaled amplitudes are exact), on each other coordinate the displacement that stores
        # as much potential energy, sqrt(K_mm / K_kk) times as much (K the stiffness at q*).
        stiffness = np.diag(model.stiffness_matrix())
        reach = 2.0 ** round(math.log2(reach))
        scale = reach * np.sqrt(stiffness[modal] / stiffness)
        self.scale = np.concatenate([[reach], scale[self.others]])
        """Scale of each unknown ``z = (A, u)`` [units of q]: ``z = z* + scale * zeta``."""
        self.origin = np.concatenate([[0.0], self.q_star[self.others]])
        self.lift = np.zeros((2 * self.n, self.n))
        """``d start / d zeta``, shape (2 n, n): the turning point's change per unknown."""
        self.lift[[modal] + self.others, np.arange(self.n)] = self.scale
        mass = np.asarray(model.mass_matrix(tuple(self.q_star.tolist())), dtype=float)
        self.filter = column[modal] * (mass @ column)
        """``w = v_m M* v``, shape (n,): ``eta = w . (q - q*)`` is the modal coordinate's
        displacement seen through the linear mode (``eta = q_m - q*_m`` on the linear mode
        ``v``, 0 on every other mode, which is ``M*``-orthogonal to ``v``)."""
        direction = self.linear_guess(1.0)
        self.run = abs(direction[0]) / float(np.linalg.norm(direction))
        """``|dA/ds|`` along the linear mode in the scaled unknowns (1: the modal coordinate
        alone; about ``1/sqrt(n)`` where ``n`` coordinates move alike)."""

    def scaled(self, z: np.ndarray) -> np.ndarray:
        """``zeta = (z - z*) / scale`` of ``z = (A, u)``, ``z* = (0, u*)`` (dimensionless)."""
        return (z - self.origin) / self.scale

    def unscaled(self, zeta: np.ndarray) -> np.ndarray:
        """``z = (A, u)`` of the scaled unknowns ``zeta`` (:meth:`scaled` reversed)."""
        return self.origin + self.scale * zeta

    def size(self, zeta: np.ndarray) -> np.ndarray:
        """``max(1, |z_j| / scale_j)``, shape (n,): the magnitude steps are relative to."""
        z = self.unscaled(zeta)
        z[0] += self.q_star[self.modal]
        return np.maximum(1.0, np.abs(z) / self.scale)

    # -------------------------------------------------------------- one segment

    def start(self, zeta: np.ndarray) -> np.ndarray:
        """The state at rest at the turning point of ``zeta`` (scaled ``(A, u)``), (2 n,)."""
        z = self.unscaled(zeta)
        q = np.empty(self.n)
        q[self.modal] = self.q_star[self.modal] + z[0]
        q[self.others] = z[1:]
        return np.concatenate([q, np.zeros(self.n)])

    def _rhs(self, t, y):
        return self.model.state_derivative(tuple(y.tolist()))

    def segment(self, z: np.ndarray, dense: bool = False):
        """Integrate from the turning point of ``z`` to the end of the segment.

        The segment ends at the far turning point (``eta_dot`` back to 0, ``eta`` the modal
        coordinate through the linear mode: :attr:`filter`) or, on the symmetric path, at the
        modal crossing ``eta = 0``.

        Returns
        -------
        t_end : float
            Duration of the segment [s].
        y_end : ndarray
            State at its end, shape (2 n,).
        solution : OdeResult or ndarray or None
            With ``dense``: the ``solve_ivp`` result with its dense output; collocated: the
            propagator ``d y_end / d y0`` of the discrete steps, shape (2 n, 2 n).

        Raises
        ------
        _FamilyEnd
            If the orbit leaves the valid states, nears a singularity, is not pulled back
            toward the equilibrium, or does not end within two linear periods.
        """
        from scipy.integrate import solve_ivp

        model, n = self.model, self.n
        side = 1.0 if z[0] > 0.0 else -1.0
        y0 = self.start(z)
        where = (f'from {", ".join(f"{model.coordinates[k]} = {y0[k]:.6g}" for k in range(n))}')
        w = self.filter
        try:
            model.check(tuple(y0[:n]))
            pull = side * float(w @ np.asarray(self._rhs(0.0, y0), dtype=float)[n:])
        except StateError as err:
            raise _FamilyEnd(f'the turning point leaves the valid states {where}: {err}'
                             ) from None
        if not pull < 0.0:
            raise _FamilyEnd(f'the modal coordinate is not pulled back toward the equilibrium '
                             f'{where}')
        if self.collocation is not None:
            return self._collocate(z, y0, side, where)
        if self.signs is None:
            def end(t, y):
                return side * float(w @ y[n:])

            end.direction = 1.0
        else:
            offset = float(w @ self.q_star)

            def end(t, y):
                return side * (float(w @ y[:n]) - offset)

            end.direction = -1.0
        end.terminal = True

        def singular(t, y):
            joints, _ = model.to_joints(tuple(y[:n].tolist()), tuple(y[n:n + n].tolist()))
            return model.margin(joints) - _SINGULAR_MARGIN

        singular.terminal = True
        try:
            solution = solve_ivp(self._rhs, (0.0, self.limit), y0, method='DOP853',
                                 rtol=_SHOOT_RTOL, atol=_SHOOT_ATOL, events=(end, singular),
                                 dense_output=dense)
        except StateError as err:
            raise _FamilyEnd(f'the orbit leaves the valid states {where}: {err}') from None
        if solution.t_events[1].size:
            raise _FamilyEnd(f'a knee straightens (margin to the singularity below '
                             f'{_SINGULAR_MARGIN} rad) {where}')
        if solution.status != 1 or solution.t_events[0].size == 0:
            raise _FamilyEnd(f'the modal coordinate does not turn back within '
                             f'{self.limit:.3g} s {where}: the orbit falls')
        return (float(solution.t_events[0][0]), solution.y_events[0][0],
                solution if dense else None)

    def _ending(self, side: float) -> tuple[np.ndarray, float, np.ndarray]:
        """``(normal, offset, rows)``: the segment ends where ``normal . y - offset`` rises to 0.

        ``normal`` shape (2 n,): the end event of :meth:`segment` on the ``side`` (+-1, the
        amplitude's sign) as a linear function of the state, negative along the segment;
        ``rows`` (n - 1,) the state entries that :meth:`residual` reads.
        """
        n, w = self.n, side * self.filter
        others = np.asarray(self.others)
        zeros = np.zeros(n)
        if self.signs is None:
            return np.concatenate([zeros, w]), 0.0, n + others
        odd = self.signs[self.others] < 0.0
        return -np.concatenate([w, zeros]), -float(w @ self.q_star), np.where(odd, others,
                                                                              n + others)

    def _advance(self, y: np.ndarray, h: float, jac: np.ndarray, guess: np.ndarray,
                 where: str):
        """One collocation step (:meth:`Collocation.step`), failures as :class:`_FamilyEnd`."""
        try:
            return self.collocation.step(y, h, jac, guess)
        except (StepError, StateError) as err:
            raise _FamilyEnd(f'the orbit cannot be integrated {where}: {err}') from None

    def _guard(self, y: np.ndarray, where: str) -> None:
        joints, _ = self.model.to_joints(tuple(y[:self.n].tolist()),
                                         tuple(y[self.n:].tolist()))
        if self.model.margin(joints) < _SINGULAR_MARGIN:
            raise _FamilyEnd(f'a knee straightens (margin to the singularity below '
                             f'{_SINGULAR_MARGIN} rad) {where}')

    def _collocate(self, z: np.ndarray, y0: np.ndarray, side: float, where: str):
        """:meth:`segment` by Gauss-Legendre collocation, with ``dF/dzeta`` kept for z.

        Steps of ``h = 0.1 / omega`` (the mode's); the propagator ``Phi`` of the discrete steps
        (:meth:`Collocation.tangent`), whose last stage Jacobian is the next step's Newton
        matrix. The step that crosses the end is cut at the root of the
        end condition on its collocation polynomial, then its length corrected by Newton
        (``d/dh (normal . y) = normal . f``) until it moves by less than 1e-15 of the time.
        ``dF/dzeta = P (Phi + f(y_end) dt/dy0) lift``, ``dt/dy0 = -normal Phi / normal . f``
        (the end moves with the start), is kept with ``z`` for :meth:`jacobian`.
        """
        col, h, n2 = self.collocation, self.step, 2 * self.n
        normal, offset, rows = self._ending(side)
        jac = col.jacobians(y0[:, None])[0]
        guess = h * np.outer(np.asarray(self.model.state_derivative(y0), dtype=float), col.c)
        y, t, phi = y0, 0.0, np.eye(n2)
        while True:
            y_new, z_step, _ = self._advance(y, h, jac, guess, where)
            if t > 0.0 and normal @ y_new - offset >= 0.0:
                break
            step_phi, jac = col.tangent(y, z_step, h)
            phi = step_phi @ phi
            guess = col.dense(y, z_step, 1.0 + col.c) - y_new[:, None]
            y, t = y_new, t + h
            self._guard(y, where)
            if t > self.limit:
                raise _FamilyEnd(f'the modal coordinate does not turn back within '
                                 f'{self.limit:.3g} s {where}: the orbit falls')
        # The end inside this step: the root in (0, 1] of the end condition on the collocation
        # polynomial (order s + 1), then the step's length by Newton on the exact step ends.
        fraction = col.crossing(y, z_step, normal, offset)
        cut = fraction * h
        for _ in range(_EVENT_ITERATIONS):
            y_end, z_end, _ = self._advance(y, cut, jac, col.dense(y, z_step, col.c * cut / h)
                                            - y[:, None], where)
            rate = np.asarray(self.model.state_derivative(y_end), dtype=float)
            shift = -(normal @ y_end - offset) / (normal @ rate)
            if abs(shift) <= 1e-15 * (t + cut):
                break
            cut += shift
        else:
            raise _FamilyEnd(f'the turning point is not found to 1e-15 of the time {where}')
        self._guard(y_end, where)
        phi = col.tangent(y, z_end, cut)[0] @ phi
        moved = phi @ self.lift                                          # (2n, n)
        dt = -(normal @ moved) / (normal @ rate)
        self._last = (z.tobytes(), (moved + np.outer(rate, dt))[rows])
        return t + cut, y_end, phi

    def residual(self, z: np.ndarray) -> np.ndarray:
        """``F(A, u)``, shape (n - 1,): the conditions at the end of the segment.

        Other velocities at the far turning point; on the symmetric path, at the modal
        crossing the reflection-even velocities and the reflection-odd coordinates (from
        ``q*``).
        """
        _, y, _ = self.segment(z)
        n = self.n
        if self.signs is None:
            return y[n:][self.others]
        odd = self.signs[self.others] < 0.0
        return np.where(odd, y[:n][self.others] - self.q_star[self.others],
                        y[n:][self.others])

    def floor(self, z: np.ndarray) -> np.ndarray:
        """The rounding floor of :meth:`residual` at ``z``, shape (n - 1,) [units of F].

        Each integration step keeps its error on a coordinate within ``dq = atol + rtol |q|``
        (``|q|`` the largest coordinate at the turning point, ``atol`` 1e-13, ``rtol`` 1e-12
        of DOP853); a position error ``dq`` on the stiffest mode (``omega_max``) carries a
        velocity error ``omega_max dq``, so a velocity condition cannot be met below
        ``dv = atol + omega_max dq``, a coordinate condition (symmetric path) below ``dq``.
        """
        q = self.start(z)[:self.n]
        dq = _SHOOT_ATOL + _SHOOT_RTOL * float(np.max(np.abs(q)))
        dv = _SHOOT_ATOL + self.omega_max * dq
        if self.signs is None:
            return np.full(self.n - 1, dv)
        return np.where(self.signs[self.others] < 0.0, dq, dv)

    def jacobian(self, z: np.ndarray, f0: np.ndarray) -> np.ndarray:
        """``dF/dzeta``, shape (n - 1, n): by forward differences, or collocated.

        On the collocation path from the propagator of the segment of ``z`` (kept by the last
        :meth:`residual` at ``z``, else integrated once).
        """
        if self.collocation is not None:
            if self._last is None or self._last[0] != z.tobytes():
                self.segment(z)
            return self._last[1].copy()
        jac = np.empty((self.n - 1, self.n))
        steps = _JACOBIAN_STEP * self.size(z)
        for j in range(self.n):
            dz = z.copy()
            dz[j] += steps[j]
            jac[:, j] = (self.residual(dz) - f0) / steps[j]
        return jac

    def linear_guess(self, amplitude: float) -> np.ndarray:
        """Scaled ``zeta`` on the linear mode at ``amplitude`` (scaled too), shape (n,)."""
        z = np.concatenate([[amplitude], amplitude * self.slope]) * self.scale[0]
        return np.concatenate([[amplitude], z[1:] / self.scale[1:]])

    # -------------------------------------------------------------- correctors

    def correct(self, z_pred: np.ndarray, jac: np.ndarray, constraint: np.ndarray,
                tol: float, reach: float):
        """Newton-Broyden on ``F(z) = 0``, ``constraint . (z - z_pred) = 0``.

        ``constraint`` is the unit tangent (a pseudo-arclength corrector) or ``e_0`` (the
        amplitude fixed at ``z_pred[0]``). Each iteration costs one integration and updates
        ``jac`` by Broyden's rank-one secant formula (collocated: takes the exact Jacobian of
        that integration, :meth:`jacobian`); converged when a step is below ``tol`` (times
        ``max(1, |z|)``), or at the integration's floor: the residual no longer falls (by
        more than 2 over an iteration) and lies within :meth:`floor`, and the step is below
        the branch's ``1e-10`` (the noise of ``F`` at its floor, amplified by an
        ill-conditioned direction, keeps the step above ``tol``; no step can then improve
        the orbit).

        Returns
        -------
        z : ndarray
            The solution, shape (n,).
        jac : ndarray
            The updated Jacobian ``dF/dz``, shape (n - 1, n).
        iterations : int
            Integrations spent.

        Raises
        ------
        _FamilyEnd
            If an integration fails, Newton does not converge, or the iterate wanders farther
            than ``reach`` from the prediction (a jump to another branch).
        """
        z = z_pred.copy()
        f = self.residual(z)
        for iteration in range(1, _NEWTON_STEPS + 1):
            system = np.vstack([jac, constraint])
            step = np.linalg.solve(system, np.concatenate([-f, [-constraint @ (z - z_pred)]]))
            z = z + step
            gap = float(np.linalg.norm(z - z_pred))
            if gap > reach:
                raise _FamilyEnd(f'Newton lands {gap:.3g} from the prediction (allowed '
                                 f'{reach:.3g}): another branch')
            if np.all(np.abs(step) <= tol * self.size(z)):
                return z, jac, iteration
            f_new = self.residual(z)
            if (np.max(np.abs(f_new)) > _STALL * np.max(np.abs(f))
                    and np.all(np.abs(f_new) <= self.floor(z))
                    and np.all(np.abs(step) <= _BRANCH_TOL * self.size(z))):
                return z, jac, iteration + 1
            if self.collocation is not None:
                jac = self.jacobian(z, f_new)       # exact, from the same integration
            elif np.max(np.abs(step) / self.size(z)) > _JACOBIAN_STEP:
                # A secant shorter than the difference step measures the integration's
                # rounding, not the slope: the update would corrupt the Jacobian.
                jac = jac + np.outer(f_new - f - jac @ step, step) / (step @ step)
            f = f_new
        raise _FamilyEnd(f'Newton did not converge near amplitude '
                         f'{z_pred[0] * self.scale[0]:.6g} {self.unit} '
                         f'(last step {np.max(np.abs(step)):.3g})')

    # -------------------------------------------------------------- the orbit record

    def propagator(self, solution, t_end: float) -> np.ndarray:
        """``Phi = d x(t_end) / d x(0)`` along the integrated segment, shape (2 n, 2 n).

        The variational equations ``d Phi / dt = Df(x(t)) Phi`` by the fourth-order Magnus
        method on a uniform grid of ``h omega <= 0.01`` (``omega`` the mode's linear
        frequency, at least 64 steps): on each step ``Phi_k = expm(h/2 (A1 + A2) + sqrt(3)/12
        h^2 [A2, A1])``, ``A1, A2`` the Jacobian ``Df`` at the step's two Gauss points. The
        exponential follows the fast modes exactly, so the grid is set by how fast ``Df``
        changes along the orbit (the mode's own time scale), not by the stiffest mode.
        ``x(t)`` is the segment's dense output; ``Df`` by central differences (step 1e-5 times
        ``max(1, |x_i|)``), all in one vectorized :meth:`MechanicalModel.state_derivative`
        call; the steps' matrices are multiplied by pairs.
        """
        n2 = 2 * self.n
        steps = max(_MIN_MAGNUS_STEPS, math.ceil(t_end * self.omega / _MAGNUS_STEP))
        h = t_end / steps
        gauss = math.sqrt(3.0) / 6.0
        starts = np.arange(steps) * h
        times = np.stack([starts + (0.5 - gauss) * h, starts + (0.5 + gauss) * h], axis=1)
        x = solution.sol(times.ravel())                                    # (2n, 2N)
        dx = _VARIATIONAL_STEP * np.maximum(1.0, np.abs(x))
        eye = np.eye(n2)
        batch = np.concatenate([x[:, :, None] + dx[:, :, None] * eye[:, None, :],
                                x[:, :, None] - dx[:, :, None] * eye[:, None, :]], axis=2)
        f = np.asarray(self.model.state_derivative(batch.reshape(n2, -1)), dtype=float)
        f = f.reshape(n2, x.shape[1], 2 * n2)
        # jac[k, i, j] = d f_i / d x_j at Gauss point k
        jac = np.moveaxis((f[:, :, :n2] - f[:, :, n2:]) / (2.0 * dx.T[None, :, :]), 0, 1)
        product = magnus_step(jac[0::2], jac[1::2], h, self.velocity_scale)   # (N, 2n, 2n)
        while len(product) > 1:
            if len(product) % 2:
                product = np.concatenate([product, eye[None]])
            product = product[1::2] @ product[0::2]
        return product[0]

    def _samples(self, z: np.ndarray, times: np.ndarray, t_end: float):
        """The collocated segment of ``z`` at ``times`` (in [0, t_end]) and its propagator.

        Steps of at most ``h`` that land on every sample time and on ``t_end`` (step ends are
        exact to order ``2 s``, the collocation polynomial inside a step is not), the Magnus
        propagator from central differences (:meth:`Collocation.sensitivity`).

        Returns
        -------
        states : ndarray
            Shape (2 n, N), the state at each of ``times``.
        phi : ndarray
            ``d y(t_end) / d y(0)``, shape (2 n, 2 n).
        """
        col, n2 = self.collocation, 2 * self.n
        y = self.start(z)
        where = f'sampling the orbit of amplitude {z[0] * self.scale[0]:.6g} {self.unit}'
        grid = np.unique(np.concatenate([times, [t_end]]))
        found = {0.0: y}
        jac = col.jacobians(y[:, None], central=True)[0]
        t, phi = 0.0, np.eye(n2)
        for target in grid[grid > 0.0]:
            pieces = max(1, math.ceil((target - t) / self.step - 1e-9))
            h = (target - t) / pieces
            for _ in range(pieces):
                y_new, z_step, _ = self._advance(y, h, jac, np.zeros((n2, col.stages)), where)
                step_phi, jac = col.sensitivity(y, z_step, h, central=True)
                phi = step_phi @ phi
                y = y_new
            t = target
            found[float(target)] = y
        states = np.stack([found[float(time)] for time in times], axis=1)
        return states, phi

    def orbit(self, z: np.ndarray, samples: int) -> NormalMode:
        """Sample the solved orbit of ``z`` over one period, with its Floquet multipliers."""
        n, n2 = self.n, 2 * self.n
        t_end, y_end, solution = self.segment(z, dense=self.collocation is None)
        period = 2.0 * t_end if self.signs is None else 4.0 * t_end
        t = np.linspace(0.0, period, samples)
        # Fold the times onto the integrated segment: the second half is the first run back
        # (time reversal); on the symmetric path, the second quarter is the first mirrored.
        half = 0.5 * period
        back = t > half
        s = np.where(back, period - t, t)
        mirrored = s > t_end
        s = np.clip(np.where(mirrored, 2.0 * t_end - s, s), 0.0, t_end)
        if self.collocation is None:
            x = solution.sol(s)[:n2]
            phi = self.propagator(solution, t_end)
        else:
            x, phi = self._samples(z, s, t_end)
        reversal = np.diag(np.concatenate([np.ones(n), -np.ones(n)]))
        if self.signs is None:
            phi_half = phi
        else:
            mirror = np.diag(np.concatenate([self.signs, -self.signs]))
            phi_half = mirror @ np.linalg.solve(phi, mirror @ phi)
        monodromy = reversal @ np.linalg.solve(phi_half, reversal @ phi_half)
        if self.signs is not None:
            signs = np.concatenate([self.signs, -self.signs])[:, None]
            offset = np.concatenate([self.q_star, np.zeros(n)])[:, None]
            x = np.where(mirrored, offset + signs * (x - offset), x)
        x[n:] = np.where(back, -x[n:], x[n:])
        q_turn = self.start(z)[:n]
        if self.signs is None:
            q_far = y_end[:n]
        else:
            q_far = self.q_star + self.signs * (q_turn - self.q_star)
        multipliers = np.linalg.eigvals(monodromy)
        order = np.argsort(np.abs(multipliers - 1.0))
        trivial, rest = multipliers[order[:2]], multipliers[order[2:]]
        rest = rest[np.lexsort((np.abs(rest), np.angle(rest)))]
        energy = float(self.model.energy(tuple(q_turn), (0.0,) * n))
        return NormalMode(
            amplitude=float(z[0] * self.scale[0]), energy=energy, period=period, q_turn=q_turn,
            q_far=q_far,
            floquet=np.concatenate([trivial, rest]),
            stable=bool(np.all(np.abs(rest) <= 1.0 + _UNIT_CIRCLE_TOL)),
            coordinates=tuple(self.model.coordinates), modal=self.modal, t=t, q=x[:n],
            q_dot=x[n:])


def _null_vector(jac: np.ndarray, previous: np.ndarray) -> np.ndarray:
    """Unit null vector of ``jac`` (shape (n - 1, n)) on the side of ``previous``."""
    rhs = np.zeros(jac.shape[1])
    rhs[-1] = 1.0
    tangent = np.linalg.solve(np.vstack([jac, previous]), rhs)
    return tangent / np.linalg.norm(tangent)


def _branch(shooter: _Shooter, targets: list[float]) -> dict[float, np.ndarray]:
    """Continue one side of the family (the sign of ``targets``) and solve each target.

    In the scaled unknowns ``zeta`` (:meth:`_Shooter.scaled`: lengths in units of the mode's
    scale ``S``, the largest requested amplitude rounded to a power of two). From the linear
    mode at ``A0 = +-0.02 S`` (or the smallest target), secant predictor and Newton-Broyden
    corrector: where the branch runs along the amplitude (``|dA/ds| >= 0.5 run``, ``run``
    the linear mode's ``|dA/ds|``: 1 where the modal coordinate moves alone, about
    ``1/sqrt(n)`` where ``n`` coordinates move alike) and the next target lies within the
    step, the step lands on it (amplitude fixed, solved to 1e-12); elsewhere (near folds) a
    pseudo-arclength step, any target it crosses then solved at fixed amplitude from the
    interpolated branch. Steps grow by 1.5 up to ``0.1 S / run`` when Newton is quick, halve
    when it fails (the Jacobian refreshed by finite differences); below ``2e-4 S / run`` the
    family has ended. So the reach of a family within its 400 steps does not depend on the
    units the model is written in.

    Parameters
    ----------
    shooter : _Shooter
        The shooting problem.
    targets : list of float
        Amplitudes of one sign, sorted by magnitude.

    Returns
    -------
    dict
        Target amplitude -> its solution ``zeta`` (scaled, :meth:`_Shooter.scaled`).

    Raises
    ------
    NormalModeError
        If the branch ends (or the step budget runs out) before a target is crossed.
    """
    # Continued in the scaled unknowns (_Shooter.scaled): amplitudes over the mode's scale.
    physical = {t / shooter.scale[0]: t for t in targets}
    targets = list(physical)
    side = 1.0 if targets[0] > 0.0 else -1.0
    a0 = side * min(_START_AMPLITUDE, abs(targets[0]))
    fixed = np.eye(shooter.n)[0]
    # Steps measured along the amplitude: an arclength step moves A by about ds * run.
    max_step, min_step = _MAX_STEP / shooter.run, _MIN_STEP / shooter.run
    ds = max_step
    z = shooter.linear_guess(a0)
    try:
        jac = shooter.jacobian(z, shooter.residual(z))
        z, jac, _ = shooter.correct(z, jac, fixed, _NEWTON_TOL, max_step)
    except _FamilyEnd as err:
        raise NormalModeError(f'no normal mode of {shooter.name} near the equilibrium (amplitude '
                              f'{a0 * shooter.scale[0]:.3g} {shooter.unit}): {err}') from None
    tangent = _null_vector(jac, shooter.linear_guess(side))
    solved: dict[float, np.ndarray] = {}
    pending = list(targets)
    if pending[0] == a0:
        solved[pending.pop(0)] = z
    reached, fold = abs(a0), None
    for _ in range(_MAX_BRANCH_STEPS):
        if not pending:
            return {physical[t]: z for t, z in solved.items()}
        ahead = pending[0] - z[0]
        natural = (abs(tangent[0]) >= _NATURAL_SLOPE * shooter.run
                   and 0.0 < ahead / (ds * tangent[0]) <= 1.0)
        try:
            if natural:
                z_pred = z + (ahead / tangent[0]) * tangent
                z_pred[0] = pending[0]
                reach = 0.5 * float(np.linalg.norm(z_pred - z)) + _BRANCH_TOL
                z_new, jac, iterations = shooter.correct(z_pred, jac, fixed, _NEWTON_TOL, reach)
                solved[pending.pop(0)] = z_new
            else:
                z_new, jac, iterations = shooter.correct(z + ds * tangent, jac, tangent,
                                                         _BRANCH_TOL, 0.5 * ds)
                _solve_crossed(shooter, z, z_new, jac, pending, solved)
            if side * z_new[0] <= 0.0:
                raise _FamilyEnd('the branch returns through the equilibrium')
        except _FamilyEnd as err:
            ds *= 0.5
            if ds < min_step:
                raise _family_error(shooter, physical[pending[0]], reached, fold,
                                    str(err)) from None
            try:
                # A fresh Jacobian and its tangent: the secant lags where the branch turns.
                jac = shooter.jacobian(z, shooter.residual(z))
                tangent = _null_vector(jac, tangent)
            except _FamilyEnd:
                pass
            continue
        secant = (z_new - z) / np.linalg.norm(z_new - z)
        # Both ends solve F = 0: the secant lies in the Jacobian's null space (Broyden).
        jac = jac - np.outer(jac @ secant, secant)
        if fold is None and side * secant[0] < 0.0:
            fold = z
        reached = max(reached, abs(z_new[0]))
        z, tangent = z_new, secant
        if iterations <= 3:
            ds = min(max_step, 1.5 * ds)
    raise _family_error(shooter, physical[pending[0]], reached, fold,
                        f'{_MAX_BRANCH_STEPS} continuation steps did not reach it')


def _solve_crossed(shooter: _Shooter, z: np.ndarray, z_new: np.ndarray, jac: np.ndarray,
                   pending: list[float], solved: dict[float, np.ndarray]) -> None:
    """Solve the pending targets the branch crosses between ``z`` and ``z_new`` (in place)."""
    fixed = np.eye(shooter.n)[0]
    reach = float(np.linalg.norm(z_new - z)) + _BRANCH_TOL
    for target in [a for a in pending if (z[0] - a) * (z_new[0] - a) <= 0.0]:
        guess = z + (target - z[0]) / (z_new[0] - z[0]) * (z_new - z)
        guess[0] = target
        solved[target], _, _ = shooter.correct(guess, jac, fixed, _NEWTON_TOL, reach)
        pending.remove(target)


def _family_error(shooter: _Shooter, target: float, reached: float, fold, why: str
                  ) -> NormalModeError:
    """The error of a branch that ends: ``reached`` and ``fold`` scaled, ``target`` not."""
    unit = shooter.unit
    reached *= shooter.scale[0]
    where = ''
    if fold is not None:
        fold = shooter.unscaled(fold)
        turn = ', '.join(f'{shooter.model.coordinates[k]} = {v:.6g}'
                         for k, v in zip(shooter.others, fold[1:], strict=True))
        where = (f' (its amplitude first folds back at {fold[0]:.6g} {unit}, {turn}, and the '
                 f'branch goes on)')
    return NormalModeError(
        f'{shooter.name}: no normal mode of amplitude {target!r} {unit}: the family ends after '
        f'{math.copysign(reached, target):.6g} {unit}{where}; {why}')


def _check_amplitude(value) -> float:
    if isinstance(value, bool) or not isinstance(value, (float, int, np.floating, np.integer)):
        raise ParameterError(f'normal-mode amplitude must be a number, got {value!r}')
    value = float(value)
    if not (math.isfinite(value) and value != 0.0):
        raise ParameterError(f'normal-mode amplitude must be finite and nonzero, got {value!r}')
    return value


def nnm_family(model: MechanicalModel, amplitudes, samples: int = 257,
               mode: int | str | None = None, use_symmetry: bool = True,
               modal_coordinate: str | None = None) -> list[NormalMode]:
    """Exact normal modes (brake orbits) of ``model`` of the given signed amplitudes.

    Each orbit starts at rest at ``q_m = q*_m + A`` (``A`` the amplitude, ``q*`` the
    equilibrium) and is integrated (:meth:`MechanicalModel.state_derivative`, ``solve_ivp``
    DOP853, rtol 1e-12, atol 1e-13; collocated where the mode lies 30 times below the
    stiffest one: module docstring) to the far turning point; Newton on the other turning
    coordinates makes every velocity vanish there (to 1e-12 in the turning point, or to the
    integration's rounding floor where that noise keeps the steps above it). The family
    is continued by pseudo-arclength from the linear mode, separately for positive and
    negative amplitudes, through folds in the amplitude; each amplitude is solved where the
    branch first crosses it (module docstring).

    Parameters
    ----------
    model : MechanicalModel
        The model (e.g. :class:`~softleg_control.models.leg.LegModel`).
    amplitudes : sequence of float
        Signed amplitudes ``A`` [units of the modal coordinate, rad for the leg], nonzero.
    samples : int
        Samples per orbit over one period (endpoints included), >= 5.
    mode : int or str, optional
        The mode: its 1-based index in ascending linear frequency, or a name the model declares
        (:attr:`MechanicalModel.modes`); default the model's first declared name, else 1
        (:meth:`MechanicalModel.mode`).
    use_symmetry : bool
        Use the quarter orbit where :attr:`MechanicalModel.symmetry` flips the modal
        coordinate (same orbits, half the integration); False forces the general path.
    modal_coordinate : str, optional
        Name of the coordinate the amplitudes are measured on; default the mode's own (the
        largest share of its linear shape, :class:`~softleg_control.models.base.LinearModes`).

    Returns
    -------
    list of NormalMode
        In the order of ``amplitudes``.

    Raises
    ------
    ParameterError
        If an amplitude is not finite and nonzero, ``samples`` < 5, or the mode or the modal
        coordinate is unknown.
    NormalModeError
        If the family ends (a knee straightens, the orbit falls, Newton fails) or folds back
        below a requested amplitude; the message names the amplitude and the largest one the
        family reached.
    """
    amplitudes = [_check_amplitude(a) for a in np.ravel(np.asarray(amplitudes, dtype=object))]
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 5:
        raise ParameterError(f'samples must be an integer >= 5, got {samples!r}')
    if not amplitudes:
        return []
    shooter = _Shooter(model, model.mode(mode, modal_coordinate), use_symmetry,
                       max(map(abs, amplitudes)))
    solved: dict[float, np.ndarray] = {}
    for side in (1.0, -1.0):
        targets = sorted({a for a in amplitudes if side * a > 0.0}, key=abs)
        if targets:
            solved.update(_branch(shooter, targets))
    try:
        orbits = {a: shooter.orbit(z, int(samples)) for a, z in solved.items()}
    except _FamilyEnd as err:
        raise NormalModeError(f'a solved normal mode of {shooter.name} failed to integrate: {err}'
                              ) from None
    return [orbits[a] for a in amplitudes]


def embedding_error(embedding, orbits) -> list[OrbitDeviation]:
    """Largest deviation of ``embedding`` from each exact orbit along its samples.

    Parameters
    ----------
    embedding : Embedding
        The polynomial embedding (:func:`~softleg_control.manifold.embedding.fit_embedding`);
        ``embedding.reference(xm, xm_dot)`` gives ``(X, Xdot)`` in ``q`` order, shape (n, N).
    orbits : iterable of NormalMode
        Exact orbits (:func:`nnm_family`) of the same model and mode.

    Returns
    -------
    list of OrbitDeviation
        One per orbit, in order: ``max |X_k - q_k|`` [units of q] and ``max |Xdot_k -
        q_dot_k|`` [units of q/s] over the non-modal coordinates ``k``.
    """
    deviations = []
    for orbit in orbits:
        m = orbit.modal
        x, x_dot = embedding.reference(orbit.q[m], orbit.q_dot[m])
        others = [k for k in range(len(orbit.coordinates)) if k != m]
        deviations.append(OrbitDeviation(
            amplitude=orbit.amplitude, energy=orbit.energy,
            x_error=float(np.max(np.abs(np.asarray(x)[others] - orbit.q[others]))),
            x_dot_error=float(np.max(np.abs(np.asarray(x_dot)[others] - orbit.q_dot[others])))))
    return deviations
