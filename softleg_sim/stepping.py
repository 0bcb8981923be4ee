"""What every simulation of softleg shares: its clock, limits, command check and measurement.

:class:`SteppingCore` is the base of the leg's :class:`~softleg_sim.simulation.Simulation` and
the quadruped's :class:`~softleg_sim.quadruped.QuadrupedSimulation`: simulated time as an
integer number of nanoseconds, the displacement limit and the fall angle, the seeded noise
generator and the held command. :func:`checked_command` is the one check of a motor command
(the simulations and the simulator node); :data:`KNEE_BEND_LIMIT` the singularity every robot
with the leg's knees ends a run at; :data:`CONTACT_LINK_MASS` and :data:`CONTACT_LINK_INERTIA`
the least a leg link on a floor contact weighs.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from softleg_control.errors import CommandError, ParameterError

__all__ = ['KNEE_BEND_LIMIT', 'CONTACT_LINK_MASS', 'CONTACT_LINK_INERTIA', 'SteppingCore',
           'checked_command', 'displacement_accepted']


KNEE_BEND_LIMIT = 0.02
"""Smallest knee bend ``phi = x1 - x2`` [rad] (and distance of ``phi`` from ``pi``) the
simulation runs into before it ends the run at the singularity."""

CONTACT_LINK_MASS = 0.001
"""Smallest mass [kg] of a leg link on MuJoCo when feet touch the floor: a massless knee makes
the contact-held leg chain infinitely stiff for RK4."""

CONTACT_LINK_INERTIA = 1e-5
"""Smallest inertia [kg m^2] of such a leg link about its centre."""


class SteppingCore:
    """What every simulation of softleg shares: its clock, limits and measurement.

    A subclass sets ``period_ns``, ``dt``, ``step_index``, ``_measurement``, ``_command`` and
    the two limits (through their setters), and steps.
    """

    period_ns: int
    dt: float
    step_index: int
    integrator = 'rk4'
    """The plant's scheme per substep: ``'rk4'``, or ``'euler'`` where a plant says so
    (:attr:`softleg_sim.description.DescriptionSimulation.integrator`)."""

    def _start(self, rate: float, seed: int, max_substep: float, displacement_limit: float,
               fall_angle: float) -> None:
        """Check and set the clock, the limits and the noise generator.

        ``rate`` [Hz], ``max_substep`` [s], the limits [rad], ``seed`` an integer >= 0.

        Raises
        ------
        ParameterError
            If a value is out of range.
        """
        _check_positive('rate', rate, 'Hz')
        _check_positive('max_substep', max_substep, 's')
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ParameterError(f'seed must be an integer >= 0, got {seed!r}')
        self.period_ns = round(1e9 / rate)
        if self.period_ns < 1:
            raise ParameterError(f'rate = {rate!r} Hz gives a period below 1 ns')
        self.rate = float(rate)
        self.dt = self.period_ns * 1e-9
        """Control period [s] used by the integration."""
        self.max_substep = float(max_substep)
        self.displacement_limit = displacement_limit
        self.fall_angle = fall_angle
        self._rng = np.random.default_rng(int(seed))

    @property
    def displacement_limit(self) -> float:
        """Largest accepted motor displacement ``|d_i|`` [rad]."""
        return self._displacement_limit

    @displacement_limit.setter
    def displacement_limit(self, value: float) -> None:
        _check_positive('displacement_limit', value, 'rad')
        self._displacement_limit = float(value)

    @property
    def fall_angle(self) -> float:
        """Angle [rad] beyond which the robot has fallen (the leg's swing, the body's pitch)."""
        return self._fall_angle

    @fall_angle.setter
    def fall_angle(self, value: float) -> None:
        _check_positive('fall_angle', value, 'rad')
        if value > 0.5 * math.pi:
            raise ParameterError(f'fall_angle must be <= pi/2 rad, got {value!r}')
        self._fall_angle = float(value)

    @property
    def t_ns(self) -> int:
        """Simulated time [ns] of the current state."""
        return self.step_index * self.period_ns

    @property
    def time(self) -> float:
        """Simulated time [s] of the current state."""
        return self.step_index * self.dt

    @property
    def command(self) -> tuple[float, ...]:
        """The held motor command [rad], joint order."""
        return self._command

    def reached(self, duration: float) -> bool:
        """Whether ``round(duration / dt)`` steps are done (``duration`` [s]; 0: never)."""
        return duration > 0.0 and self.step_index >= round(duration * 1e9 / self.period_ns)

    def measure(self):
        """The measurement of the current state (the same object until the next step)."""
        return self._measurement


def checked_command(command: Sequence[float], count: int, limit: float) -> tuple[float, ...]:
    """``command`` as ``count`` floats [rad], each finite and within ``[-limit, limit]``.

    Raises
    ------
    CommandError
        If the command is not ``count`` numbers, not finite, or beyond the displacement limit.
    """
    try:
        values = tuple(float(v) for v in command)
    except (TypeError, ValueError) as err:
        raise CommandError(f'motor command must be {count} numbers, got {command!r}') from err
    if len(values) != count:
        raise CommandError(f'motor command must have {count} entries [rad], got {len(values)}: '
                           f'{list(values)!r}')
    if not all(math.isfinite(v) for v in values):
        raise CommandError(f'motor command must be finite, got {list(values)!r}')
    if not all(displacement_accepted(limit, v) for v in values):
        raise CommandError(f'motor command {list(values)!r} rad is beyond the displacement '
                           f'limit {limit!r} rad')
    return values


def displacement_accepted(limit: float, value: float) -> bool:
    """Whether one motor displacement ``value`` [rad] is finite and within ``[-limit, limit]``.

    The test of every command entry: :func:`checked_command`'s, and compiled, the block loop's
    (:func:`softleg_sim.leg_checks.command_accepted`).
    """
    return math.isfinite(value) and abs(value) <= limit


def _check_positive(name: str, value: float, unit: str) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value) or value <= 0.0:
        raise ParameterError(f'{name} must be a finite number > 0 {unit}, got {value!r}')
