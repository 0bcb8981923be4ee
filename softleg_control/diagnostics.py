"""Deadline statistics of the control loop, as the nodes report them on ``/diagnostics`` (no ROS).

The simulator and the controller feed these counters with wall-clock times in integer
nanoseconds (``time.monotonic_ns``) and publish their :meth:`key_values` as one
``diagnostic_msgs/DiagnosticStatus`` each (:mod:`softleg_control.ros.diagnostics`); the
analysis reads them back from a bag (:func:`softleg_control.bags.reading.load_diagnostics`).

The simulator's view (:class:`LoopStatistics`), per state it publishes:

- the state's *window* runs from its publication to the publication of the next one, the
  moment the command in force is used for the step after it;
- a window in which at least one command arrived: the last one is the state's answer, in time
  (*fresh*); commands before it in the same window answer the most recent states whose windows
  closed empty, in order (*late*: after their deadline, the step was taken with an older
  command); a closed window with no answer that no later command made up for is *missing*;
- *command age*: wall time from the publication of the state to the arrival of its answer;
- *tick lateness*: wall time of the publication of the state at simulated time ``t`` after the
  ideal ``start + t`` (``start``: the publication of the first state); an *overrun* is a state
  published one period or more late; the *wall lag* is the latest lateness.

A command carries no stamp (``Float64MultiArray``), so answers are matched to states by arrival
time as above: exact for answers within one period, for skipped states and for backlogs after a
stall; a controller that answered *every* state more than one period late would be counted
fresh (its own diagnostics show its latency, :class:`StateStatistics`).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from softleg_control.errors import ParameterError

__all__ = ['DurationHistogram', 'LoopStatistics', 'LoopReport', 'StateStatistics',
           'StateReport']

_MS = 1e-6   # ms per ns


class DurationHistogram:
    """Counts of durations in bins of ``resolution_ns`` up to ``limit_ns`` (bounded memory).

    Parameters
    ----------
    resolution_ns : int
        Bin width [ns], > 0.
    limit_ns : int
        Durations at or above this [ns] share one overflow bin (their maximum is kept exactly).

    Negative durations count in the first bin.

    Raises
    ------
    ParameterError
        If ``resolution_ns`` is not positive or exceeds ``limit_ns``.
    """

    def __init__(self, resolution_ns: int = 10_000, limit_ns: int = 100_000_000) -> None:
        if resolution_ns <= 0 or limit_ns < resolution_ns:
            raise ParameterError(f'need 0 < resolution_ns <= limit_ns, got {resolution_ns!r} and '
                             f'{limit_ns!r}')
        self.resolution_ns = int(resolution_ns)
        self._bins = np.zeros(int(limit_ns) // self.resolution_ns + 1, dtype=np.int64)
        self._last = len(self._bins) - 1
        self.count = 0
        """Number of durations added."""
        self.max_ns = 0
        """Largest duration added [ns] (0 if none)."""

    def add(self, duration_ns: int) -> None:
        """Count one duration [ns]."""
        index = max(0, duration_ns) // self.resolution_ns
        self._bins[min(index, self._last)] += 1
        self.count += 1
        if duration_ns > self.max_ns:
            self.max_ns = duration_ns

    def quantile(self, q: float) -> float:
        """The ``q`` quantile [ns] (``0 < q <= 1``): the upper edge of its bin, NaN if empty.

        Within the overflow bin the maximum is returned.
        """
        if self.count == 0:
            return math.nan
        rank = math.ceil(q * self.count)
        index = int(np.searchsorted(np.cumsum(self._bins), rank))   # first bin reaching it
        if index >= self._last:
            return float(self.max_ns)
        return float(min((index + 1) * self.resolution_ns, self.max_ns))


@dataclass(frozen=True)
class LoopReport:
    """The simulator's totals so far (see the module docstring for the definitions).

    Attributes
    ----------
    ticks : int
        States published.
    fresh_commands, late_commands, missing_commands : int
        Closed windows answered in time, answered late, never answered (they sum to
        ``ticks - 1``: the latest window is still open).
    command_age_p50_ms, command_age_p99_ms, command_age_max_ms : float
        Command age quantiles [ms] (NaN before the first answer).
    tick_lateness_p50_ms, tick_lateness_p99_ms : float
        Tick lateness quantiles [ms] (ahead of the wall clock counts as 0).
    overruns : int
        States published one period or more late.
    sim_time_s, wall_time_s : float
        Simulated and wall time since the first state [s].
    wall_lag_ms : float
        Lateness of the latest state [ms]; negative when ahead of the wall clock (lockstep).
    command_timeouts : int
        Times the command watchdog applied the safe command.
    starved_periods : int
        Periods stepped with the safe command because they were stepped too long after their
        end (the simulator starved of CPU: the commands in force answer states the leg left).
    """

    ticks: int
    fresh_commands: int
    late_commands: int
    missing_commands: int
    command_age_p50_ms: float
    command_age_p99_ms: float
    command_age_max_ms: float
    tick_lateness_p50_ms: float
    tick_lateness_p99_ms: float
    overruns: int
    sim_time_s: float
    wall_time_s: float
    wall_lag_ms: float
    command_timeouts: int
    starved_periods: int = 0

    @property
    def fresh_share(self) -> float:
        """Fresh commands per closed window (NaN before the second state)."""
        closed = self.ticks - 1
        return self.fresh_commands / closed if closed > 0 else math.nan

    def key_values(self) -> list[tuple[str, str]]:
        """``(key, value)`` pairs of every field, in field order, as ``/diagnostics`` holds."""
        return [(name, _text(getattr(self, name))) for name in self.__dataclass_fields__]

    def summary(self, realtime: bool = True) -> str:
        """One line for the end-of-run log.

        ``realtime=False`` (lockstep) leaves out the tick lateness, overruns and wall lag: a
        lockstep run waits for each command instead of a wall-clock deadline, so they measure
        only how far ahead of or behind real time the run went, said by its speed instead.
        """
        if not realtime:
            speed = self.sim_time_s / self.wall_time_s if self.wall_time_s > 0 else math.nan
            return (f'{self.ticks} steps: {self.fresh_commands} commands answered their '
                    f'state, {self.late_commands} late, {self.missing_commands} missing; '
                    f'command age p50 {self.command_age_p50_ms:.3f} ms, p99 '
                    f'{self.command_age_p99_ms:.3f} ms, max {self.command_age_max_ms:.3f} ms; '
                    f'simulated {self.sim_time_s:.3f} s in {self.wall_time_s:.3f} s of wall '
                    f'time ({speed:.2f}x real time); {self.command_timeouts} command timeouts')
        return (f'{self.ticks} ticks: {self.fresh_commands} fresh ({100 * self.fresh_share:.2f} '
                f'%), {self.late_commands} late, {self.missing_commands} missing commands; '
                f'command age p50 {self.command_age_p50_ms:.3f} ms, p99 '
                f'{self.command_age_p99_ms:.3f} ms, max {self.command_age_max_ms:.3f} ms; tick '
                f'lateness p99 {self.tick_lateness_p99_ms:.3f} ms, {self.overruns} overruns; '
                f'simulated {self.sim_time_s:.3f} s in {self.wall_time_s:.3f} s of wall time '
                f'(lag {self.wall_lag_ms:.3f} ms); {self.command_timeouts} command timeouts; '
                f'{self.starved_periods} starved periods')


class LoopStatistics:
    """The simulator's per-state deadline counters (see the module docstring).

    Parameters
    ----------
    period_ns : int
        Control period [ns], > 0.
    backlog : int
        Most unanswered states remembered for late answers; older ones stay missing.

    Raises
    ------
    ParameterError
        If ``period_ns`` is not positive.
    """

    def __init__(self, period_ns: int, backlog: int = 1000) -> None:
        if period_ns <= 0:
            raise ParameterError(f'period_ns must be > 0, got {period_ns!r}')
        self.period_ns = int(period_ns)
        self.ticks = 0
        self.fresh = 0
        self.late = 0
        self.command_timeouts = 0
        self.starved_periods = 0
        """Periods stepped with the safe command, starved (:class:`LoopReport`)."""
        self.overruns = 0
        self.age = DurationHistogram()
        self.lateness = DurationHistogram()
        self._start_ns: int | None = None
        self._published_ns = 0      # wall time of the latest state
        self._sim_ns = 0            # its simulated time since the first state
        self._lag_ns = 0
        self._arrivals: list[int] = []                 # in the open window
        self._unanswered: deque[int] = deque(maxlen=backlog)   # publication times

    def published(self, wall_ns: int, t_ns: int) -> None:
        """A state of simulated time ``t_ns`` was published at ``wall_ns``; closes a window."""
        if self._start_ns is None:
            self._start_ns = wall_ns - t_ns
        else:
            self._close_window()
        lateness = wall_ns - (self._start_ns + t_ns)
        self.lateness.add(lateness)
        if lateness >= self.period_ns:
            self.overruns += 1
        self.ticks += 1
        self._published_ns = wall_ns
        self._sim_ns = wall_ns - self._start_ns - lateness
        self._lag_ns = lateness

    def command_received(self, wall_ns: int) -> None:
        """A command arrived at ``wall_ns`` (ignored before the first state)."""
        if self.ticks:
            self._arrivals.append(wall_ns)

    def command_timeout(self) -> None:
        """The command watchdog applied the safe command."""
        self.command_timeouts += 1

    def _close_window(self) -> None:
        arrivals = self._arrivals
        if not arrivals:
            self._unanswered.append(self._published_ns)
            return
        *late, fresh = arrivals
        self.fresh += 1
        self.age.add(fresh - self._published_ns)
        owed = min(len(late), len(self._unanswered))   # extra commands beyond: no state known
        if owed:
            states = [self._unanswered.pop() for _ in range(owed)][::-1]   # oldest first
            for arrival, published in zip(late[-owed:], states, strict=True):
                self.late += 1
                self.age.add(arrival - published)
        arrivals.clear()

    def report(self, wall_ns: int) -> LoopReport:
        """The totals so far, the wall time taken at ``wall_ns``."""
        start = self._start_ns if self._start_ns is not None else wall_ns
        closed = max(self.ticks - 1, 0)
        return LoopReport(
            ticks=self.ticks, fresh_commands=self.fresh, late_commands=self.late,
            missing_commands=closed - self.fresh - self.late,
            command_age_p50_ms=self.age.quantile(0.5) * _MS,
            command_age_p99_ms=self.age.quantile(0.99) * _MS,
            command_age_max_ms=self.age.max_ns * _MS if self.age.count else math.nan,
            tick_lateness_p50_ms=self.lateness.quantile(0.5) * _MS,
            tick_lateness_p99_ms=self.lateness.quantile(0.99) * _MS,
            overruns=self.overruns, sim_time_s=self._sim_ns * 1e-9,
            wall_time_s=(wall_ns - start) * 1e-9 if self.ticks else 0.0,
            wall_lag_ms=self._lag_ns * _MS, command_timeouts=self.command_timeouts,
            starved_periods=self.starved_periods)


@dataclass(frozen=True)
class StateReport:
    """The controller's totals so far.

    Attributes
    ----------
    states : int
        Joint states handled.
    dropped_states : int
        States missing between consecutive stamps (gaps in units of the smallest stamp step
        seen; a stamp going back, a restarted simulator, counts none).
    state_age_p50_ms, state_age_p99_ms : float
        Node clock at the start of the callback minus the state's stamp [ms] (under
        ``use_sim_time`` whole periods: how far behind ``/clock`` the controller is).
    latency_p50_ms, latency_p99_ms, latency_max_ms : float
        Wall time of the callback, from its start to the command published [ms] (the time
        in the middleware is in the simulator's command age).
    safe_commands : int
        States answered with the safe command (a status other than OK / first sample).
    watchdog_timeouts : int
        Safe commands sent because no joint state came for ``state_timeout``.
    stale_states : int
        States answered with the safe command because they came too late (older than
        ``max_state_age`` by the node clock: the controller or the network starved); counted
        in ``safe_commands`` too.
    """

    states: int
    dropped_states: int
    state_age_p50_ms: float
    state_age_p99_ms: float
    latency_p50_ms: float
    latency_p99_ms: float
    latency_max_ms: float
    safe_commands: int
    watchdog_timeouts: int
    stale_states: int = 0

    def key_values(self) -> list[tuple[str, str]]:
        """``(key, value)`` pairs of every field, in field order, as ``/diagnostics`` holds."""
        return [(name, _text(getattr(self, name))) for name in self.__dataclass_fields__]

    def summary(self) -> str:
        """One line for the end-of-run log."""
        return (f'{self.states} states ({self.dropped_states} dropped), latency p50 '
                f'{self.latency_p50_ms:.3f} ms, p99 {self.latency_p99_ms:.3f} ms, max '
                f'{self.latency_max_ms:.3f} ms; state age p99 {self.state_age_p99_ms:.3f} ms; '
                f'{self.safe_commands} safe commands ({self.stale_states} for late states), '
                f'{self.watchdog_timeouts} watchdog timeouts')


class StateStatistics:
    """The controller's per-state counters (see :class:`StateReport`)."""

    def __init__(self) -> None:
        self.states = 0
        self.dropped = 0
        self.safe_commands = 0
        self.watchdog_timeouts = 0
        self.stale_states = 0
        self.age = DurationHistogram()
        self.latency = DurationHistogram(resolution_ns=1_000, limit_ns=100_000_000)
        self._last_stamp: int | None = None
        self._step_ns = 0    # smallest stamp step seen

    def handled(self, stamp_ns: int, now_ns: int, latency_ns: int, safe: bool) -> None:
        """One state of stamp ``stamp_ns`` handled at node time ``now_ns`` in ``latency_ns``.

        ``safe``: it was answered with the safe command.
        """
        self.states += 1
        self.safe_commands += bool(safe)
        self.age.add(now_ns - stamp_ns)
        self.latency.add(latency_ns)
        last, self._last_stamp = self._last_stamp, stamp_ns
        if last is None or stamp_ns <= last:
            return
        step = stamp_ns - last
        if not self._step_ns or step < self._step_ns:
            self._step_ns = step
        self.dropped += round(step / self._step_ns) - 1

    def report(self) -> StateReport:
        """The totals so far."""
        latency = self.latency
        return StateReport(
            states=self.states, dropped_states=self.dropped,
            state_age_p50_ms=self.age.quantile(0.5) * _MS,
            state_age_p99_ms=self.age.quantile(0.99) * _MS,
            latency_p50_ms=latency.quantile(0.5) * _MS,
            latency_p99_ms=latency.quantile(0.99) * _MS,
            latency_max_ms=latency.max_ns * _MS if latency.count else math.nan,
            safe_commands=self.safe_commands, watchdog_timeouts=self.watchdog_timeouts,
            stale_states=self.stale_states)


def _text(value) -> str:
    return f'{value:.6g}' if isinstance(value, float) else str(value)
