"""Joint velocity estimation by a discrete high-pass ("dirty derivative") filter (no ROS).

The continuous design is the first-order high-pass ``H(s) = s wc / (s + wc)`` with cutoff
``wc = 2 pi fc``: a derivative below the cutoff, a gain levelling off at ``wc`` above it.

Discretization: **ramp-invariant** (first-order hold), i.e. the exact response of ``H(s)`` to the
position linearly interpolated between two samples::

    a   = exp(-wc dt)
    v_k = a v_{k-1} + (1 - a) (x_k - x_{k-1}) / dt

    H(z) = (1 - a) / dt * (1 - z^-1) / (1 - a z^-1)        (constant dt)

Why this one rather than Tustin or backward Euler: ``dt`` comes from the measurement stamps and
varies from step to step, and this update is exact for every ``dt`` (no pre-warping, no
dependence on a nominal rate); its pole ``a = exp(-wc dt)`` lies in (0, 1) for every ``dt > 0``,
so it never rings (Tustin's pole turns negative when ``wc dt > 2``) and stays stable across
stamp jitter and gaps; and a ramp ``x = c t`` gives ``(x_k - x_{k-1}) / dt = c`` whatever the
``dt`` sequence, so the estimate converges to the slope ``c`` exactly, as ``c (1 - prod a_i)``.

Defined behaviour at the edges:

- first sample (or after :meth:`VelocityEstimator.reset`): the filter is seeded with the
  position and returns zero velocity, whatever ``dt``;
- ``dt <= 0`` or non-finite ``dt``: :class:`~softleg_control.errors.StateError`, the state is
  left unchanged (the sample is dropped);
- a non-finite position: :class:`~softleg_control.errors.StateError`, state unchanged.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from softleg_control.errors import ParameterError, StateError

__all__ = ['high_pass_pole', 'VelocityEstimator']


def high_pass_pole(cutoff_hz: float, dt: float) -> float:
    """Pole ``a = exp(-2 pi fc dt)`` of the ramp-invariant high-pass filter, in (0, 1).

    Parameters
    ----------
    cutoff_hz : float
        Cutoff frequency ``fc`` [Hz], > 0.
    dt : float
        Sample interval [s], > 0.
    """
    return math.exp(-2.0 * math.pi * cutoff_hz * dt)


class VelocityEstimator:
    """Dirty-derivative velocity estimate of ``n`` position channels (pure Python floats).

    Parameters
    ----------
    channels : int
        Number of position channels (2 for the leg's joints ``(x1, x2)``).
    """

    def __init__(self, channels: int = 2) -> None:
        if channels < 1:
            raise ParameterError(f'channels must be >= 1, got {channels!r}')
        self.channels = channels
        self._positions: tuple[float, ...] | None = None
        self._velocities: tuple[float, ...] = (0.0,) * channels

    @property
    def seeded(self) -> bool:
        """Whether a previous sample exists (False before the first update and after reset)."""
        return self._positions is not None

    @property
    def velocities(self) -> tuple[float, ...]:
        """Current velocity estimates [unit of position / s], one per channel."""
        return self._velocities

    @property
    def state(self) -> tuple[tuple[float, ...] | None, tuple[float, ...]]:
        """``(previous positions or None, velocities)``: what :meth:`restore` takes back."""
        return self._positions, self._velocities

    def restore(self, positions: tuple[float, ...] | None,
                velocities: tuple[float, ...]) -> None:
        """Set the filter's state (:attr:`state`; a compiled step kept it meanwhile)."""
        self._positions = positions
        self._velocities = velocities

    def reset(self) -> None:
        """Forget the previous sample: the next update seeds the filter again."""
        self._positions = None
        self._velocities = (0.0,) * self.channels

    def update(self, positions: Sequence[float], dt: float,
               cutoff_hz: float) -> tuple[float, ...]:
        """Advance the filter by one sample and return the velocity estimates.

        Parameters
        ----------
        positions : sequence of float
            New positions, one per channel (joint angles [rad] for the leg).
        dt : float
            Time since the previous sample [s]; ignored for the first sample.
        cutoff_hz : float
            Cutoff frequency [Hz], > 0; read at every call, so a change applies at once.

        Returns
        -------
        tuple of float
            Velocity estimates [unit of position / s]; zeros for the first sample.

        Raises
        ------
        StateError
            If a position or ``dt`` is non-finite, ``dt <= 0``, or the number of positions is
            not ``channels``; the filter state is then unchanged.
        ParameterError
            If ``cutoff_hz`` is not finite and > 0.
        """
        if len(positions) != self.channels:
            raise StateError(
                f'expected {self.channels} positions, got {len(positions)}: {positions!r}')
        new = tuple(map(float, positions))
        if not all(map(math.isfinite, new)):
            i = next(i for i, x in enumerate(new) if not math.isfinite(x))
            raise StateError(f'position {i} must be finite, got {new[i]!r}')
        previous = self._positions
        if previous is None:
            self._positions = new
            return self._velocities
        if not 0.0 < dt < math.inf:
            raise StateError(f'sample interval dt must be finite and > 0 s, got {dt!r}')
        if not 0.0 < cutoff_hz < math.inf:
            raise ParameterError(f'cutoff_hz must be finite and > 0 Hz, got {cutoff_hz!r}')
        return self.advance(new, dt, cutoff_hz)

    def advance(self, positions: tuple[float, ...], dt: float,
                cutoff_hz: float) -> tuple[float, ...]:
        """:meth:`update` of a seeded filter on input checked already, unchecked here.

        For a caller that has checked what :meth:`update` would (the controller step, on every
        sample): the filter :attr:`seeded`, ``positions`` a tuple of ``channels`` finite floats,
        ``0 < dt < inf`` [s], ``cutoff_hz`` finite and > 0 [Hz]. The same operations as
        :meth:`update`, so the same velocities [unit of position / s].
        """
        a = high_pass_pole(cutoff_hz, dt)
        gain = (1.0 - a) / dt
        self._velocities = tuple([a * v + gain * (x - x_old)
                                  for v, x, x_old in zip(self._velocities, positions,
                                                          self._positions, strict=True)])
        self._positions = positions
        return self._velocities
