"""Studies beyond the paper: dissipation sweep, amplitude requests, pushes (no ROS).

Each study runs the headless closed loop (:func:`closed_loop`): the controller core
(:class:`~softleg_control.control.controller.Controller`) and the simulated leg
(:class:`~softleg_sim.simulation.Simulation`) in one Python loop, in the order the lockstep nodes
run them (:func:`softleg_sim.loop.lockstep`: measure at ``t_k``, control, hold the command over
``[t_k, t_k+1)``), with the parameters of ``config/softleg.yaml`` and the ``hardware`` profile.
No bags are written: the studies keep the arrays they need and compute their metrics on them,
reusing :mod:`softleg_control.bags.signals` (crossings, half-cycle peaks, swing amplitude,
injected energy).

Studies (``softleg-experiment --study NAME --out DIR [--report REPORT.md]``):

``dissipation``
    The hardware damping (viscous ``damping`` and ``coulomb_friction``) scaled by 0.5, 1, 2, 4;
    for each, the paper's ``bang_bang`` law (alpha 0.5 N m), ``continuous`` (alpha 0.5) and
    ``adaptive`` (default gains) over :data:`SWEEP_DURATION` from ``theta = 0.05 rad``.
``amplitude``
    ``adaptive`` with ``amplitude_target`` 0.15, 0.25, 0.35 rad (hardware damping).
``push``
    Each regulator oscillates for :data:`PUSH_TIME` s; then, at the next upward zero crossing of
    ``theta`` (the leg moving forward at its fastest), a forward push on the body of
    :data:`PUSH_DURATION` s and force ``F`` (simulator ``push_*`` effects), for the forces of
    :data:`PUSH_FORCES` and a bisection of the largest one survived.

Definitions
-----------
- swing energy: the mean of the controller's energy ``E(X, Xdot)`` over each half cycle (between
  consecutive zero crossings of ``theta``). The pulsed injection in the window makes ``E`` ripple
  within a swing (it falls outside the window by the dissipation and rises in it); the swing
  energy is the level of the oscillation;
- time to enter the band: the end of the first half cycle from which every later swing energy is
  in ``[E-, E+]`` (NaN if the last one is not); also given for the energy at every sample
  ("instantaneous": the first time after which every sample is in the band);
- steady state: the last :data:`STEADY_TIME` s; steady energy = mean of ``E`` there, ripple =
  its min and max; alpha = mean and max of ``|alpha|`` there (the gain the regulator reported);
- motor work: the net work of the motors on the springs, ``sum_i int k (d_i - (x_i - x_rest_i))
  d_i_dot dt`` [J], computed from the simulator's energy balance: plant energy at the end minus
  at the start plus the energy dissipated (no push in this study); energy action work:
  ``int theta_dot tau_theta dt``
  (:func:`softleg_control.bags.signals.injected_energy`);
- amplitude: :func:`softleg_control.bags.signals.swing_metrics` of the true ``theta`` (median of
  the half-cycle peaks over the last third of the run);
- recovery time: from the start of the push to the first swing (half the peak-to-peak of two
  consecutive half cycles, :func:`cycle_amplitudes`) from which every later one is within 5 %
  of the pre-push amplitude (median of the swings of the :data:`PRE_PUSH_WINDOW` s before the
  push); NaN if the last one is not; a push is survived when the run completes (no fall beyond
  ``fall_angle``, no straightened knee).
"""

from __future__ import annotations

import copy
import json
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from softleg_control.bags.signals import (
    half_cycle_peaks,
    injected_energy,
    swing_metrics,
    zero_crossings,
)
from softleg_control.config import config_file, load_parameters
from softleg_control.control.controller import Controller, controller_from_parameters
from softleg_control.tools.output import replacing, write_text
from softleg_sim.loop import lockstep
from softleg_sim.simulation import Simulation, settings_from_parameters
from softleg_sim.tools.sweep import run_tasks

__all__ = ['Trace', 'closed_loop', 'swing_energy', 'band_entry_time', 'sample_entry_time',
           'cycle_amplitudes', 'recovery_time', 'dissipation_study', 'amplitude_study',
           'push_study', 'STUDIES', 'PUSH_REGULATORS',
           'run_studies', 'report_section', 'write_report', 'SWEEP_SCALES', 'SWEEP_REGULATORS',
           'AMPLITUDES', 'PUSH_FORCES']

SWEEP_SCALES = (0.5, 1.0, 2.0, 4.0)
"""Factors on the hardware profile's viscous damping and Coulomb friction."""

SWEEP_REGULATORS = (('bang_bang', {'regulator': 'bang_bang', 'alpha': 0.5}),
                    ('continuous', {'regulator': 'continuous', 'alpha': 0.5}),
                    ('adaptive', {'regulator': 'adaptive'}))
"""Label and controller parameters of each regulator compared."""

PUSH_REGULATORS = SWEEP_REGULATORS + (
    ('adaptive, 0.18 rad', {'regulator': 'adaptive', 'amplitude_target': 0.18}),)
"""Regulators pushed: those of the sweep and the adaptive law asked for about the fixed law's
swing (0.18 rad), which compares the two at the same swing."""

SWEEP_EXTRA = ((4.0, 'adaptive, window 0.15',
                {'regulator': 'adaptive', 'window_lower': -0.15, 'window_upper': 0.15}),)
"""Extra runs of the sweep ``(scale, label, controller parameters)``: a wider window spreads the
injection over more of the swing, so less energy is lost between two pushes (smaller ripple)."""

SWEEP_DURATION = 40.0
"""Simulated time of each run of the dissipation and amplitude studies [s]."""

STEADY_TIME = 10.0
"""Steady state: the last this many seconds of a run [s]."""

AMPLITUDES = (0.15, 0.25, 0.35)
"""Requested swing amplitudes [rad]."""

AMPLITUDE_TOLERANCE = 0.05
"""Relative tolerance of a reached amplitude (and of the recovery after a push)."""

PUSH_TIME = 40.0
"""Oscillation before the push [s] (the ``continuous`` law needs most of it to settle)."""

PRE_PUSH_WINDOW = 8.0
"""Span before the push over which the pre-push amplitude is measured [s]."""

PUSH_DURATION = 0.1
"""Duration of each push [s]."""

PUSH_FORCES = (5.0, 10.0, 20.0, 40.0, 80.0, 160.0)
"""Forward push forces [N] on the body (3 kg, weight 29.4 N); impulse = F * 0.1 s."""

PUSH_AFTER = 30.0
"""Simulated time after the push [s]."""

BISECTION_STEPS = 5
"""Bisection steps on the largest push survived (between the grid's last survived and first
fatal force)."""


@dataclass(frozen=True, eq=False)
class Trace:
    """One headless closed-loop run, sample by sample (``t_k = k / rate``).

    Attributes
    ----------
    t : ndarray
        Times [s], shape (n,).
    theta : ndarray
        True swing angle ``(x1 + x2) / 2`` of the plant [rad].
    energy, alpha, tau_theta, theta_dot : ndarray
        Controller state: ``E(X, Xdot)`` [J], gain [N m], energy torque [N m], estimated rate
        [rad/s] (NaN on safe commands).
    status : str
        ``complete``, or why the simulation ended (fall, singularity).
    motor_work : float
        Net work of the motors on the springs [J] (module docstring; includes the work of a push
        when there is one).
    dissipated : float
        Work dissipated by damping and friction [J].
    """

    t: np.ndarray
    theta: np.ndarray
    energy: np.ndarray
    alpha: np.ndarray
    tau_theta: np.ndarray
    theta_dot: np.ndarray
    status: str
    motor_work: float
    dissipated: float

    @property
    def complete(self) -> bool:
        """Whether the run reached its end (no fall, no singularity)."""
        return self.status == 'complete'


_STATE_COLUMNS = ('energy', 'alpha', 'tau_theta', 'theta_dot')
"""Controller state fields a :class:`Trace` keeps, after ``t`` and the true ``theta``."""


def _parameters(config: str = 'softleg.yaml') -> tuple[dict[str, Any], dict[str, Any]]:
    path = config_file(config)
    return load_parameters(path, 'softleg_simulator'), load_parameters(path, 'softleg_controller')


def _setup(controller: Mapping[str, Any], damping_scale: float,
           simulator: Mapping[str, Any] | None, config: str) -> _Recorder:
    sim_params, ctrl_params = _parameters(config)
    sim_params.update(simulator or {})
    settings = settings_from_parameters(sim_params)
    effects = settings.effects
    effects = replace(effects, damping=effects.damping * damping_scale,
                      coulomb_friction=effects.coulomb_friction * damping_scale)
    sim = replace(settings, effects=effects).simulation()
    return _Recorder(sim, controller_from_parameters({**ctrl_params, **controller}),
                     settings.joint_names)


class _Recorder:
    """Runs the loop of a (simulation, controller) pair and keeps the arrays of a trace."""

    def __init__(self, sim: Simulation, controller: Controller,
                 joint_names: Sequence[str]) -> None:
        self.sim = sim
        self.controller = controller
        self.joint_names = tuple(joint_names)
        fields = controller.state_fields
        self._columns = [fields.index(name) for name in _STATE_COLUMNS]
        self.rows: list[tuple[float, ...]] = []
        self.status = 'complete'
        self.start_energy = sim.energy()
        self.start_dissipated = sim.dissipated_energy

    def advance(self, until: float, stop=None) -> bool:
        """Step until ``until`` [s] or ``stop(theta_prev, theta)``; False if the run ended."""
        sim, rows, columns = self.sim, self.rows, self._columns
        state_values = self.controller.state_values
        for step in lockstep(sim, self.controller, self.joint_names, until, answer_end=False):
            x1, x2 = step.state[:2]
            theta = 0.5 * (x1 + x2)
            values = state_values(step.output)
            rows.append((step.measurement.t_ns * 1e-9, theta, *(values[i] for i in columns)))
            if stop is not None and len(rows) > 1 and stop(rows[-2][1], theta):
                break
        if sim.termination is not None:
            self.status = str(sim.termination)
            return False
        return True

    def fork(self) -> _Recorder:
        """An independent copy of the loop at its current step (for several pushes)."""
        return copy.deepcopy(self)

    def trace(self) -> Trace:
        columns = np.array(self.rows, dtype=float).reshape(-1, 6).T
        t, theta, energy, alpha, tau_theta, theta_dot = columns
        dissipated = self.sim.dissipated_energy - self.start_dissipated
        return Trace(t, theta, energy, alpha, tau_theta, theta_dot, self.status,
                     self.sim.energy() - self.start_energy + dissipated, dissipated)


def closed_loop(controller: Mapping[str, Any], damping_scale: float = 1.0,
                duration: float = SWEEP_DURATION, simulator: Mapping[str, Any] | None = None,
                config: str = 'softleg.yaml') -> Trace:
    """Run the controller on the simulated leg without ROS and return the trace.

    Parameters
    ----------
    controller : mapping
        Controller parameters overriding the ``softleg_controller`` section of ``config``
        (``regulator``, ``alpha``, ``amplitude_target``, ...).
    damping_scale : float
        Factor on the profile's ``damping`` and ``coulomb_friction``.
    duration : float
        Simulated time [s].
    simulator : mapping, optional
        Simulator parameters overriding the ``softleg_simulator`` section (``rate``, ...).
    config : str
        Parameter file (``config/softleg.yaml``).
    """
    loop = _setup(controller, damping_scale, simulator, config)
    loop.advance(duration)
    return loop.trace()


# ----------------------------------------------------------------- metrics on arrays


def swing_energy(t: np.ndarray, theta: np.ndarray,
                 energy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean energy over each half cycle of ``theta`` (module docstring).

    Returns
    -------
    ends : ndarray
        End time of each half cycle [s].
    means : ndarray
        Mean of ``energy`` over it [J] (NaN samples left out).
    """
    hysteresis = 0.05 * float(np.max(np.abs(theta))) if theta.size else 0.0
    crossings, _ = zero_crossings(t, theta, hysteresis)
    bounds = np.searchsorted(t, crossings)
    ends, means = [], []
    for start, stop, end in zip(bounds[:-1], bounds[1:], crossings[1:], strict=True):
        chunk = energy[start:stop]
        chunk = chunk[np.isfinite(chunk)]
        if chunk.size:
            ends.append(end)
            means.append(float(np.mean(chunk)))
    return np.array(ends), np.array(means)


def band_entry_time(times: np.ndarray, values: np.ndarray, lower: float, upper: float) -> float:
    """First of ``times`` from which every later value is in ``[lower, upper]`` (NaN: never)."""
    inside = (values >= lower) & (values <= upper)
    if inside.size == 0 or not inside[-1]:
        return math.nan
    outside = np.flatnonzero(~inside)
    return float(times[outside[-1] + 1] if outside.size else times[0])


def sample_entry_time(t: np.ndarray, energy: np.ndarray, lower: float, upper: float) -> float:
    """:func:`band_entry_time` of the energy at every (finite) sample."""
    ok = np.isfinite(energy)
    return band_entry_time(t[ok], energy[ok], lower, upper)


def cycle_amplitudes(t: np.ndarray, theta: np.ndarray,
                     hysteresis: float) -> tuple[np.ndarray, np.ndarray]:
    """Half the peak-to-peak swing of each pair of consecutive half cycles.

    The mean of two consecutive half-cycle peaks of ``|theta|`` [rad] (one forward, one
    backward), at the time of the second: a swing that is not symmetric about ``theta = 0``
    gives a steady value.
    """
    peak_t, peaks = half_cycle_peaks(t, theta, hysteresis)
    return peak_t[1:], 0.5 * (peaks[1:] + peaks[:-1])


def recovery_time(t: np.ndarray, theta: np.ndarray, push_time: float, reference: float,
                  tolerance: float = AMPLITUDE_TOLERANCE) -> float:
    """Time [s] from ``push_time`` until the swing is back near ``reference`` [rad].

    That is, until the amplitudes of :func:`cycle_amplitudes` after the push stay within
    ``tolerance`` of it (module docstring); NaN if the last one is not.
    """
    after = t >= push_time
    times, amplitudes = cycle_amplitudes(t[after], theta[after], 0.05 * reference)
    if amplitudes.size == 0:
        return math.nan
    entry = band_entry_time(times, amplitudes, (1.0 - tolerance) * reference,
                            (1.0 + tolerance) * reference)
    return entry - push_time


def _steady(trace: Trace) -> np.ndarray:
    return (trace.t >= trace.t[-1] - STEADY_TIME) & np.isfinite(trace.energy)


# ----------------------------------------------------------------- studies


def dissipation_study(config: str = 'softleg.yaml', client: Any = None
                      ) -> tuple[list[dict[str, Any]], dict[tuple[float, str], Trace]]:
    """Every regulator of :data:`SWEEP_REGULATORS` at every scale of :data:`SWEEP_SCALES`.

    And the runs of :data:`SWEEP_EXTRA`; each run a task of ``client`` (a
    :mod:`dask.distributed` client, :func:`softleg_sim.tools.sweep.run_tasks`; serial in this
    process if None).

    Returns
    -------
    rows : list of dict
        One per run: the metrics of the module docstring.
    traces : dict
        ``(scale, label) -> Trace``.
    """
    _, ctrl = _parameters(config)
    lower, upper = float(ctrl['energy_lower']), float(ctrl['energy_upper'])
    rows, traces = [], {}
    runs = [(scale, label, params) for scale in SWEEP_SCALES
            for label, params in SWEEP_REGULATORS] + list(SWEEP_EXTRA)
    done = run_tasks(client, closed_loop, [(params, scale, SWEEP_DURATION, None, config)
                                           for scale, label, params in runs])
    for (scale, label, _), trace in zip(runs, done, strict=True):
        traces[scale, label] = trace
        ends, means = swing_energy(trace.t, trace.theta, trace.energy)
        steady = _steady(trace)
        alpha = np.abs(trace.alpha[steady])
        ok = np.isfinite(trace.tau_theta)
        rows.append({
            'scale': scale, 'regulator': label, 'status': trace.status,
            'band_entry_swing': band_entry_time(ends, means, lower, upper),
            'band_entry_sample': sample_entry_time(trace.t, trace.energy, lower, upper),
            'steady_energy': float(np.mean(trace.energy[steady])),
            'steady_energy_min': float(np.min(trace.energy[steady])),
            'steady_energy_max': float(np.max(trace.energy[steady])),
            'alpha_mean': float(np.mean(alpha)), 'alpha_max': float(np.max(alpha)),
            'alpha_peak_run': float(np.nanmax(np.abs(trace.alpha))),
            'amplitude': swing_metrics(trace.t, trace.theta).amplitude,
            'motor_work': trace.motor_work, 'dissipated': trace.dissipated,
            'action_work': injected_energy(trace.t[ok], trace.theta_dot[ok],
                                           trace.tau_theta[ok]),
        })
    return rows, traces


def amplitude_study(config: str = 'softleg.yaml', client: Any = None
                    ) -> tuple[list[dict[str, Any]], dict[float, Trace]]:
    """The adaptive law asked for each swing amplitude of :data:`AMPLITUDES`.

    Each run a task of ``client`` (as in :func:`dissipation_study`).
    """
    rows, traces = [], {}
    done = run_tasks(client, closed_loop, [
        ({'regulator': 'adaptive', 'amplitude_target': amplitude}, 1.0, SWEEP_DURATION, None,
         config) for amplitude in AMPLITUDES])
    for amplitude, trace in zip(AMPLITUDES, done, strict=True):
        traces[amplitude] = trace
        reached = swing_metrics(trace.t, trace.theta).amplitude
        steady = _steady(trace)
        rows.append({
            'target': amplitude, 'status': trace.status, 'amplitude': reached,
            'error': reached / amplitude - 1.0,
            'within_tolerance': abs(reached / amplitude - 1.0) <= AMPLITUDE_TOLERANCE,
            'steady_energy': float(np.mean(trace.energy[steady])),
            'alpha_mean': float(np.mean(np.abs(trace.alpha[steady]))),
        })
    return rows, traces


def _upward_crossing(previous: float, theta: float) -> bool:
    return previous < 0.0 <= theta


def _push(loop: _Recorder, force: float, push_time: float) -> Trace:
    forked = loop.fork()
    effects = replace(forked.sim.effects, push_force_x=force, push_time=push_time,
                      push_duration=PUSH_DURATION)
    forked.sim.set_effects(effects)
    forked.advance(push_time + PUSH_AFTER)
    return forked.trace()


def _push_regulator(label: str, params: Mapping[str, Any], config: str
                    ) -> tuple[list[dict[str, Any]], dict[float, Trace], float, float, float]:
    """The pushes of one regulator (a task of :func:`push_study`).

    Returns
    -------
    tuple
        Its rows, its traces by force, the largest force survived [N], the pre-push amplitude
        [rad] and the start of the push [s].
    """
    rows, traces = [], {}
    loop = _setup(params, 1.0, None, config)
    loop.advance(PUSH_TIME)
    loop.advance(PUSH_TIME + 10.0, _upward_crossing)
    push_time = loop.sim.time
    before = loop.trace()
    window = before.t >= push_time - PRE_PUSH_WINDOW
    _, amplitudes = cycle_amplitudes(before.t[window], before.theta[window],
                                     0.05 * float(np.max(np.abs(before.theta))))
    reference = float(np.median(amplitudes))
    survived, fatal = 0.0, math.inf
    for force in PUSH_FORCES:
        trace = _push(loop, force, push_time)
        traces[force] = trace
        after = trace.t >= push_time
        rows.append({
            'regulator': label, 'force': force, 'status': trace.status,
            'survived': trace.complete,
            'recovery_time': recovery_time(trace.t, trace.theta, push_time, reference)
            if trace.complete else math.nan,
            'peak_after': float(np.max(np.abs(trace.theta[after]))),
        })
        if trace.complete:
            survived = max(survived, force)
        else:
            fatal = min(fatal, force)
    largest = math.inf
    if math.isfinite(fatal):
        low, high = survived, fatal
        for _ in range(BISECTION_STEPS):
            middle = 0.5 * (low + high)
            low, high = (middle, high) if _push(loop, middle, push_time).complete \
                else (low, middle)
        largest = low
    return rows, traces, largest, reference, push_time


def push_study(config: str = 'softleg.yaml', client: Any = None
               ) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Pushes of :data:`PUSH_FORCES` on each of :data:`PUSH_REGULATORS` (hardware damping).

    Each regulator a task of ``client`` (as in :func:`dissipation_study`): its warm-up, the
    pushes forked from it and the bisection.

    Returns
    -------
    rows : list of dict
        One per regulator and force: survived, recovery time, peak swing after the push.
    extra : dict
        ``'largest'``: regulator -> largest force survived [N] (bisection);
        ``'pre_push'``: regulator -> pre-push amplitude [rad]; ``'push_times'``: regulator ->
        start of its push [s]; ``'traces'``: ``(label, force) -> Trace``.
    """
    rows, traces, largest, pre_push, push_times = [], {}, {}, {}, {}
    done = run_tasks(client, _push_regulator, [(label, params, config)
                                               for label, params in PUSH_REGULATORS])
    for (label, _), (its_rows, its_traces, its_largest, reference, push_time) in zip(
            PUSH_REGULATORS, done, strict=True):
        rows.extend(its_rows)
        traces.update({(label, force): trace for force, trace in its_traces.items()})
        largest[label], pre_push[label], push_times[label] = its_largest, reference, push_time
    return rows, {'largest': largest, 'pre_push': pre_push, 'push_times': push_times,
                  'traces': traces}


# ----------------------------------------------------------------- figures and report


def _plt():
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    return plt


_EVERY = slice(None, None, 10)
"""Samples plotted: every 10th (100 Hz), for small figures."""


def _figure_dissipation(traces: dict[tuple[float, str], Trace], path: Path,
                        band: tuple[float, float]) -> Path:
    plt = _plt()
    fig, axes = plt.subplots(len(SWEEP_SCALES) + 1, 1, sharex=True, figsize=(8, 10))
    for ax, scale in zip(axes, SWEEP_SCALES, strict=False):
        for label, _ in SWEEP_REGULATORS:
            trace = traces[scale, label]
            s = _EVERY
            ax.plot(trace.t[s], trace.energy[s], lw=0.6, label=label)
        ax.axhspan(*band, color='tab:green', alpha=0.12)
        ax.set_ylim(19.6, 22.6)
        ax.set_ylabel('E [J]')
        ax.set_title(f'damping x {scale:g}', fontsize='small')
    axes[0].legend(fontsize='small', ncol=3, loc='lower right')
    ax = axes[-1]
    for scale in SWEEP_SCALES:
        trace = traces[scale, 'adaptive']
        s = _EVERY
        ax.plot(trace.t[s], trace.alpha[s], lw=0.6, label=f'x {scale:g}')
    ax.set_ylabel('adaptive alpha [N m]')
    ax.set_xlabel('t [s]')
    ax.legend(fontsize='small', ncol=4)
    return _save(fig, path)


def _figure_amplitude(traces: dict[float, Trace], path: Path) -> Path:
    plt = _plt()
    fig, (ax_theta, ax_alpha) = plt.subplots(2, 1, sharex=True, figsize=(8, 5))
    for amplitude, trace in traces.items():
        s = _EVERY
        line, = ax_theta.plot(trace.t[s], trace.theta[s], lw=0.5,
                              label=f'target {amplitude:g} rad')
        for sign in (1, -1):
            ax_theta.axhline(sign * amplitude, color=line.get_color(), ls=':', lw=0.8)
        ax_alpha.plot(trace.t[s], trace.alpha[s], lw=0.6, color=line.get_color())
    ax_theta.set_ylabel('theta [rad]')
    ax_theta.legend(fontsize='small', ncol=3)
    ax_alpha.set_ylabel('alpha [N m]')
    ax_alpha.set_xlabel('t [s]')
    return _save(fig, path)


def _figure_push(traces: dict[tuple[str, float], Trace], push_times: Mapping[str, float],
                 force: float, path: Path) -> Path:
    plt = _plt()
    fig, axes = plt.subplots(len(PUSH_REGULATORS), 1, sharex=True, figsize=(8, 8))
    for ax, (label, _) in zip(axes, PUSH_REGULATORS, strict=True):
        trace = traces[label, force]
        window = trace.t >= PUSH_TIME - 5.0
        ax.axvline(push_times[label], color='k', ls=':', lw=0.8)
        ax.plot(trace.t[window], trace.theta[window], lw=0.6)
        ax.set_ylabel('theta [rad]')
        ax.set_title(f'{label}: push {force:g} N for {PUSH_DURATION:g} s (swing blue, alpha '
                     'red)', fontsize='small')
        ax_alpha = ax.twinx()
        ax_alpha.plot(trace.t[window], trace.alpha[window], color='tab:red', lw=0.5)
        ax_alpha.set_ylabel('alpha [N m]', color='tab:red', fontsize='small')
    axes[-1].set_xlabel('t [s]')
    return _save(fig, path)


def _save(fig, path: Path) -> Path:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    try:
        with replacing(path) as partial:
            fig.savefig(partial, dpi=80)
    finally:
        plt.close(fig)
    return path


def _fmt(value: Any, digits: int = 2) -> str:
    if isinstance(value, float):
        if math.isnan(value):
            return 'never'
        if math.isinf(value):
            return '> grid'
        return f'{value:.{digits}f}'
    return str(value)


REPORT_BEGIN = '<!-- softleg studies: begin (generated by softleg-experiment --study) -->'
REPORT_END = '<!-- softleg studies: end -->'


def report_section(results: Mapping[str, Any], figures: Mapping[str, str],
                   command: str) -> str:
    """The ``## Beyond the paper`` section of ``REPORT.md`` for the studies' results."""
    lines = [REPORT_BEGIN, '## Beyond the paper', '',
             f'Generated by `{command}` (headless closed loop, hardware profile, 1 kHz, from '
             'theta = 0.05 rad; definitions in `softleg_sim/tools/studies.py`).', '',
             'Adaptive regulator (`regulator: adaptive`): PI law on the energy error, '
             'u = clip(u_I + k_P e, -u_max, u_max), conditional integration, u_I in [0, u_max], '
             'tau_theta = u sign(theta_dot) in the window |theta| <= 0.1 rad; '
             'u_max = min(alpha_max, k max_displacement); defaults alpha_max = 10 N m, '
             'adaptation_kp = 2 N m/J, adaptation_ki = 1.5 N m/(J s). Convergence argument in '
             '`softleg_control/control/regulators.py`.', '']
    if 'dissipation' in results:
        lines += ['### Dissipation sweep', '',
                  'Damping (viscous and Coulomb) of the hardware profile scaled; '
                  f'{SWEEP_DURATION:g} s per run, steady state = last {STEADY_TIME:g} s. '
                  'Entry: time after which the swing energy (mean of E per half cycle) stays '
                  'in [21, 22] J; "samples": the same for E at every sample. Motor work: net '
                  'work of the motors on the springs over the run (energy balance); action '
                  'work: int theta_dot tau_theta dt.', '',
                  '| damping | regulator | entry [s] | entry, samples [s] | steady E [J] '
                  '| E min..max [J] | amplitude [rad] | abs(alpha) mean / max [N m] '
                  '| motor work [J] | action work [J] | dissipated [J] |',
                  '|---|---|---|---|---|---|---|---|---|---|---|']
        for row in results['dissipation']:
            lines.append(
                f"| x{row['scale']:g} | {row['regulator']} | {_fmt(row['band_entry_swing'], 1)} "
                f"| {_fmt(row['band_entry_sample'], 1)} | {_fmt(row['steady_energy'])} "
                f"| {_fmt(row['steady_energy_min'])}..{_fmt(row['steady_energy_max'])} "
                f"| {_fmt(row['amplitude'], 3)} "
                f"| {_fmt(row['alpha_mean'])} / {_fmt(row['alpha_max'])} "
                f"| {_fmt(row['motor_work'], 1)} | {_fmt(row['action_work'], 1)} "
                f"| {_fmt(row['dissipated'], 1)} |")
        lines += ['', f"![energy and alpha over time]({figures['dissipation']})", '']
    if 'amplitude' in results:
        lines += ['### Amplitude requests', '',
                  '`regulator: adaptive`, `amplitude_target` converted to the energy of the '
                  'exact normal mode; hardware damping; amplitude = median half-cycle peak of '
                  'the last third of the run.', '',
                  '| target [rad] | reached [rad] | error | within 5 % | steady E [J] '
                  '| abs(alpha) mean [N m] |', '|---|---|---|---|---|---|']
        for row in results['amplitude']:
            lines.append(
                f"| {row['target']:g} | {_fmt(row['amplitude'], 4)} | {row['error']:+.1%} "
                f"| {'yes' if row['within_tolerance'] else 'no'} "
                f"| {_fmt(row['steady_energy'])} | {_fmt(row['alpha_mean'])} |")
        lines += ['', f"![swing under amplitude requests]({figures['amplitude']})", '']
    if 'push' in results:
        push = results['push']
        lines += ['### Pushes', '',
                  f'Forward push on the body for {PUSH_DURATION:g} s at the first upward zero '
                  f'crossing of theta after {PUSH_TIME:g} s of oscillation (hardware damping). '
                  'Recovery: from the push until the swing (half the peak-to-peak of each cycle) '
                  'stays within 5 % of the pre-push swing.', '',
                  '| regulator | pre-push amplitude [rad] | '
                  + ' | '.join(f'{f:g} N' for f in PUSH_FORCES) + ' | largest survived [N] |',
                  '|---|---|' + '---|' * len(PUSH_FORCES) + '---|']
        for label, _ in PUSH_REGULATORS:
            cells = []
            for row in push['rows']:
                if row['regulator'] == label:
                    recovery = row['recovery_time']
                    cells.append('falls' if not row['survived'] else 'never'
                                 if math.isnan(recovery) else f'{recovery:.1f} s')
            lines.append(f"| {label} | {_fmt(push['pre_push'][label], 3)} | "
                         + ' | '.join(cells) + f" | {_fmt(push['largest'][label], 1)} |")
        lines += ['', 'Cells: recovery time ("never": not back within 5 % in '
                  f'{PUSH_AFTER:g} s; "falls": the run ended by a fall or the straightened '
                  'knee).', '', f"![recovery after a push]({figures['push']})", '']
    lines.append(REPORT_END)
    return '\n'.join(lines) + '\n'


def write_report(path: Path, section: str) -> None:
    """Put ``section`` into the Markdown file ``path``.

    The previously generated section is replaced, else ``section`` is appended; a missing file
    is created with a title.
    """
    text = path.read_text() if path.exists() else '# softleg report\n\n'
    if REPORT_BEGIN in text and REPORT_END in text:
        head, rest = text.split(REPORT_BEGIN, 1)
        tail = rest.split(REPORT_END, 1)[1].lstrip('\n')
        text = head + section + ('\n' + tail if tail else '')
    else:
        text = text.rstrip('\n') + '\n\n' + section
    write_text(path, text)


STUDIES = ('dissipation', 'amplitude', 'push')
"""Names accepted by ``--study`` (and ``all``)."""


def run_studies(names: Sequence[str], out: Path, report: Path | None = None,
                figures: Path | None = None, config: str = 'softleg.yaml',
                client: Any = None) -> int:
    """Run the studies ``names``; write ``OUT/studies.json``, the figures and the report section.

    Parameters
    ----------
    names : sequence of str
        Names of :data:`STUDIES`.
    out : Path
        Output directory (``studies.json``; the figures under ``out/figures`` unless
        ``figures`` is given).
    report : Path, optional
        Markdown file to put the ``## Beyond the paper`` section in.
    figures : Path, optional
        Directory of the figures (e.g. ``docs/figures``).
    client : distributed.Client, optional
        Engine of the runs (:func:`dissipation_study`); serial in this process if None.

    Returns
    -------
    int
        0 when every adaptive target of the issue is met, 1 otherwise.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    figure_dir = Path(figures) if figures is not None else out / 'figures'
    _, ctrl = _parameters(config)
    band = (float(ctrl['energy_lower']), float(ctrl['energy_upper']))
    results: dict[str, Any] = {}
    written: dict[str, Path] = {}
    ok = True
    start = time.perf_counter()
    if 'dissipation' in names:
        rows, traces = dissipation_study(config, client)
        results['dissipation'] = rows
        written['dissipation'] = _figure_dissipation(traces, figure_dir / 'adaptive_energy.png',
                                                     band)
        alpha_max = float(ctrl.get('alpha_max', 10.0))
        for row in rows:
            if row['regulator'] == 'adaptive':
                ok &= row['band_entry_swing'] <= 20.0 and row['alpha_peak_run'] <= alpha_max
        print(f'dissipation sweep done ({time.perf_counter() - start:.0f} s)', flush=True)
    if 'amplitude' in names:
        rows, traces = amplitude_study(config, client)
        results['amplitude'] = rows
        written['amplitude'] = _figure_amplitude(traces, figure_dir / 'adaptive_amplitude.png')
        ok &= all(row['within_tolerance'] for row in rows)
        print(f'amplitude requests done ({time.perf_counter() - start:.0f} s)', flush=True)
    if 'push' in names:
        rows, extra = push_study(config, client)
        results['push'] = {key: extra[key] for key in ('largest', 'pre_push', 'push_times')}
        results['push']['rows'] = rows
        shown = PUSH_FORCES[len(PUSH_FORCES) // 2]
        written['push'] = _figure_push(extra['traces'], extra['push_times'], shown,
                                       figure_dir / 'push_recovery.png')
        print(f'pushes done ({time.perf_counter() - start:.0f} s)', flush=True)
    results['wall_time'] = time.perf_counter() - start
    write_text(out / 'studies.json', json.dumps(results, indent=2, default=str) + '\n')
    print(f'wrote {out / "studies.json"}; figures: {[str(p) for p in written.values()]}')
    studies = 'all' if tuple(names) == tuple(STUDIES) else ' '.join(names)   # as typed
    command = f'softleg-experiment --study {studies} --out {out}'
    if report is not None:
        command += f' --report {report}'
    if figures is not None:
        command += f' --figure-dir {figures}'
    section = report_section(results, {k: str(p) for k, p in written.items()}, command)
    print('\n'.join(line for line in section.splitlines() if not line.startswith('<!--')))
    if report is not None:
        report = Path(report)
        relative = {k: _relative(p, report.parent) for k, p in written.items()}
        write_report(report, report_section(results, relative, command))
        print(f'wrote the "Beyond the paper" section of {report}')
    return 0 if ok else 1


def _relative(path: Path, base: Path) -> str:
    try:
        return str(path.resolve().relative_to(base.resolve()))
    except ValueError:
        return str(path)

