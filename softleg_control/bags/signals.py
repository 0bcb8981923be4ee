"""Signal processing of recorded runs: pure functions of arrays, no bag and no ROS.

Tests drive them with synthetic signals; the robots' metrics
(:mod:`~softleg_control.bags.leg_metrics`, :mod:`~softleg_control.bags.quadruped_metrics`) and
the studies apply them to runs. Definitions (``t`` [s], steady state = the last third of the
run, :data:`STEADY_FRACTION`):

- swing amplitude: median over the steady state of the half-cycle peaks ``max |theta|``
  between consecutive zero crossings of ``theta`` [rad];
- period: median time between crossings of ``theta`` through zero in the same direction [s];
- transient time: when the peak envelope (linear between peaks) first reaches 90 % of the
  steady amplitude (110 % if the run starts above it) [s];
- turning points of a coordinate about its equilibrium (:func:`turning_points`) and the period
  of its upward crossings (:func:`upward_period`);
- along a model: each linear mode's share of the oscillation energy
  (:func:`mode_contamination`) and the distance of the samples from an Eigenmanifold
  (:func:`manifold_deviation`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from softleg_control.models.base import MechanicalModel

__all__ = [
    'STEADY_FRACTION',
    'SwingMetrics',
    'zero_crossings',
    'half_cycle_peaks',
    'steady_mask',
    'steady_stats',
    'swing_metrics',
    'tracking_error',
    'injected_energy',
    'turning_points',
    'upward_period',
    'steady_oscillation',
    'mode_contamination',
    'manifold_deviation',
]


STEADY_FRACTION = 1.0 / 3.0
"""Steady state: the last third of the run."""


def zero_crossings(t: np.ndarray, x: np.ndarray,
                   hysteresis: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Times at which ``x`` crosses zero, and the direction of each crossing.

    A crossing counts only once ``x`` has gone beyond ``hysteresis`` on the other side since the
    previous one (a Schmitt trigger: noise around zero makes no extra crossings). Its time is the
    linear interpolation of the last sign change of ``x`` before that.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Times [s], increasing.
    x : ndarray, shape (n,)
        Signal.
    hysteresis : float
        Half-width of the dead band around zero, >= 0 (units of ``x``).

    Returns
    -------
    times : ndarray
        Crossing times [s].
    directions : ndarray of int
        +1 for an upward crossing, -1 for a downward one.
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    level = np.where(x > hysteresis, 1, np.where(x < -hysteresis, -1, 0))
    beyond = np.flatnonzero(level)
    flips = beyond[1:][level[beyond[1:]] != level[beyond[:-1]]]
    if flips.size == 0:
        return np.empty(0), np.empty(0, dtype=int)
    positive = x >= 0.0
    changes = np.flatnonzero(positive[1:] != positive[:-1])  # sign change between k and k+1
    k = changes[np.searchsorted(changes, flips, side='left') - 1]
    x0, x1 = x[k], x[k + 1]
    times = t[k] + (t[k + 1] - t[k]) * x0 / (x0 - x1)
    return times, level[flips]


def half_cycle_peaks(t: np.ndarray, x: np.ndarray,
                     hysteresis: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Time and value of ``max |x|`` in each half cycle between consecutive zero crossings.

    Parameters are those of :func:`zero_crossings`; the partial half cycles before the first and
    after the last crossing are left out.

    Returns
    -------
    times : ndarray
        Times [s] of the peaks.
    peaks : ndarray
        Peak values of ``|x|``.
    """
    t = np.asarray(t, dtype=float)
    magnitude = np.abs(np.asarray(x, dtype=float))
    crossings, _ = zero_crossings(t, x, hysteresis)
    bounds = np.searchsorted(t, crossings)
    times, peaks = [], []
    for start, stop in zip(bounds[:-1], bounds[1:], strict=True):
        if stop > start:
            k = start + int(np.argmax(magnitude[start:stop]))
            times.append(t[k])
            peaks.append(magnitude[k])
    return np.array(times), np.array(peaks)


def steady_mask(t: np.ndarray, fraction: float = STEADY_FRACTION) -> np.ndarray:
    """Boolean mask of the samples in the last ``fraction`` of the time span of ``t``."""
    t = np.asarray(t, dtype=float)
    if t.size == 0:
        return np.zeros(0, dtype=bool)
    return t >= t[-1] - fraction * (t[-1] - t[0])


def steady_stats(t: np.ndarray, values: np.ndarray) -> tuple[float, float, float]:
    """Mean, min and max of the finite ``values`` over the steady state (NaN if none)."""
    values = np.asarray(values, dtype=float)[steady_mask(t)]
    values = values[np.isfinite(values)]
    if not values.size:
        return (math.nan,) * 3
    return float(np.mean(values)), float(np.min(values)), float(np.max(values))


@dataclass(frozen=True)
class SwingMetrics:
    """Swing of one run (see the module docstring for the definitions).

    Attributes
    ----------
    amplitude : float
        Steady-state swing amplitude [rad]; the largest ``|theta|`` of the steady state when it
        holds no full half cycle.
    period : float
        Steady-state oscillation period [s] (NaN with fewer than two same-direction crossings).
    transient_time : float
        Time [s] from the start at which the peak envelope reaches 90 % of ``amplitude``
        (110 % when the first half-cycle peak is above ``amplitude``); NaN if it never does.
    half_cycles : int
        Half cycles in the steady state.
    """

    amplitude: float
    period: float
    transient_time: float
    half_cycles: int


def swing_metrics(t: np.ndarray, theta: np.ndarray,
                  fraction: float = STEADY_FRACTION) -> SwingMetrics:
    """Amplitude, period and transient time of the swing ``theta(t)``.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Times [s], increasing.
    theta : ndarray, shape (n,)
        Swing angle [rad].
    fraction : float
        Steady state: the last ``fraction`` of the run.

    Notes
    -----
    Crossings use a dead band of 5 % of the largest ``|theta|``, so that sensor noise near the
    upright makes no extra half cycles.
    """
    t = np.asarray(t, dtype=float)
    theta = np.asarray(theta, dtype=float)
    hysteresis = 0.05 * float(np.max(np.abs(theta))) if theta.size else 0.0
    steady = steady_mask(t, fraction)
    t_steady = t[steady][0] if steady.any() else math.inf
    peak_t, peaks = half_cycle_peaks(t, theta, hysteresis)
    in_steady = peak_t >= t_steady
    if in_steady.any():
        amplitude = float(np.median(peaks[in_steady]))
    else:
        amplitude = float(np.max(np.abs(theta[steady]))) if steady.any() else math.nan
    crossings, directions = zero_crossings(t, theta, hysteresis)
    cycles = [np.diff(crossings[(directions == d) & (crossings >= t_steady)]) for d in (1, -1)]
    cycles = np.concatenate(cycles)
    period = float(np.median(cycles)) if cycles.size else math.nan
    if peaks.size and peaks[0] < amplitude:  # growing: the envelope starts at |theta(0)|
        peak_t = np.concatenate([[t[0]], peak_t])
        peaks = np.concatenate([[abs(theta[0])], peaks])
    transient = _envelope_reaches(peak_t, peaks, amplitude) - t[0]
    return SwingMetrics(amplitude, period, float(transient), int(np.count_nonzero(in_steady)))


def _envelope_reaches(times: np.ndarray, envelope: np.ndarray, final: float) -> float:
    """First time the piecewise-linear ``envelope`` reaches 90 % (or 110 %) of ``final``."""
    if envelope.size == 0 or not math.isfinite(final) or final <= 0.0:
        return math.nan
    rising = envelope[0] < final
    target = (0.9 if rising else 1.1) * final
    reached = envelope >= target if rising else envelope <= target
    k = int(np.argmax(reached))
    if not reached[k]:
        return math.nan
    if k == 0:
        return float(times[0])
    e0, e1 = envelope[k - 1], envelope[k]
    return float(times[k - 1] + (times[k] - times[k - 1]) * (target - e0) / (e1 - e0))


def tracking_error(r: np.ndarray, X: np.ndarray) -> tuple[float, float]:
    """RMS and largest magnitude of ``r - X`` [m] over the samples where both are finite."""
    error = np.asarray(r, dtype=float) - np.asarray(X, dtype=float)
    error = error[np.isfinite(error)]
    if error.size == 0:
        return math.nan, math.nan
    return float(np.sqrt(np.mean(error ** 2))), float(np.max(np.abs(error)))


def injected_energy(t: np.ndarray, theta_dot: np.ndarray, tau_theta: np.ndarray) -> float:
    """Work of the energy action, ``sum_k theta_dot_k tau_theta_k (t_{k+1} - t_k)`` [J].

    The torque of step ``k`` is held until ``t_{k+1}`` (zero-order hold, as the simulator applies
    commands); steps without a torque (NaN: safe command) contribute nothing.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Controller step times [s].
    theta_dot : ndarray, shape (n,)
        Swing rate [rad/s].
    tau_theta : ndarray, shape (n,)
        Swing torque [N m].
    """
    power = np.asarray(theta_dot, dtype=float) * np.asarray(tau_theta, dtype=float)
    power = np.where(np.isfinite(power), power, 0.0)
    return float(np.sum(power[:-1] * np.diff(np.asarray(t, dtype=float))))


def turning_points(t: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Times [s] and values of the positive turning points of ``u(t)`` (a signal about zero).

    The half-cycle peaks (:func:`half_cycle_peaks`, dead band 5 % of the largest ``|u|``) of
    the half cycles where ``u > 0``: for a body coordinate minus its equilibrium value, the
    amplitude the controller's target names (units of ``u``).
    """
    t = np.asarray(t, dtype=float)
    u = np.asarray(u, dtype=float)
    if not u.size:
        return np.empty(0), np.empty(0)
    times, peaks = half_cycle_peaks(t, u, 0.05 * float(np.max(np.abs(u))))
    positive = np.interp(times, t, u) > 0.0
    return times[positive], peaks[positive]


def upward_period(t: np.ndarray, u: np.ndarray, hysteresis: float) -> float:
    """Median time [s] between upward zero crossings of ``u(t)`` (NaN with fewer than two).

    ``hysteresis`` is the dead band of :func:`zero_crossings` (units of ``u``).
    """
    crossings, directions = zero_crossings(t, u, hysteresis)
    cycles = np.diff(crossings[directions == 1])
    return float(np.median(cycles)) if cycles.size else math.nan


def steady_oscillation(t: np.ndarray, u: np.ndarray) -> tuple[float, float]:
    """Amplitude and period [units of ``u``, s] of ``u(t)``, a signal about zero, at the end.

    The median of the positive turning points (:func:`turning_points`) in the steady state
    (:func:`steady_mask`), and the :func:`upward_period` there with a dead band of 5 % of its
    largest ``|u|``; NaN where the run shows none.
    """
    steady = steady_mask(t)
    times, peaks = turning_points(t, u)
    steady_peaks = peaks[times >= t[steady][0]]
    amplitude = float(np.median(steady_peaks)) if steady_peaks.size else math.nan
    period = upward_period(t[steady], u[steady], 0.05 * float(np.max(np.abs(u[steady]))))
    return amplitude, period


def mode_contamination(model: MechanicalModel, q: np.ndarray,
                       q_dot: np.ndarray) -> dict[str, float]:
    """Each linear mode's share of the oscillation energy along ``(q, q_dot)`` (sums to 1).

    With the model's ``M``-orthonormal linear mode shapes ``Phi`` at the equilibrium ``q*``
    (:meth:`~softleg_control.models.base.MechanicalModel.linear_modes`), the modal coordinates
    are ``eta = Phi^T M(q*) (q - q*)``, ``eta_dot = Phi^T M(q*) q_dot``, and mode ``j`` holds
    ``E_j = (eta_dot_j^2 + omega_j^2 eta_j^2) / 2`` [J]; its share is ``sum_t E_j / sum_t
    sum_i E_i`` over the samples. A pure linear mode gives 1 to its own and 0 to the others:
    the other modes' shares are the run's contamination (NaN without samples or motion).

    Parameters
    ----------
    q, q_dot : ndarray, shape (n, k)
        Coordinates and rates (units of the model's coordinates, per second).
    """
    modes = model.linear_modes()
    q0 = model.equilibrium()
    projection = modes.shapes.T @ np.asarray(model.mass_matrix(tuple(q0)), dtype=float)
    eta = projection @ (np.asarray(q, dtype=float) - q0[:, None])
    eta_dot = projection @ np.asarray(q_dot, dtype=float)
    energy = 0.5 * np.sum(eta_dot ** 2 + (modes.frequencies[:, None] * eta) ** 2, axis=1)
    total = float(np.sum(energy))
    return {name or f'mode {j}': (float(energy[j] / total) if total > 0.0 else math.nan)
            for j, name in enumerate(modes.names)}


def manifold_deviation(model: MechanicalModel, embedding, q: np.ndarray, q_dot: np.ndarray,
                       modal: int) -> dict[str, float]:
    """Largest ``|q_k - X_k(q_m, q_m_dot)|`` of each non-modal coordinate ``k`` (its unit).

    The distance of the samples ``(q, q_dot)`` (shape ``(n, s)``) from the Eigenmanifold of the
    ``embedding`` with modal coordinate ``modal``, by coordinate name; NaN without samples.
    """
    names = model.coordinates
    q = np.asarray(q, dtype=float)
    if not q.shape[1]:
        return {name: math.nan for k, name in enumerate(names) if k != modal}
    X, _ = embedding.reference(q[modal], np.asarray(q_dot, dtype=float)[modal])
    return {name: float(np.max(np.abs(q[k] - X[k]))) for k, name in enumerate(names)
            if k != modal}
