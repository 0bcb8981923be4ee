r"""REPORT.md section "The spatial soft quadruped": three body modes held on MuJoCo (make report).

Runs ``softleg-experiment --robot-description robots/spatial_quadruped.urdf --mode N
--amplitude A`` (headless, from rest at the equilibrium) for each of :data:`MODES`, with the
robot's run settings :data:`SETTINGS`, and reads each run's ``summary.json`` (the experiment's
own metrics, :func:`~softleg_control.bags.description_metrics.analyze_description`: amplitude
reached over the last third, period against the exact normal mode's, distance from the
manifold, the feet's smallest normal force and largest drift over the whole run). Then one run
of :data:`PUSH_MODE` pushed mid-run (:data:`PUSH`: a horizontal impulse on the body), read from
its bag: the distance from the manifold before and after the push, the time it takes to come
back, and the turning points before and after.

The section is written between ``<!-- spatial:begin -->`` and ``<!-- spatial:end -->`` (other
sections kept); ``--figures`` gets the animation of the pushed run around the push
(:func:`~softleg_control.bags.animation.animate`, a GIF) and a still strip over one period of
the first mode's held oscillation.

Usage::

    python -m report.spatial_report --out runs/spatial --report REPORT.md \
        --figures docs/figures/spatial
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from report import section_parser
from report.paper_report import write_section
from report.tentacle_report import summary_metrics
from softleg_control.bags.animation import AnimationResult, animate, still_strip
from softleg_control.bags.description_metrics import DescriptionMetrics
from softleg_control.bags.reading import Run, load_run
from softleg_control.bags.runs import controller_parameters, run_model, state_series
from softleg_control.bags.signals import turning_points
from softleg_control.errors import SoftlegError
from softleg_control.tools.cli import command

__all__ = ['BEGIN', 'END', 'ROBOT', 'MODES', 'SETTINGS', 'BACK', 'Recovery', 'recovery',
           'run_mode',
           'section', 'main']

BEGIN = '<!-- spatial:begin -->'
END = '<!-- spatial:end -->'

ROBOT = Path('robots/spatial_quadruped.urdf')
"""The shipped spatial quadruped (relative to the repository, as ``make report`` runs)."""

MODES = ((4, 0.003, 6.0), (5, 0.02, 6.0), (6, 0.02, 6.0), (2, 0.003, 15.0), (3, 0.02, 6.0),
         (1, 0.003, 15.0))
"""``(mode, amplitude, duration [s])`` of each held run from rest: heave 3 mm, pitch 0.02 rad,
roll 0.02 rad, sway 3 mm, yaw 0.02 rad, surge 3 mm (modes by ascending linear frequency:
1 surge, 2 sway, 3 yaw, 4 heave, 5 pitch, 6 roll). The metrics' steady state is each run's
last third. Sway and surge, the slowest (0.59 and 0.70 s), run 15 s: their energy loop
``s^2 + c k_P s + c k_I`` with ``c ~ (2/pi) omega A = 0.02 m/s`` has a 9 s pole, and over
4-6 s of a 6 s run sway is still 6 % high."""

SETTINGS = ('controller.velocity_cutoff_hz=300.0',)
"""The robot's run settings on top of ``config/description.yaml`` (``--set``): the velocity
filter's cutoff above its fast modes (roll at 77 rad/s: the 50 Hz filter's lag shortens the
periods; measured at 4 s: pitch -2.27 % at 50 Hz, -0.47 % at 300 Hz; heave -0.35 % and
-0.11 %). The adaptive law's gains for its small mode energies (tens of mJ) are the floating
model's own (:data:`~softleg_control.models.description.model.FLOATING_ADAPTATION`)."""

PUSH_MODE = (4, 0.003)
"""The pushed run's mode and amplitude."""

PUSH = {'push_force_x': 20.0, 'push_time': 4.0, 'push_duration': 0.01}
"""The push [N, s, s] on the body (world x, along the body): 0.2 N s mid-run."""

PUSH_DURATION = 8.0
"""Simulated time of the pushed run [s]."""

MOVIE = (3.5, 1.5, 10.0)
"""The animation: start [s], length [s] of simulated time, frames per second (real time)."""

STRIP_FRAMES = 5
"""Frames of the strip, over one period of the held oscillation."""

SIZE = (4.8, 3.2)
"""Figure size of a frame [inch]."""

HEADER = ('| mode | target | amplitude reached (last third) | period / exact | off the manifold '
          '| smallest normal force | largest foot drift |')
"""The held runs' table header."""

NAMES = {1: 'surge', 2: 'sway', 3: 'yaw', 4: 'heave', 5: 'pitch', 6: 'roll'}
"""The body modes by index, named by their shapes (``test/test_spatial_quadruped.py``)."""


@dataclass(frozen=True)
class Recovery:
    """A pushed run about its push (the modal coordinate's unit; distances [m or rad]).

    Attributes
    ----------
    before, final : float
        The median turning point over the second before the push and over the last second.
    largest : float
        The largest turning point after the push.
    distance_before : float
        The largest distance from the manifold over the second before the push: the non-modal
        coordinates' ``|q_i - X_i|`` in the controller's state.
    distance_peak, peak_time : float
        Its largest value after the push and when, from the push's start [s].
    back_after : float
        Time from the push's start until the distance stays below :data:`BACK` of its peak
        for good [s] (NaN: not by the run's end).
    """

    before: float
    final: float
    largest: float
    distance_before: float
    distance_peak: float
    peak_time: float
    back_after: float


BACK = 0.01
"""The share of its peak below which the distance from the manifold is back."""


def recovery(run: Run, push_time: float) -> Recovery:
    """The :class:`Recovery` of a pushed run's bag (its controller's mode)."""
    model = run_model(run)
    params = controller_parameters(run)
    m = model.mode(params.get('mode') or None).modal
    u = state_series(run, model, m).q[m] - model.equilibrium()[m]
    times, peaks = turning_points(run.t, u)
    t, end = run.t, float(run.t[-1])
    others = [c for i, c in enumerate(model.coordinates) if i != m]
    distance = np.max([np.abs(run.state[c] - run.state[f'X_{c}']) for c in others], axis=0)
    after = t >= push_time
    peak = int(np.argmax(np.where(after, distance, -np.inf)))
    above = np.flatnonzero(after & (distance > BACK * distance[peak]))
    back = math.nan if above[-1] == t.size - 1 else float(t[above[-1] + 1] - push_time)
    return Recovery(before=float(np.median(peaks[(times > push_time - 1.0)
                                                  & (times < push_time)])),
                    final=float(np.median(peaks[times > end - 1.0])),
                    largest=float(peaks[times >= push_time].max()),
                    distance_before=float(distance[(t > push_time - 1.0) & ~after].max()),
                    distance_peak=float(distance[peak]),
                    peak_time=float(t[peak] - push_time), back_after=back)


def run_mode(robot: Path, out: Path, mode: int, amplitude: float, duration: float,
             extra: Sequence[str] = ()) -> Path:
    """Run the experiment on ``robot``'s ``mode`` at ``amplitude``; returns the bag directory.

    Raises
    ------
    SoftlegError
        If the experiment fails.
    """
    from softleg_sim.tools.experiment_cli import main as experiment

    argv = ['--robot-description', str(robot), '--mode', str(mode), '--amplitude',
            f'{amplitude:g}', '--duration', f'{duration:g}', '--backend', 'headless',
            '--out', str(out), '--overwrite', '--no-figures']
    for setting in (*SETTINGS, *extra):
        argv += ['--set', setting]
    if experiment(argv) != 0:
        raise SoftlegError(f'softleg-experiment of {str(robot)!r} mode {mode} failed')
    return out / f'{mode}_{amplitude:g}'


def _relative(path: Path, report_dir: Path) -> str:
    return Path(os.path.relpath(path, report_dir)).as_posix()


def _row(m: DescriptionMetrics) -> str:
    unit = m.unit
    reached = 100 * (m.amplitude_reached / m.target - 1)
    return (f'| {m.mode} {NAMES.get(m.mode, "")} | {m.target:g} {unit} | '
            f'{m.amplitude_reached:.5g} {unit} ({reached:+.2f} %) '
            f'| {m.period:.5f} s / {m.period_exact:.5f} s '
            f'({100 * (m.period / m.period_exact - 1):+.2f} %) | '
            f'{1e3 * m.manifold_distance:.3f} m{unit} | {m.min_normal_force:.2f} N | '
            f'{1e3 * m.slip:.3f} mm |')


def _held(m: DescriptionMetrics) -> bool:
    return (abs(m.amplitude_reached / m.target - 1.0) <= 0.05
            and abs(m.period / m.period_exact - 1.0) <= 0.02 and m.min_normal_force > 0.0
            and m.slip < 1e-3)


def section(held: Sequence[DescriptionMetrics], pushed: DescriptionMetrics, rise: Recovery,
            robot: Path, movie: AnimationResult | None, strip: Path | None, strip_times,
            report_dir: Path) -> str:
    """The Markdown of the section (figure paths relative to ``report_dir``)."""
    rows = '\n'.join(_row(m) for m in held)
    verdict = ', '.join(f'{NAMES.get(m.mode, m.mode)} {"held" if _held(m) else "**missed**"}'
                        for m in held)
    settings = ' '.join(f'--set {s}' for s in SETTINGS)
    durations = ', '.join(f'{NAMES[m.mode]} {m.duration:.0f} s' for m in held)
    push = ' '.join(f'--set simulator.effects.{k}={v:g}' for k, v in PUSH.items())
    impulse = PUSH['push_force_x'] * PUSH['push_duration']
    figures = ''
    if strip is not None:
        times = ', '.join(f'{t:.3f}' for t in strip_times)
        figures += (f'![the spatial quadruped over one period of the held {NAMES[held[0].mode]}]'
                    f'({_relative(strip, report_dir)})\n\nFrames at t = {times} s (one period '
                    f'of the held {NAMES[held[0].mode]}), left to right.\n\n')
    if movie is not None:
        figures += (f'**[The animation]({_relative(movie.path, report_dir)})**: the pushed '
                    f'{NAMES[pushed.mode]}, t = {MOVIE[0]:g} to {MOVIE[0] + MOVIE[1]:g} s '
                    f'(the push at {PUSH["push_time"]:g} s), {movie.frames} frames at '
                    f'{movie.fps:g} fps, real time, {movie.size / 1024:.0f} KiB, rendered in '
                    f'{movie.render_time:.1f} s (`softleg-analyze BAG --animate FILE`: the '
                    'links from the description\'s frames).\n')
    return f"""## The spatial soft quadruped

The eBert-like spatial quadruped of `softleg-urdf --robot spatial_quadruped`, shipped as
`{robot.as_posix()}`: a 2.5 kg box body on four legs of three series-elastic joints each (hip
abduction 13 N m/rad, hip flexion and knee 6.5 N m/rad; 12 springs), its feet standing on a
MuJoCo floor (the description's `<softleg:floor>`: friction 1, contact impedance 0.99). The
model pins the feet (six base coordinates, the legs by inverse kinematics); the plant does not.
Body modes by ascending linear frequency: 1 surge, 2 sway, 3 yaw, 4 heave, 5 pitch, 6 roll
(`test/test_spatial_quadruped.py` checks them against an independent model). Each row is one run
from rest at the equilibrium, headless ({durations}), the adaptive law on the exact
normal mode's energy at the target (the floating model's gains, 50 N/J and 5 N/(J s)), by

    softleg-experiment --robot-description {robot.as_posix()} --mode N --amplitude A \\
        --backend headless --duration T {settings}

{HEADER}
| --- | --- | --- | --- | --- | --- | --- |
{rows}

Targets (issue 20): amplitude within 5 %, period within 2 % of the exact normal mode's, every
normal force > 0 over the whole run, feet within 1 mm: {verdict}.

Push recovery: the {NAMES[pushed.mode]} at {pushed.target:g} {pushed.unit}, pushed along x by
{PUSH['push_force_x']:g} N for {1e3 * PUSH['push_duration']:g} ms ({impulse:g} N s) at
t = {PUSH['push_time']:g} s of {pushed.duration:g} s, otherwise as above (`{push}`). The push
throws the body off the manifold (the surge it excites; the non-modal coordinates' largest
`|q_i - X_i|` in the controller's state): {1e3 * rise.distance_before:.2g} m{pushed.unit} in
the second before, {1e3 * rise.distance_peak:.3f} m{pushed.unit} at its peak
{1e3 * rise.peak_time:.0f} ms after the push, back below {100 * BACK:g} % of that peak
{rise.back_after:.2f} s after the push and for good. The {NAMES[pushed.mode]}'s turning points:
{rise.before:.5g} {pushed.unit} before, at most {rise.largest:.5g} after, {rise.final:.5g}
{pushed.unit} over the last second. The feet over the pushed run: normal force
>= {pushed.min_normal_force:.2f} N, drift {1e3 * pushed.slip:.3f} mm.

Surge's exact normal mode converges only at the shooting integration's rounding floor: its
start orbit's residual stalls at ~1e-12 m/s after two Newton steps while the steps, that noise
through an ill-conditioned direction, stay above 1e-12 (`_Shooter.floor`).

{figures}"""


@command
def main(argv: Sequence[str] | None = None) -> int:
    """Run the spatial quadruped, write the section and its figures; returns the exit status."""
    parser = section_parser('spatial', __doc__,
                            reuse='analyse the bags already in --out instead of running again')
    parser.add_argument('--robot', type=Path, default=ROBOT, help='the quadruped description')
    parser.add_argument('--no-figures', action='store_true', help='the section alone')
    args = parser.parse_args(argv)
    push_settings = [f'simulator.effects.{k}={v:g}' for k, v in PUSH.items()]
    try:
        bags = []
        for mode, amplitude, duration in MODES:
            out = args.out / NAMES[mode]
            bags.append(out / f'{mode}_{amplitude:g}' if args.reuse else
                        run_mode(args.robot, out, mode, amplitude, duration))
        out = args.out / 'push'
        pushed_bag = (out / f'{PUSH_MODE[0]}_{PUSH_MODE[1]:g}' if args.reuse else
                      run_mode(args.robot, out, *PUSH_MODE, PUSH_DURATION, push_settings))
        held = [summary_metrics(bag) for bag in bags]
        pushed = summary_metrics(pushed_bag)
        pushed_run = load_run(pushed_bag)
        rise = recovery(pushed_run, PUSH['push_time'])
        movie = strip = None
        times = []
        if not args.no_figures:
            figures = args.report.parent / args.figures
            start, length, fps = MOVIE
            movie = animate(pushed_run, figures / 'spatial_push.gif', fps=fps, start=start,
                            duration=length, size=SIZE)
            first = load_run(bags[0])
            last = float(first.t[-1]) - held[0].period
            times = last + held[0].period * np.arange(STRIP_FRAMES) / STRIP_FRAMES
            strip = still_strip(first, figures / 'spatial_strip.png', times, size=SIZE)
        write_section(args.report, BEGIN, END, section(held, pushed, rise, args.robot, movie,
                                                       strip, times, args.report.parent))
    except (SoftlegError, OSError) as err:
        print(f'spatial_report: error: {err}', file=sys.stderr)
        return 1
    for m in held:
        print(f'spatial {NAMES[m.mode]}: amplitude {m.amplitude_reached:.5g} / {m.target:g}, '
              f'period {m.period:.5f} / {m.period_exact:.5f} s, normal force >= '
              f'{m.min_normal_force:.3f} N, drift {1e3 * m.slip:.3f} mm')
    print(f'spatial push: off the manifold by {rise.distance_peak:.3g} at its peak, back '
          f'below {100 * BACK:g} % of it after {rise.back_after:.2f} s')
    print(f'wrote {args.report} (spatial section)'
          + (f', {movie.path} ({movie.size / 1024:.0f} KiB) and {strip}' if movie else ''))
    return 0


if __name__ == '__main__':
    sys.exit(main())
