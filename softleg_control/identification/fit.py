"""Least-squares identification of a robot's dynamics from recorded joint positions and commands.

Data. The joint angles ``x(t)`` [rad] are low-pass filtered forward and backward (zero phase:
a Butterworth filter run by :func:`scipy.signal.filtfilt`), then differentiated twice by
central differences for ``x_dot`` and ``x_ddot``; the samples within :data:`EDGE` of either end
(the filter's transients) are dropped. The motors follow the commands ``c(t)`` through a first
order lag of time constant ``tau`` (the simulator's and the usual position-controlled motor),
``d_{k+1} = c_k + (d_k - c_k) exp(-dt / tau)`` for the command ``c_k`` held over
``[t_k, t_{k+1})``. Sample ``k``'s equation takes the mean motor position over
``[t_k - dt/2, t_k + dt/2]``, the window its central differences see (:func:`motor_means`: a
fast motor's position jumps at ``t_k``, and ``d(t_k)`` alone would delay it by half a sample,
a bias of the order ``k d_dot dt / 2``); the motor positions get the same zero-phase filter as
the joint angles, so both sides of the regression see the same filter.

Regression. A robot's equations of motion ``M(x) x_ddot - Q(x, x_dot, d) = 0`` are linear in
its physical parameters: ``A(x, x_dot, x_ddot, d) p = 0``, one row per joint and sample
(:class:`Regressor`). Positions and commands alone fix the parameters up to one common scale
(every mass, stiffness and friction times the same factor moves the robot the same way), so
one parameter is taken as known (the regressor's ``scale``: the leg's body mass, weighed; a
description's first link's mass, the prior's), and the rest solve ``A' p' = -a_scale m``.
The actuator lag enters nonlinearly: ``tau`` minimizes the residual of the linear fit
(:func:`scipy.optimize.minimize_scalar`, separable least squares).

Equation filter. The equations hold at every sample, so a linear filter run along each joint's
rows of ``A`` and ``y`` leaves ``A p = y`` exact (the "parallel filtering" of identification by
inverse dynamics, Gautier 1997), whatever the regressor's nonlinearity in ``x``. The rows are
filtered so (zero phase, 4th order) with a cut-off at the excitation's band edge, the frequency
below which :data:`BAND_POWER` of the commands' power lies (:func:`excited_band`: chosen from
the data, at most the derivatives' cut-off). The derivatives' filter keeps the robot's own
motion above the band (its higher modes ring there), the equation filter takes the
differentiated sensor noise outside the band out of the regression: there the rows carry noise
and no information, and the noise power in the accelerations grows as the fifth power of the
cut-off (the band of a multisine of up to 3 Hz is a third of the derivatives' 10 Hz). The
filter's gain at the edge (0.5) costs nothing: the filtered equations are exact at any gain.

Quality. Standard errors from the residual variance and ``(A^T A)^-1``, the variance inflated by
the equation filter's correlation of neighbouring samples (``2 f_b`` independent samples per
second, ``f_b`` its cut-off); the condition number of the column-scaled regressor. Noise in the
regressor (the accelerations) biases least squares towards zero, at least by the noise's share
of the regressor's power (more for the encoder's steps on a small motion), which the standard
errors do not show: the sensor noise is estimated as what the filter removes from the
positions, its share of the band-filtered acceleration power by filtering white noise of that
level alike.

That share bounds the bias of the accelerations as a whole, not of a parameter their
regressor separates poorly (a light link's mass scale among soft springs, which the noise
differentiated above the band biases most: the equation filter removes it, ``BENCHMARKS.md``).
The bias of errors in the variables grows with the noise's variance, so the fit is repeated
once on the positions with the estimated noise added again (seeded: the same answer each
time; the simulation-extrapolation test of Cook and Stefanski, 1994): what a parameter moves
is about its bias.

The fit is refused (:class:`~softleg_control.errors.IdentificationError`) when the run is
shorter than :data:`MIN_DURATION`, that share exceeds :data:`MAX_NOISE_SHARE`, the
regressor's condition number exceeds :data:`MAX_CONDITION`, a stiffness (a mass scale) or the
effective inertia has a relative standard error above :data:`MAX_RELATIVE_ERROR` or moves by
more than :data:`MAX_NOISE_BIAS` with the noise doubled, or a parameter that must be positive
is significantly negative (one within :data:`ZERO_SIGMAS` standard errors of zero is held at
zero and the fit repeated).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from scipy.optimize import minimize_scalar
from scipy.signal import butter, filtfilt, lfilter, sosfiltfilt

from softleg_control.errors import IdentificationError
from softleg_control.models.base import MechanicalModel
from softleg_control.models.leg import LINK_CENTRE, LegModel, LegParameters

__all__ = ['Recording', 'Regressor', 'LegRegressor', 'Identification', 'identify',
           'smooth_derivatives', 'motor_positions', 'motor_means', 'MIN_DURATION', 'MAX_CONDITION',
           'MAX_RELATIVE_ERROR', 'MAX_NOISE_BIAS', 'EDGE', 'CUTOFF_HZ', 'MAX_LAG', 'BAND_POWER',
           'excited_band']

MIN_DURATION = 10.0
"""Shortest usable recording [s] (after the edges): a few periods of the slowest mode."""

MAX_CONDITION = 1000.0
"""Largest condition number of the column-scaled regressor."""

MAX_RELATIVE_ERROR = 0.005
"""Largest relative standard error of a bounded parameter (a stiffness, a mass scale) and of
the effective inertia."""

ZERO_SIGMAS = 3.0
"""A non-negative parameter fitted below zero by fewer standard errors is held at zero."""

EDGE = 0.5
"""Time [s] dropped at either end of a recording (the zero-phase filter's transients)."""

CUTOFF_HZ = 10.0
"""Cut-off frequency [Hz] of the zero-phase low-pass filter of the positions."""

MAX_LAG = 0.1
"""Longest actuator lag [s] the fit searches."""

BAND_POWER = 0.999
"""Share of the commands' power (their mean removed) below the excitation's band edge."""

MAX_NOISE_BIAS = 0.01
"""Largest relative change of a bounded parameter (a stiffness, a mass scale) and of the
effective inertia when the fit is repeated with the sensor noise doubled: about their bias
from the noise (module docstring), the issue's 1 % on masses and stiffness."""

MAX_NOISE_SHARE = 1e-3
"""Largest share of the filtered accelerations' power that is sensor noise: the noise in the
regressor biases the fit towards zero by about this share."""


@dataclass(frozen=True, eq=False)
class Recording:
    """One recorded run: joint angles and the motor commands in force, on one time base.

    Attributes
    ----------
    name : str
        Where it came from (the bag's name).
    t : ndarray, shape (n,)
        Sample times [s], uniformly spaced.
    position : ndarray, shape (n, j)
        Measured joint angles [rad].
    command : ndarray, shape (n, j)
        Motor displacement commanded at ``t_k`` and held over ``[t_k, t_{k+1})`` [rad].
    initial_command : ndarray, shape (j,)
        Motor positions at ``t_0`` [rad] (the command held before the first one).
    """

    name: str
    t: np.ndarray
    position: np.ndarray
    command: np.ndarray
    initial_command: np.ndarray

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=float)
        if t.size < 3:
            raise IdentificationError(f'{self.name}: {t.size} samples, too few to identify')
        dt = np.diff(t)
        if not np.all(np.isfinite(self.position)) or not np.all(np.isfinite(self.command)):
            raise IdentificationError(f'{self.name}: non-finite joint angles or commands')
        if dt.min() <= 0.0 or (dt.max() - dt.min()) > 1e-3 * dt.mean():
            raise IdentificationError(
                f'{self.name}: samples not uniformly spaced (steps {dt.min():g} .. '
                f'{dt.max():g} s): a gap in the recording')

    @property
    def dt(self) -> float:
        """Sample period [s]."""
        return float((self.t[-1] - self.t[0]) / (self.t.size - 1))

    @property
    def duration(self) -> float:
        """Time covered [s]."""
        return float(self.t[-1] - self.t[0])


def smooth_derivatives(signal: np.ndarray, dt: float, cutoff_hz: float = CUTOFF_HZ):
    """Zero-phase filtered ``signal`` and its first two time derivatives (module docstring).

    Parameters
    ----------
    signal : ndarray, shape (n, j)
        Sampled signal [rad], uniformly at ``dt`` [s].
    cutoff_hz : float
        Cut-off of the 4th-order Butterworth low-pass filter [Hz].

    Returns
    -------
    tuple of ndarray, each shape (n, j)
        The filtered signal [rad], its rate [rad/s] and acceleration [rad/s^2].
    """
    b, a = butter(4, cutoff_hz * 2.0 * dt)
    smooth = filtfilt(b, a, signal, axis=0)
    rate = np.gradient(smooth, dt, axis=0)
    return smooth, rate, np.gradient(rate, dt, axis=0)


def motor_positions(command: np.ndarray, initial: np.ndarray, dt: float, lag: float):
    """Motor positions [rad] at the samples under a first-order lag ``lag`` [s] (exact ZOH).

    Parameters
    ----------
    command : ndarray, shape (n, j)
        Command ``c_k`` held over ``[t_k, t_{k+1})`` [rad].
    initial : ndarray, shape (j,)
        Motor positions at ``t_0`` [rad].
    """
    if lag <= 0.0:
        return np.vstack([initial, command[:-1]])
    pole = math.exp(-dt / lag)
    # d_{k+1} - d_0 = pole (d_k - d_0) + (1 - pole) (c_k - d_0), from d_0 - d_0 = 0
    return initial + lfilter([0.0, 1.0 - pole], [1.0, -pole], command - initial, axis=0)


def motor_means(command: np.ndarray, initial: np.ndarray, dt: float, lag: float):
    """Mean motor positions [rad] over ``[t_k - dt/2, t_k + dt/2]`` under the lag ``lag`` [s].

    With ``h = dt / 2``, ``d_k`` of :func:`motor_positions` and ``c_{-1} = d_{-1} = d_0``
    (the motors held before ``t_0``), the exact means of the two halves are
    ``c_k + (d_k - c_k) (lag / h) (1 - exp(-h / lag))`` and
    ``c_{k-1} + (d_{k-1} - c_{k-1}) (lag / h) (exp(-h / lag) - exp(-dt / lag))``; an ideal
    motor (``lag`` 0) gives ``(c_{k-1} + c_k) / 2``.

    Parameters
    ----------
    command : ndarray, shape (n, j)
        Command ``c_k`` held over ``[t_k, t_{k+1})`` [rad].
    initial : ndarray, shape (j,)
        Motor positions at ``t_0`` [rad].
    """
    d = motor_positions(command, initial, dt, lag)
    h = 0.5 * dt
    right = left = 0.0
    if lag > 0.0:
        right = lag / h * -math.expm1(-h / lag)
        left = lag / h * (math.exp(-h / lag) - math.exp(-dt / lag))
    previous_c = np.vstack([initial, command[:-1]])
    previous_d = np.vstack([initial, d[:-1]])
    return 0.5 * (command + (d - command) * right
                  + previous_c + (previous_d - previous_c) * left)


class Regressor(Protocol):
    """What :func:`identify` needs of a robot: its equations of motion, linear in its parameters.

    1. ``names``, ``units``: the identified parameters in column order, and their units;
    2. ``positive``: the names that must not be negative (masses, inertias, friction);
    3. ``bounded``: the names whose relative standard error is bounded (stiffnesses, mass
       scales);
    4. ``scale``: the known parameter's value fixing the common scale (the leg's body mass
       [kg], a description's first link mass scale 1);
    5. ``rows(x, v, a, d)``: ``(A, y)`` with ``A @ p = y`` the equations of motion at joint
       angles, rates, accelerations and motor positions (each shape ``(n, j)``), one row per
       joint and sample (shape ``(j n, len(names))`` and ``(j n,)``, [N m]);
    6. ``inertia_coefficients()``: the effective inertia at the prior's equilibrium as
       ``(part, coefficients)``, ``part + coefficients @ p`` [kg m^2];
    7. ``identified(values, errors)``, ``predicted_acceleration(values, x, v, d)``: the robot
       of fitted values (its parameters and its model) and its joint accelerations [rad/s^2].
    """

    names: tuple[str, ...]
    units: tuple[str, ...]
    positive: tuple[str, ...]
    bounded: tuple[str, ...]
    scale: float

    def rows(self, x, v, a, d) -> tuple[np.ndarray, np.ndarray]:
        """Item 5."""

    def inertia_coefficients(self) -> tuple[float, np.ndarray]:
        """Item 6."""

    def identified(self, values: dict[str, float], errors: dict[str, float]
                   ) -> tuple[object, MechanicalModel]:
        """Item 7: the robot of fitted values, ``(parameters, model)``."""

    def predicted_acceleration(self, values: dict[str, float], x, v, d) -> np.ndarray:
        """Item 7: the joint accelerations [rad/s^2] of fitted values."""


class LegRegressor:
    """The leg of ``docs/MODEL.md`` sections 1, 2 and 8 with its joints' friction.

    With ``c = b / 2`` and both links alike (mass ``ml`` at the midpoint, inertia ``Il``), the
    body mass ``m`` known and ``b, g`` of the prior::

        M11 = m b^2 + ml (c^2 + b^2) + Il,  M22 = m b^2 + ml c^2 + Il,  h = m b^2 + ml b c
        G1 = g (m b + ml (c + b)),           G2 = g (m b + ml c)
        M11 a1 + h cos(phi) a2 + h sin(phi) v2^2 - G1 sin x1
            = k1 (d1 - x1) + s1 - cv1 v1 - Fc1 tanh(v1 / v_s)
        h cos(phi) a1 + M22 a2 - h sin(phi) v1^2 - G2 sin x2
            = k2 (d2 - x2) + s2 - cv2 v2 - Fc2 tanh(v2 / v_s)

    ``s_i = k_i x_rest_i`` [N m] holds each spring's reference (and any constant sensor
    offset, which enters the spring term alike). Parameters: ``link_mass`` [kg],
    ``link_inertia`` [kg m^2], ``stiffness_i`` [N m/rad], ``spring_moment_i`` [N m],
    ``damping_i`` [N m s/rad], ``friction_i`` [N m].

    Parameters
    ----------
    prior : LegParameters
        The known body mass, link length and gravity (its other values are the prior only).
    coulomb_speed : float
        Speed ``v_s`` [rad/s] smoothing the Coulomb friction's sign.
    """

    names = ('link_mass', 'link_inertia', 'stiffness_1', 'spring_moment_1', 'stiffness_2',
             'spring_moment_2', 'damping_1', 'damping_2', 'friction_1', 'friction_2')
    units = ('kg', 'kg m^2', 'N m/rad', 'N m', 'N m/rad', 'N m', 'N m s/rad', 'N m s/rad',
             'N m', 'N m')
    positive = ('link_mass', 'link_inertia', 'damping_1', 'damping_2', 'friction_1',
                'friction_2')
    bounded = ('stiffness_1', 'stiffness_2')

    def __init__(self, prior: LegParameters, coulomb_speed: float = 0.05) -> None:
        self.prior = prior
        self.coulomb_speed = float(coulomb_speed)
        self.scale = prior.mass

    def rows(self, x, v, a, d):
        """``(A, y)`` of the leg's equations (class docstring); inputs shape (n, 2)."""
        b, g = self.prior.link_length, self.prior.gravity
        c = LINK_CENTRE * b
        x1, x2 = x[:, 0], x[:, 1]
        v1, v2 = v[:, 0], v[:, 1]
        a1, a2 = a[:, 0], a[:, 1]
        cos, sin = np.cos(x1 - x2), np.sin(x1 - x2)
        zero, one = np.zeros_like(x1), np.ones_like(x1)
        # the body mass m: coefficients of m in each joint's equation
        body = (b * b * (a1 + cos * a2 + sin * v2 * v2) - g * b * np.sin(x1),
                b * b * (cos * a1 + a2 - sin * v1 * v1) - g * b * np.sin(x2))
        link_mass = ((c * c + b * b) * a1 + b * c * (cos * a2 + sin * v2 * v2)
                     - g * (c + b) * np.sin(x1),
                     b * c * (cos * a1 - sin * v1 * v1) + c * c * a2 - g * c * np.sin(x2))
        friction = np.tanh(v / self.coulomb_speed)
        first = [link_mass[0], a1, -(d[:, 0] - x1), -one, zero, zero, v1, zero,
                 friction[:, 0], zero]
        second = [link_mass[1], a2, zero, zero, -(d[:, 1] - x2), -one, zero, v2, zero,
                  friction[:, 1]]
        matrix = np.concatenate([np.column_stack(first), np.column_stack(second)])
        return matrix, -self.scale * np.concatenate(body)

    def inertia_coefficients(self) -> tuple[float, np.ndarray]:
        """Swing inertia ``M_tt = M11 + 2 h cos(phi) + M22`` [kg m^2] at the prior's equilibrium.

        Returns ``(body part, coefficients of the parameters)``: ``M_tt = part + coef @ p``.
        """
        prior = LegModel(self.prior)
        x, _ = prior.to_joints(prior.equilibrium(), np.zeros(2))
        b = self.prior.link_length
        c = LINK_CENTRE * b
        cos = math.cos(x[0] - x[1])
        coefficients = np.zeros(len(self.names))
        coefficients[0] = (c * c + b * b) + 2.0 * b * c * cos + c * c
        coefficients[1] = 2.0
        return self.scale * b * b * (2.0 + 2.0 * cos), coefficients

    def identified(self, values: dict[str, float], errors: dict[str, float]
                   ) -> tuple[LegParameters, LegModel]:
        """The leg of the fitted values (one stiffness, the rest knee angle, the links)."""
        k1, k2 = values['stiffness_1'], values['stiffness_2']
        w1, w2 = errors['stiffness_1'] ** -2, errors['stiffness_2'] ** -2
        stiffness = (w1 * k1 + w2 * k2) / (w1 + w2)
        bend = values['spring_moment_1'] / k1 - values['spring_moment_2'] / k2
        p = self.prior
        leg = LegParameters(mass=p.mass, link_length=p.link_length, stiffness=stiffness,
                            rest_knee_angle=math.pi - bend, gravity=p.gravity,
                            link_mass=values['link_mass'], link_inertia=values['link_inertia'])
        return leg, LegModel(leg)

    @staticmethod
    def spring_offset(values: dict[str, float]) -> float:
        """Mean of the two springs' rest angles [rad]: 0 for the model's ``(phi0/2, -phi0/2)``.

        A sensor offset common to both joints (or springs mounted off their nominal rest) shows
        here; the leg model has no place for it.
        """
        return 0.5 * (values['spring_moment_1'] / values['stiffness_1']
                      + values['spring_moment_2'] / values['stiffness_2'])

    def predicted_acceleration(self, values: dict[str, float], x, v, d) -> np.ndarray:
        """Joint accelerations [rad/s^2] the fitted leg predicts at the measured ``x, v, d``."""
        b, g, m = self.prior.link_length, self.prior.gravity, self.scale
        c = LINK_CENTRE * b
        ml, il = values['link_mass'], values['link_inertia']
        m11, m22 = m * b * b + ml * (c * c + b * b) + il, m * b * b + ml * c * c + il
        h = m * b * b + ml * b * c
        g1, g2 = g * (m * b + ml * (c + b)), g * (m * b + ml * c)
        x1, x2, v1, v2 = x[:, 0], x[:, 1], v[:, 0], v[:, 1]
        cos, sin = np.cos(x1 - x2), np.sin(x1 - x2)
        torque = []
        for i, (xi, vi) in enumerate(((x1, v1), (x2, v2)), start=1):
            torque.append(values[f'stiffness_{i}'] * (d[:, i - 1] - xi)
                          + values[f'spring_moment_{i}'] - values[f'damping_{i}'] * vi
                          - values[f'friction_{i}'] * np.tanh(vi / self.coulomb_speed))
        q1 = g1 * np.sin(x1) - h * sin * v2 * v2 + torque[0]
        q2 = g2 * np.sin(x2) + h * sin * v1 * v1 + torque[1]
        det = m11 * m22 - (h * cos) ** 2
        return np.column_stack([(m22 * q1 - h * cos * q2) / det, (m11 * q2 - h * cos * q1) / det])


@dataclass(frozen=True, eq=False)
class Identification:
    """The result of :func:`identify`.

    Attributes
    ----------
    names, units : tuple of str
        The regressor's parameters and their units.
    values, errors : dict of str to float
        Fitted values and their standard errors (0 for a parameter held at zero).
    held : tuple of str
        Parameters held at zero (fitted negative within :data:`ZERO_SIGMAS` errors).
    lag : float
        Actuator time constant [s].
    band : float
        Cut-off of the equation filter [Hz]: the excitation's band edge (module docstring).
    condition : float
        Condition number of the column-scaled regressor.
    residual_rms : float
        RMS of the equation residual [N m].
    samples : int
        Samples used (all recordings, edges dropped).
    duration : float
        Time used [s].
    effective_inertia, effective_inertia_error : float
        The regressor's effective inertia at the prior's equilibrium [kg m^2] (the leg's swing
        inertia ``M_tt``, a description's trace of ``M``) and its standard error.
    identified : object
        The identified robot's parameters (:class:`LegParameters` for the leg, the body mass,
        link length and gravity the prior's; the description text for a description).
    model : MechanicalModel
        Its model.
    t, measured, predicted : ndarray
        Sample times [s], shape (n,), and the measured and predicted joint accelerations
        [rad/s^2], shape (n, j), of the first recording (for the figure).
    """

    names: tuple[str, ...]
    units: tuple[str, ...]
    values: dict[str, float]
    errors: dict[str, float]
    held: tuple[str, ...]
    lag: float
    band: float
    condition: float
    residual_rms: float
    samples: int
    duration: float
    effective_inertia: float
    effective_inertia_error: float
    identified: object
    model: MechanicalModel
    t: np.ndarray
    measured: np.ndarray
    predicted: np.ndarray


@dataclass(frozen=True, eq=False)
class _Prepared:
    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    a: np.ndarray
    command: np.ndarray
    initial: np.ndarray
    dt: float
    keep: slice


def _prepare(recording: Recording, cutoff_hz: float) -> _Prepared:
    dt = recording.dt
    edge = int(round(EDGE / dt))
    x, v, a = smooth_derivatives(np.asarray(recording.position, dtype=float), dt, cutoff_hz)
    return _Prepared(recording.t, x, v, a, np.asarray(recording.command, dtype=float),
                     np.asarray(recording.initial_command, dtype=float), dt,
                     slice(edge, recording.t.size - edge))


def excited_band(recordings: Sequence[Recording]) -> float:
    """The excitation's band edge [Hz]: below it :data:`BAND_POWER` of the commands' power.

    Over every recording and motor (each command's mean removed), the highest such frequency
    of its periodogram.
    """
    edge = 0.0
    for recording in recordings:
        command = np.asarray(recording.command, dtype=float)
        power = np.abs(np.fft.rfft(command - command.mean(axis=0), axis=0)) ** 2
        frequencies = np.fft.rfftfreq(command.shape[0], recording.dt)
        cumulative = np.cumsum(power, axis=0)
        for j in range(command.shape[1]):
            if cumulative[-1, j] > 0.0:
                index = int(np.searchsorted(cumulative[:, j], BAND_POWER * cumulative[-1, j]))
                edge = max(edge, float(frequencies[index]))
    return edge


def _band_filter(band_hz: float, dt: float, signal: np.ndarray, axis: int) -> np.ndarray:
    """``signal`` through the equation filter (module docstring) of cut-off ``band_hz``.

    In second-order sections: a band edge far below the sampling rate stays well conditioned.
    """
    return sosfiltfilt(butter(4, band_hz * 2.0 * dt, output='sos'), signal, axis=axis)


def _noise_share(p: _Prepared, raw: np.ndarray, cutoff_hz: float, band_hz: float
                 ) -> np.ndarray:
    """Per joint, the share of the band-filtered accelerations' power that is sensor noise."""
    k = p.keep
    noise = np.std(raw[k] - p.x[k], axis=0)
    white = np.random.default_rng(0).standard_normal((min(raw.shape[0], 20000), 1))
    filtered = _band_filter(band_hz, p.dt, smooth_derivatives(white, p.dt, cutoff_hz)[2], 0)
    gain = float(np.std(filtered[1000:-1000]))
    a = _band_filter(band_hz, p.dt, p.a, 0)[k]
    return (noise * gain) ** 2 / np.mean((a - a.mean(axis=0)) ** 2, axis=0)


def _stack(regressor: Regressor, prepared: Sequence[_Prepared], lag: float, cutoff_hz: float,
           band_hz: float):
    """The regression's rows of every recording, each joint's through the equation filter."""
    matrices, targets = [], []
    for p in prepared:
        d = motor_means(p.command, p.initial, p.dt, lag)
        b, a = butter(4, cutoff_hz * 2.0 * p.dt)
        d = filtfilt(b, a, d, axis=0)
        matrix, target = regressor.rows(p.x, p.v, p.a, d)
        joints, n = p.x.shape[1], p.x.shape[0]
        # joint-major rows (joints n,): filtered along each joint's n samples, then the edges cut
        matrix = _band_filter(band_hz, p.dt, matrix.reshape(joints, n, -1), 1)[:, p.keep]
        target = _band_filter(band_hz, p.dt, target.reshape(joints, n), 1)[:, p.keep]
        matrices.append(matrix.reshape(-1, matrix.shape[-1]))
        targets.append(target.reshape(-1))
    return np.concatenate(matrices), np.concatenate(targets)


def _solve(matrix, target, free):
    columns = matrix[:, free]
    norms = np.linalg.norm(columns, axis=0)
    if np.any(norms == 0.0):
        names = np.flatnonzero(norms == 0.0)
        raise IdentificationError(f'parameters {names.tolist()} not excited at all')
    scaled = columns / norms
    solution, _, _, singular = np.linalg.lstsq(scaled, target, rcond=None)
    return solution / norms, scaled, norms, singular


def _check_noise_bias(regressor: Regressor, recordings, prepared, lag: float, cutoff_hz: float,
                      band_hz: float, free: list[int], values: dict[str, float], inertia
                      ) -> None:
    """Refit with the estimated sensor noise added again; refuse what it moves (module doc)."""
    rng = np.random.default_rng(0)
    noisy = []
    for recording, p in zip(recordings, prepared, strict=True):
        raw = np.asarray(recording.position, dtype=float)
        sigma = np.std(raw[p.keep] - p.x[p.keep], axis=0)
        noisy.append(_prepare(dataclasses.replace(
            recording, position=raw + sigma * rng.standard_normal(raw.shape)), cutoff_hz))
    matrix, target = _stack(regressor, noisy, lag, cutoff_hz, band_hz)
    solution = _solve(matrix, target, free)[0]
    names = regressor.names
    moved = dict.fromkeys(names, 0.0)
    for index, column in enumerate(free):
        moved[names[column]] = float(solution[index])
    part, coefficients, value = inertia
    shifts = {name: (moved[name] - values[name], values[name]) for name in regressor.bounded}
    shifts['effective inertia'] = (part + float(coefficients @ np.array(
        [moved[n] for n in names])) - value, value)
    biased = {name: shift / value for name, (shift, value) in shifts.items()
              if abs(shift) > MAX_NOISE_BIAS * abs(value)}
    if biased:
        raise IdentificationError(
            'sensor noise biases the fit: with the noise doubled '
            + ', '.join(f'{name} moves {change:+.2%}' for name, change in biased.items())
            + f' (limit {MAX_NOISE_BIAS:.0%}; equations filtered at {band_hz:.3g} Hz): excite '
            'with larger motor displacements or longer')


def identify(recordings: Sequence[Recording], regressor: Regressor,
             cutoff_hz: float = CUTOFF_HZ) -> Identification:
    """Fit ``regressor``'s parameters and the actuator lag to ``recordings`` (module docstring).

    Raises
    ------
    IdentificationError
        If the recordings are too short, the excitation too small (condition number or
        standard errors beyond their thresholds) or the fit unphysical.
    """
    if not recordings:
        raise IdentificationError('no recording to identify from')
    prepared = [_prepare(r, cutoff_hz) for r in recordings]
    band_hz = min(excited_band(recordings), cutoff_hz)
    if band_hz <= 0.0:
        raise IdentificationError('the motor commands do not move: nothing excites the robot '
                                  '(softleg-experiment --excite 60)')
    duration = sum(max(0.0, r.duration - 2.0 * EDGE) for r in recordings)
    if duration < MIN_DURATION:
        raise IdentificationError(
            f'recordings cover {duration:.2f} s after the filter edges: too short, need at '
            f'least {MIN_DURATION:g} s (softleg-experiment --excite 60)')
    for recording, p in zip(recordings, prepared, strict=True):
        share = _noise_share(p, np.asarray(recording.position, dtype=float), cutoff_hz,
                             band_hz)
        if share.max() > MAX_NOISE_SHARE:
            raise IdentificationError(
                f'{recording.name}: sensor noise is {share.max():.2g} of the acceleration '
                f'power (limit {MAX_NOISE_SHARE:g}): the excitation is too small for an '
                'unbiased fit (excite with larger motor displacements)')
    names = regressor.names
    free = list(range(len(names)))
    held: list[str] = []
    while True:
        def residual(lag: float, free: list[int] = free) -> float:
            matrix, target = _stack(regressor, prepared, lag, cutoff_hz, band_hz)
            solution = _solve(matrix, target, free)[0]
            return float(np.sum((matrix[:, free] @ solution - target) ** 2))

        lag = float(minimize_scalar(residual, bounds=(0.0, MAX_LAG), method='bounded',
                                    options={'xatol': 1e-5}).x)
        matrix, target = _stack(regressor, prepared, lag, cutoff_hz, band_hz)
        solution, scaled, norms, singular = _solve(matrix, target, free)
        condition = float(singular[0] / singular[-1])
        if not math.isfinite(condition) or condition > MAX_CONDITION:
            raise IdentificationError(
                f'regressor condition number {condition:.3g} > {MAX_CONDITION:g}: the '
                'excitation is too small or too poor to separate the parameters (excite every '
                'motor over a wider band, softleg-experiment --excite)')
        rows, count = matrix.shape[0], len(free)
        residuals = matrix[:, free] @ solution - target
        independent = rows * min(1.0, 2.0 * band_hz * prepared[0].dt)
        variance = float(residuals @ residuals) / max(independent - count, 1.0)
        covariance = variance * np.linalg.inv(scaled.T @ scaled) / np.outer(norms, norms)
        sigma = np.sqrt(np.diag(covariance))
        values = dict.fromkeys(names, 0.0)
        errors = dict.fromkeys(names, 0.0)
        for index, column in enumerate(free):
            values[names[column]] = float(solution[index])
            errors[names[column]] = float(sigma[index])
        negative = [n for n in regressor.positive if n not in held and values[n] < 0.0]
        if not negative:
            break
        significant = [n for n in negative if values[n] < -ZERO_SIGMAS * errors[n]]
        if significant:
            raise IdentificationError(
                'unphysical fit: ' + ', '.join(f'{n} = {values[n]:.4g} +- {errors[n]:.2g}'
                                               for n in significant)
                + ' (must be >= 0): the model does not describe these recordings')
        held += negative
        free = [i for i in free if names[i] not in negative]
    for name in regressor.bounded:
        if values[name] <= 0.0 or errors[name] > MAX_RELATIVE_ERROR * values[name]:
            raise IdentificationError(
                f'{name} = {values[name]:.4g} +- {errors[name]:.2g}: relative error above '
                f'{MAX_RELATIVE_ERROR:g}; the excitation is too small (excite longer or wider)')
    part, coefficients = regressor.inertia_coefficients()
    inertia = part + float(coefficients @ np.array([values[n] for n in names]))
    identified, model = regressor.identified(values, errors)
    index = [names[i] for i in free]
    c = np.array([coefficients[names.index(n)] for n in index])
    inertia_error = float(math.sqrt(max(c @ covariance @ c, 0.0)))
    if inertia_error > MAX_RELATIVE_ERROR * inertia:
        raise IdentificationError(
            f'effective inertia {inertia:.4g} +- {inertia_error:.2g} kg m^2: relative '
            f'error above {MAX_RELATIVE_ERROR:g}; the excitation is too small')
    _check_noise_bias(regressor, recordings, prepared, lag, cutoff_hz, band_hz, free, values,
                      (part, coefficients, inertia))
    first = prepared[0]
    d = filtfilt(*butter(4, cutoff_hz * 2.0 * first.dt),
                 motor_means(first.command, first.initial, first.dt, lag), axis=0)
    k = first.keep
    predicted = regressor.predicted_acceleration(values, first.x[k], first.v[k], d[k])
    return Identification(names, regressor.units, values, errors, tuple(held), lag, band_hz,
                          condition, float(np.sqrt(np.mean(residuals ** 2))),
                          sum(p.keep.stop - p.keep.start for p in prepared), duration,
                          inertia, inertia_error, identified, model, first.t[k], first.a[k],
                          predicted)
