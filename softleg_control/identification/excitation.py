"""A designed motor excitation for identification: multisines along chosen motor directions.

The motor displacements are ``d = D u``: each channel ``u_c`` is a multisine of its own
frequencies (disjoint sets of harmonics of ``1 / segment``, Schroeder phases for a low crest
factor) along its direction, a column of ``D`` (shape (motors, channels)), so that the channels'
responses are uncorrelated and the regression of the dynamics is well conditioned. Two
choices: the two-motor default, the common displacement ``(d1 + d2) / 2`` and the difference
``d1 - d2`` (the leg's swing and knee, :attr:`ExcitationDesign.knee_share` weighing the
second), and one channel per spring (``D = I``, :func:`spring_directions`: any description).
The harmonics near the prior model's linear frequencies are left out: the lightly damped robot
would resonate to a motion no bound holds. Each segment fades the multisine in and out (raised
cosine) and then holds the motors still for a free decay, whose ring-down carries the damping.

Bounds. The amplitudes are scaled so that over a segment ``|d_i| <= max_displacement`` and the
motor speed ``|d_i_dot| <= max_speed`` (below the motors' rate limit: the motor then follows the
command through its linear lag, which the fit models).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from softleg_control.errors import ParameterError

__all__ = ['ExcitationDesign', 'Excitation', 'design_excitation', 'spring_directions']

SAMPLES_PER_PERIOD = 200
"""Samples per period of the highest harmonic over which the bounds are checked."""

BOUND_MARGIN = 0.995
"""Share of the bounds the sampled peak may reach: the peaks between samples stay inside."""


@dataclass(frozen=True)
class ExcitationDesign:
    """What an excitation is asked for.

    Attributes
    ----------
    segment : float
        Length of one multisine segment [s]; its inverse is the frequency resolution [Hz].
    decay : float
        Free decay after each segment [s] (motors at rest).
    fade : float
        Raised-cosine fade in and out of each segment [s].
    band : tuple of float
        Lowest and highest excited frequency [Hz].
    max_displacement : float
        Bound of each motor's displacement [rad].
    max_speed : float
        Bound of each motor's speed [rad/s].
    knee_share : float
        Of the two-motor default directions: amplitude of each harmonic of the difference
        ``d1 - d2`` over twice that of the common ``(d1 + d2) / 2``, in (0, 1].
    avoid : float
        Relative half-width of the band left out around each avoided frequency.
    """

    segment: float = 10.0
    decay: float = 5.0
    fade: float = 1.0
    band: tuple[float, float] = (0.2, 3.0)
    max_displacement: float = 0.12
    max_speed: float = 2.0
    knee_share: float = 0.6
    avoid: float = 0.15

    def __post_init__(self) -> None:
        for name in ('segment', 'max_displacement', 'max_speed', 'knee_share'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ParameterError(f'excitation {name} must be a finite number > 0, got '
                                     f'{value!r}')
        for name in ('decay', 'fade', 'avoid'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ParameterError(f'excitation {name} must be a finite number >= 0, got '
                                     f'{value!r}')
        low, high = self.band
        if not 0.0 < low < high:
            raise ParameterError(f'excitation band must be 0 < low < high Hz, got {self.band!r}')
        if 2.0 * self.fade >= self.segment:
            raise ParameterError(f'excitation fade {self.fade!r} s must be below half the '
                                 f'segment {self.segment!r} s')
        if self.knee_share > 1.0:
            raise ParameterError(f'excitation knee_share must be <= 1, got {self.knee_share!r}')


@dataclass(frozen=True)
class Excitation:
    """A designed excitation: the motor displacements as a function of time.

    Attributes
    ----------
    design : ExcitationDesign
        What it was designed for.
    channels : tuple of tuple of (frequency [Hz], amplitude [rad], phase [rad])
        The multisine components of each channel ``u_c``.
    directions : tuple of tuple of float
        ``D``, shape (motors, channels): the motor displacements are ``d = D u``.
    """

    design: ExcitationDesign
    channels: tuple[tuple[tuple[float, float, float], ...], ...]
    directions: tuple[tuple[float, ...], ...]

    @property
    def period(self) -> float:
        """Length of one segment and its free decay [s]."""
        return self.design.segment + self.design.decay

    def command(self, t):
        """Motor displacements ``d = D u`` [rad] at times ``t`` [s] (float or array).

        Returns
        -------
        ndarray, shape (motors,) or (motors, n)
        """
        t = np.asarray(t, dtype=float)
        local = np.mod(t, self.period)
        envelope = self._envelope(local)
        u = np.array([envelope * _multisine(c, local) for c in self.channels])
        return np.tensordot(np.asarray(self.directions), u, axes=1)

    def _envelope(self, local):
        d = self.design
        if d.fade == 0.0:
            return np.where(local < d.segment, 1.0, 0.0)
        rise = np.clip(local / d.fade, 0.0, 1.0)
        fall = np.clip((d.segment - local) / d.fade, 0.0, 1.0)
        return 0.5 * (1.0 - np.cos(np.pi * np.minimum(rise, fall)))


def _multisine(components, t):
    total = np.zeros_like(t)
    for frequency, amplitude, phase in components:
        total = total + amplitude * np.sin(2.0 * np.pi * frequency * t + phase)
    return total


def _components(frequencies: list[float], amplitude: float) -> tuple:
    """Equal-amplitude components with Schroeder's phases ``-pi k (k - 1) / n``."""
    n = len(frequencies)
    return tuple((f, amplitude, -math.pi * k * (k - 1) / n) for k, f in enumerate(frequencies))


def spring_directions(springs: int) -> tuple[tuple[float, ...], ...]:
    """One channel per spring: ``D = I``, shape (springs, springs)."""
    return tuple(tuple(float(i == j) for j in range(springs)) for i in range(springs))


def design_excitation(design: ExcitationDesign = ExcitationDesign(),
                      avoid_hz: tuple[float, ...] = (),
                      directions: tuple[tuple[float, ...], ...] | None = None) -> Excitation:
    """The excitation of ``design``, harmonics within ``avoid`` of each of ``avoid_hz`` left out.

    The harmonics of ``1 / segment`` in the band are dealt to the channels in turn; the
    amplitudes (equal over all channels) are then scaled down to the displacement and speed
    bounds of every motor over a finely sampled segment.

    Parameters
    ----------
    design : ExcitationDesign
        The bounds and the timing.
    avoid_hz : tuple of float
        Frequencies [Hz] to keep away from (the prior model's linear modes).
    directions : tuple of tuple of float, optional
        ``D``, shape (motors, channels); None: two motors, their common displacement and their
        difference weighed by ``design.knee_share`` (``((1, s), (1, -s))``).

    Raises
    ------
    ParameterError
        If fewer than two harmonics per channel remain in the band.
    """
    if directions is None:
        directions = ((1.0, design.knee_share), (1.0, -design.knee_share))
    count = len(directions[0])
    low, high = design.band
    base = 1.0 / design.segment
    harmonics = [k * base for k in range(1, int(high / base) + 1) if k * base >= low]
    kept = [f for f in harmonics
            if all(abs(f - a) > design.avoid * a for a in avoid_hz if a > 0.0)]
    dealt = [kept[c::count] for c in range(count)]
    if len(dealt[-1]) < 2:
        raise ParameterError(
            f'excitation band {design.band!r} Hz at a resolution of {base:g} Hz leaves '
            f'{len(kept)} harmonics away from {tuple(round(a, 4) for a in avoid_hz)!r} Hz: '
            f'need at least {2 * count} for {count} channels (widen the band or lengthen the '
            'segment)')
    trial = Excitation(design, tuple(_components(f, 1.0) for f in dealt), tuple(
        tuple(float(x) for x in row) for row in directions))
    dt = 1.0 / (SAMPLES_PER_PERIOD * high)
    t = np.arange(0.0, design.segment, dt)
    d = trial.command(t)
    peak = float(np.max(np.abs(d)))
    speed = float(np.max(np.abs(np.diff(d, axis=1)))) / dt
    scale = BOUND_MARGIN * min(design.max_displacement / peak, design.max_speed / speed)
    return Excitation(design, tuple(tuple((f, a * scale, p) for f, a, p in channel)
                                    for channel in trial.channels), trial.directions)
