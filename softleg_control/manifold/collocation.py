"""Gauss-Legendre collocation for stiff conservative systems, with Magnus sensitivities (no ROS).

A chain of many soft joints (the n-link tentacle) has its first mode far below its stiffest one
(3.49 against 3635 rad/s at n = 20): an explicit integrator's step is bound by the stiffest
mode's stability (DOP853 near ``h omega_max = 1.9``), thousands of steps per period of the mode
it follows. The ``s``-stage Gauss method (order ``2 s``, A-stable and symmetric: its stability
function has ``|R(i y)| = 1``, so an oscillation is neither damped nor grown at any step) takes
steps set by the slow motion alone. On a normal mode the stiff modes are slaved (they follow
the slow motion, with no free oscillation of their own); a free stiff oscillation is kept at
its amplitude with a wrong phase, so a brake orbit's conditions (every rate zero at the turning
point) still single out the orbit with no free stiff oscillation.

The stage equations ``Z = h (A x I) f(y + Z)`` are solved by simplified Newton with a Jacobian
of ``f`` near the step; the step's end ``y + h (b x I) f(y + Z)`` is exact to order ``2 s``,
(from the increments: ``y + b^T A^-1 Z``, no further evaluation), the collocation polynomial
inside the step to order ``s + 1`` only (:meth:`Collocation.dense`:
events are found on it and then stepped to exactly).

Sensitivities ``Phi = dy(t)/dy(0)`` come two ways. The derivative of the discrete steps
(:meth:`Collocation.tangent`, the stage Jacobians by forward differences) is the exact Jacobian
of anything computed from the steps' ends: the method keeps a stiff mode's amplitude but not its
phase, so the flow's own derivative would differ in every stiff direction. The flow's own
derivative, for Floquet multipliers, by the fourth-order Magnus method on the same steps
(:meth:`Collocation.sensitivity`, :func:`magnus_step`): ``Df`` at the step's two Gauss points,
the exponential of the generator (:func:`expm`) following the stiff modes' phase exactly.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ['Collocation', 'StepError', 'expm', 'gauss_tableau', 'magnus_step']

_TAYLOR_ORDER = 16           # terms of the exponential's series after scaling to norm 1/2
_FORWARD_STEP = 1e-7         # forward-difference step of Df, times max(1, |y_i|)
_CENTRAL_STEP = 1e-5         # central-difference step of Df, times max(1, |y_i|)
_STAGE_ITERATIONS = 20       # simplified Newton iterations of the stage equations
_STAGE_RTOL = 1e-14          # stage update below rtol |y| + atol: converged
_STAGE_ATOL = 1e-16


class StepError(Exception):
    """The stage equations of one step did not converge (the message says why)."""


def gauss_tableau(stages: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Butcher tableau ``(A, b, c)`` of the ``stages``-stage Gauss-Legendre method.

    ``c`` the roots of the Legendre polynomial on [0, 1], ``A[i, j]`` the integral of the
    ``j``-th Lagrange polynomial on ``c`` from 0 to ``c_i``, ``b[j]`` from 0 to 1. Shapes (s, s),
    (s,), (s,).
    """
    nodes = np.polynomial.legendre.leggauss(stages)[0]
    c = np.sort(0.5 * (nodes + 1.0))
    a = np.empty((stages, stages))
    b = np.empty(stages)
    for j in range(stages):
        others = np.delete(c, j)
        basis = np.polynomial.Polynomial.fromroots(others) / np.prod(c[j] - others)
        integral = basis.integ()
        a[:, j] = integral(c) - integral(0.0)
        b[j] = integral(1.0) - integral(0.0)
    return a, b, c


def expm(a: np.ndarray) -> np.ndarray:
    """``exp(a)`` of a stack of square matrices, shape (N, k, k): scaling and squaring.

    One scaling ``2^-s`` for the stack brings every matrix to a 1-norm of at most 1/2; the
    Taylor series to order 16 (truncation below 1e-21 there), then ``s`` squarings.
    """
    norm = float(np.max(np.sum(np.abs(a), axis=-2)))
    squarings = max(0, math.ceil(math.log2(norm)) + 1) if norm > 0.0 else 0
    b = a / 2.0 ** squarings
    eye = np.eye(a.shape[-1])
    out = eye + b / _TAYLOR_ORDER
    for k in range(_TAYLOR_ORDER - 1, 0, -1):
        out = eye + (b @ out) / k
    for _ in range(squarings):
        out = out @ out
    return out


def magnus_step(a1: np.ndarray, a2: np.ndarray, h: float | np.ndarray,
                scale: np.ndarray) -> np.ndarray:
    """Fourth-order Magnus propagators of ``dPhi/dt = A(t) Phi`` over steps ``h``, (N, k, k).

    ``exp(h/2 (A1 + A2) + sqrt(3)/12 h^2 [A2, A1])`` with ``A1, A2`` (shape (N, k, k)) the
    generator at each step's Gauss points ``(1/2 -+ sqrt(3)/6) h``. ``scale`` (k,) rescales the
    state (``x_i / scale_i``) for the exponential: velocities over the stiffest frequency make
    every entry of a mechanical system's generator of the order of ``omega_max``, not
    ``omega_max^2`` against 1.
    """
    ratio = scale[None, :] / scale[:, None]           # A'[i, j] = A[i, j] scale_j / scale_i
    b1, b2 = a1 * ratio, a2 * ratio
    h = np.reshape(h, (-1, 1, 1))
    generator = 0.5 * h * (b1 + b2) + (math.sqrt(3.0) / 12.0) * h * h * (b2 @ b1 - b1 @ b2)
    return expm(generator) * (scale[:, None] / scale[None, :])


class Collocation:
    """The Gauss-Legendre method of ``stages`` stages on ``y' = f(y)``.

    Parameters
    ----------
    fun : callable
        ``f`` of states as columns, shape (k, S) -> (k, S) (one batched call per use).
    scale : ndarray
        The state's scale for the Magnus exponent (:func:`magnus_step`), shape (k,).
    stages : int
        Stages ``s`` (order ``2 s``).
    """

    def __init__(self, fun, scale: np.ndarray, stages: int) -> None:
        self.fun = fun
        self.scale = np.asarray(scale, dtype=float)
        self.size = self.scale.size
        self.a, self.b, self.c = gauss_tableau(stages)
        self.stages = stages
        # The collocation polynomial u(theta h) = y + sum_i Z_i l_i(theta), l_i the Lagrange
        # polynomials on (0, c_1 .. c_s) that vanish at 0: coefficients of theta^1 .. theta^s.
        nodes = np.concatenate([[0.0], self.c])
        basis = np.vander(nodes, stages + 1, increasing=True)          # (s+1, s+1)
        self._lagrange = np.linalg.inv(basis)[1:, 1:].T                 # stages x powers 1..s
        self._end = np.linalg.solve(self.a.T, self.b)                   # b^T A^-1

    def _f(self, states: np.ndarray) -> np.ndarray:
        return np.asarray(self.fun(states), dtype=float)

    def jacobians(self, points: np.ndarray, central: bool = False) -> np.ndarray:
        """``Df`` at the states ``points`` (columns, shape (k, P)) by differences, (P, k, k).

        One batched call: forward differences (``P (k + 1)`` states, step 1e-7 times
        ``max(1, |y_i|)``: about 1e-7 relative, enough for Newton) or central ones (``2 P k``
        states, step 1e-5: about 1e-10, for Floquet multipliers).
        """
        k, count = points.shape
        step = _CENTRAL_STEP if central else _FORWARD_STEP
        steps = step * np.maximum(1.0, np.abs(points))                 # (k, P)
        eye = np.eye(k)
        plus = points[:, :, None] + steps[:, :, None] * eye[:, None, :]  # (k, P, k)
        minus = (points[:, :, None] - steps[:, :, None] * eye[:, None, :] if central
                 else points[:, :, None])
        batch = np.concatenate([plus, minus], axis=2)
        f = self._f(batch.reshape(k, -1)).reshape(k, count, -1)
        jac = (f[:, :, :k] - f[:, :, k:]) / ((2.0 if central else 1.0) * steps.T[None, :, :])
        return np.moveaxis(jac, 0, 1)                                    # [p, i, j]

    def dense(self, y: np.ndarray, z: np.ndarray, theta) -> np.ndarray:
        """The collocation polynomial at ``t + theta h`` (``theta`` shape (N,)), shape (k, N).

        ``z`` the step's stage increments ``Y_i - y``, shape (k, s). Exact to order ``s + 1``
        inside the step; ``theta > 1`` extrapolates (the next step's guess).
        """
        theta = np.atleast_1d(np.asarray(theta, dtype=float))
        powers = theta[None, :] ** np.arange(1, self.stages + 1)[:, None]   # (s, N)
        return y[:, None] + z @ (self._lagrange @ powers)

    def crossing(self, y: np.ndarray, z: np.ndarray, normal: np.ndarray, offset: float
                 ) -> float:
        """First ``theta`` in (0, 1] where ``normal . u(theta) = offset`` on the step's polynomial.

        ``u`` the collocation polynomial of the step from ``y`` with increments ``z``
        (:meth:`dense`); 1 where it has no root there (rounding at the step's end).
        """
        coefficients = np.concatenate([[normal @ y - offset], (normal @ z) @ self._lagrange])
        roots = np.polynomial.polynomial.polyroots(coefficients)
        real = roots.real[(np.abs(roots.imag) <= 1e-9) & (roots.real > 0.0)
                          & (roots.real <= 1.0 + 1e-9)]
        return float(np.min(real)) if real.size else 1.0

    def step(self, y: np.ndarray, h: float, jac: np.ndarray, guess: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray, int]:
        """One step of length ``h`` from ``y`` (k,): ``(y_end, z, iterations)``.

        ``jac`` the Jacobian of the simplified Newton iteration (k, k), ``guess`` the stage
        increments to start from (k, s); ``z`` the converged increments (k, s).

        Raises
        ------
        StepError
            If the iteration does not converge in 20 iterations (the update stops shrinking
            above the tolerance, or grows).
        """
        # imported here: the controller imports this module and answers before scipy loads
        import scipy.linalg

        k, s = self.size, self.stages
        matrix = np.eye(k * s) - h * np.kron(self.a, jac)
        lu = scipy.linalg.lu_factor(matrix, check_finite=False)
        z = guess.copy()
        tol = _STAGE_RTOL * np.abs(y) + _STAGE_ATOL
        previous = math.inf
        for iteration in range(1, _STAGE_ITERATIONS + 1):
            f = self._f(y[:, None] + z)                                  # (k, s)
            if not np.all(np.isfinite(f)):
                raise StepError('the state derivative is not finite in the step')
            residual = z - h * f @ self.a.T                              # (k, s)
            update = scipy.linalg.lu_solve(lu, -residual.T.ravel(), check_finite=False)
            update = update.reshape(s, k).T
            z = z + update
            size = float(np.max(np.abs(update) / tol[:, None]))
            if size <= 1.0 or (size <= 1e3 and size > 0.5 * previous):
                # Converged, or at the rounding floor of f (the update no longer shrinks).
                # h F = Z A^-T: the end without another evaluation of f.
                return y + z @ self._end, z, iteration
            if size > 2.0 * previous and iteration > 2:
                break
            previous = size
        raise StepError(f'the stage equations did not converge in {iteration} iterations '
                        f'(last update {size:.3g} of the tolerance) at step {h:.3g} s')

    def tangent(self, y: np.ndarray, z: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
        """``(d y_end / d y, Df)`` of the step from ``y`` with increments ``z``: (k, k), (k, k).

        The derivative of the discrete step itself (the implicit function theorem on the stage
        equations: ``(I - h (A x I) J) dZ = h (A x I) J (1 x I)``, ``J`` the stage Jacobians by
        forward differences, ``d y_end = I + (b^T A^-1 x I) dZ``): Newton on a residual
        computed by this method converges quadratically, where the flow's own derivative
        (:meth:`sensitivity`) differs in the stiff modes' phase. ``Df`` the last stage's (the
        next step's Newton matrix).
        """
        k, s = self.size, self.stages
        jac = self.jacobians(y[:, None] + z)                              # (s, k, k)
        blocks = np.einsum('ij,jrc->irjc', h * self.a, jac)               # (s, k, s, k)
        moved = np.linalg.solve(np.eye(s * k) - blocks.reshape(s * k, s * k),
                                blocks.sum(axis=2).reshape(s * k, k)).reshape(s, k, k)
        return np.eye(k) + np.einsum('i,irc->rc', self._end, moved), jac[-1]

    def sensitivity(self, y: np.ndarray, z: np.ndarray, h: float, central: bool = False
                    ) -> tuple[np.ndarray, np.ndarray]:
        """``(Phi_step, Df)`` of the step from ``y`` with increments ``z``: shapes (k, k), (k, k).

        ``Phi_step`` by one Magnus step (:func:`magnus_step`) with ``Df`` at the Gauss points
        on the collocation polynomial (:meth:`jacobians`, ``central`` differences or forward);
        ``Df`` the later one's (the next step's Newton matrix).
        """
        gauss = math.sqrt(3.0) / 6.0
        points = self.dense(y, z, [0.5 - gauss, 0.5 + gauss])
        a1, a2 = self.jacobians(points, central)
        return magnus_step(a1[None], a2[None], h, self.scale)[0], a2
