"""REPORT.md section "The soft tentacle": its first mode excited and held from rest (make report).

Runs ``softleg-experiment --robot-description robots/tentacle_5.urdf --mode 1 --amplitude A``
(headless, :data:`DURATION` s, :data:`AMPLITUDE` rad: the shipped five-link tentacle of
``softleg-urdf --tentacle 5``) and reads the bag and its ``summary.json``: the experiment's
own metrics (:func:`~softleg_control.bags.description_metrics.analyze_description`: amplitude
reached over the last third, period against the exact normal mode's, distance from the
manifold, energy against the exact orbit's) and, from the modal coordinate ``u = q_m - q*_m``
of the joint states, the approach (:func:`approach`):

- the seed: the run starts exactly at the equilibrium at rest, zero command; the first joint
  state that leaves it, its time and size (what starts the swing: the adaptive law pushes with
  ``sign(u_dot)``, so any motion at all, even round-off, is the gate crossed);
- ``t_90``: the first time ``u`` reaches 90 % of the target;
- the first turning point (the overshoot) and the time from which every turning point stays
  within :data:`BAND` of the target.

The section is written between ``<!-- tentacle:begin -->`` and ``<!-- tentacle:end -->``
(other sections kept); ``--figures`` gets the animation of the start from rest
(:func:`~softleg_control.bags.animation.animate`, a GIF of :data:`MOVIE_LENGTH` s at
:data:`MOVIE_FPS` fps) and a still strip over one period of the held swing.

Usage::

    python -m report.tentacle_report --out runs/tentacle --report REPORT.md \
        --figures docs/figures/tentacle
"""

from __future__ import annotations

import json
import math
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from report import section_parser
from report.paper_report import write_section
from softleg_control.bags.animation import AnimationResult, animate, still_strip
from softleg_control.bags.description_metrics import DescriptionMetrics
from softleg_control.bags.reading import Run, load_run
from softleg_control.bags.runs import controller_parameters, run_model, state_series
from softleg_control.bags.signals import turning_points
from softleg_control.errors import SoftlegError
from softleg_control.tools.cli import command

__all__ = ['BEGIN', 'END', 'ROBOT', 'Approach', 'approach', 'run_showcase', 'summary_metrics',
           'section', 'main']

BEGIN = '<!-- tentacle:begin -->'
END = '<!-- tentacle:end -->'

ROBOT = Path('robots/tentacle_5.urdf')
"""The shipped tentacle (relative to the repository, as ``make report`` runs)."""

AMPLITUDE = 0.1
"""Amplitude target of the first mode's modal coordinate [rad]."""

DURATION = 20.0
"""Simulated time [s]: the target is reached within the first two swings (about 2 s) and the
metrics' steady state is the last third (the final 6.7 s, seven periods)."""

BAND = 0.01
"""Relative band of the turning points the approach reports settled in."""

MOVIE_LENGTH = 4.0
"""Simulated time [s] of the animation, from t = 0 (the start from rest)."""

MOVIE_FPS = 10.0
"""Frames per second of the animation (real time)."""

STRIP_FRAMES = 5
"""Frames of the strip, over one period of the held swing."""

SIZE = (3.2, 4.0)
"""Figure size of a frame [inch]: portrait, the tentacle stands."""


@dataclass(frozen=True)
class Approach:
    """How the modal coordinate rose from rest to the target (times [s], sizes of its unit).

    Attributes
    ----------
    seed_time, seed_size : float
        The first joint state off the equilibrium: its time and largest ``|q - q*|``.
    reference_offset : float
        The controller's first manifold reference off the equilibrium at rest: the largest
        ``|X_k(0, 0) - q*_k|`` of its first finite state (NaN: none recorded).
    t_90 : float
        The first time ``u >= 0.9 target`` (NaN: never).
    first_peak : float
        The first positive turning point of ``u`` (NaN: none).
    settled_at : float
        The turning point from which every later one is within :data:`BAND` of the target
        (NaN: the last one is not).
    """

    seed_time: float
    seed_size: float
    reference_offset: float
    t_90: float
    first_peak: float
    settled_at: float


def approach(run: Run, band: float = BAND) -> Approach:
    """The :class:`Approach` of a description run's bag (its controller's mode and target).

    Raises
    ------
    SoftlegError
        If the run has no amplitude target (an energy-band run).
    """
    model = run_model(run)
    params = controller_parameters(run)
    target = float(params.get('amplitude_target', 0.0))
    if not target > 0.0:
        raise SoftlegError(f'{run.name!r}: no amplitude target (an energy-band run)')
    m = model.mode(params.get('mode') or None, params.get('modal_coordinate') or None).modal
    q = state_series(run, model, m).q - model.equilibrium()[:, None]
    offset = np.max(np.abs(q), axis=0)
    moved = np.flatnonzero(offset > 0.0)
    u = q[m]
    above = np.flatnonzero(u >= 0.9 * target)
    times, peaks = turning_points(run.t, u)
    outside = np.flatnonzero(np.abs(peaks / target - 1.0) > band)
    settled = (math.nan if not peaks.size or (outside.size and outside[-1] == peaks.size - 1)
               else float(times[outside[-1] + 1] if outside.size else times[0]))
    equilibrium = dict(zip(model.coordinates, model.equilibrium(), strict=True))
    references = np.array([run.state[f'X_{name}'] - value for name, value in equilibrium.items()
                           if f'X_{name}' in run.state])
    finite = np.flatnonzero(np.all(np.isfinite(references), axis=0)) if references.size \
        else np.empty(0, dtype=int)
    return Approach(
        seed_time=float(run.t[moved[0]]) if moved.size else math.nan,
        seed_size=float(offset[moved[0]]) if moved.size else 0.0,
        reference_offset=(float(np.max(np.abs(references[:, finite[0]]))) if finite.size
                          else math.nan),
        t_90=float(run.t[above[0]]) if above.size else math.nan,
        first_peak=float(peaks[0]) if peaks.size else math.nan,
        settled_at=settled)


def run_showcase(robot: Path, out: Path, duration: float, amplitude: float,
                 backend: str = 'headless') -> Path:
    """Run the experiment on ``robot``'s first mode at ``amplitude``; returns the bag directory.

    Raises
    ------
    SoftlegError
        If the experiment fails.
    """
    from softleg_sim.tools.experiment_cli import main as experiment

    status = experiment(['--robot-description', str(robot), '--mode', '1', '--amplitude',
                         f'{amplitude:g}', '--duration', f'{duration:g}', '--backend', backend,
                         '--out', str(out), '--overwrite', '--no-figures'])
    if status != 0:
        raise SoftlegError(f'softleg-experiment of {str(robot)!r} failed (status {status})')
    return out / f'1_{amplitude:g}'


def summary_metrics(bag: Path) -> DescriptionMetrics:
    """The experiment's metrics of ``bag``, read from its folder's ``summary.json``.

    The experiment measured them when it ran (the exact normal mode is the costly part, tens of
    seconds for the tentacle): read, not measured again. ``null`` is NaN.

    Raises
    ------
    SoftlegError
        If the summary is missing, unreadable or has no run of that bag.
    """
    path = bag.parent / 'summary.json'
    try:
        runs = json.loads(path.read_text())['runs']
        (entry,) = [r for r in runs if r.get('name') == bag.name]
        values = {f.name: entry[f.name] for f in fields(DescriptionMetrics)}
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise SoftlegError(f'{str(path)!r}: no metrics of run {bag.name!r} ({err})') from err
    return DescriptionMetrics(**{name: math.nan if value is None else value
                                 for name, value in values.items()})


def _relative(path: Path, report_dir: Path) -> str:
    return Path(os.path.relpath(path, report_dir)).as_posix()


def section(metrics: DescriptionMetrics, rise: Approach, robot: Path, backend: str,
            movie: AnimationResult | None, strip: Path | None, strip_times, report_dir: Path
            ) -> str:
    """The Markdown of the section (figure paths relative to ``report_dir``)."""
    m, unit = metrics, metrics.unit
    rows = [
        ('amplitude reached (median turning point, last third)',
         f'{m.amplitude_reached:.5f} {unit}', f'{m.target:g} {unit}',
         f'{100 * (m.amplitude_reached / m.target - 1):+.2f} %'),
        ('period', f'{m.period:.4f} s', f'{m.period_exact:.4f} s',
         f'{100 * (m.period / m.period_exact - 1):+.2f} %'),
        ('energy E(q, q_dot) (mean, last third)', f'{m.energy:.5f} J',
         f'{m.energy_exact:.5f} J', f'{1e3 * (m.energy - m.energy_exact):+.3f} mJ'),
        ('largest distance from the manifold (last third)',
         f'{1e3 * m.manifold_distance:.3f} m{unit}', '', ''),
        ('time to 90 % of the target', f'{rise.t_90:.3f} s', '', ''),
        ('first turning point (overshoot)', f'{rise.first_peak:.5f} {unit}',
         f'{m.target:g} {unit}', f'{100 * (rise.first_peak / m.target - 1):+.2f} %'),
        (f'every turning point within {100 * BAND:g} % from', f'{rise.settled_at:.2f} s', '',
         ''),
    ]
    table = '\n'.join(f'| {a} | {b} | {c} | {d} |' for a, b, c, d in rows)
    others = ', '.join(f'{name} {1e3 * value:.3f} m{unit}'
                       for name, value in m.deviations.items())
    figures = ''
    if strip is not None:
        times = ', '.join(f'{t:.2f}' for t in strip_times)
        figures += (f'![the tentacle over one period of the held swing]'
                    f'({_relative(strip, report_dir)})\n\nFrames at t = {times} s (one period '
                    f'of the held swing), left to right.\n')
    if movie is not None:
        figures += (f'**[The animation]({_relative(movie.path, report_dir)})**: the start from '
                    f'rest, t = 0 to {MOVIE_LENGTH:g} s, {movie.frames} frames at '
                    f'{movie.fps:g} fps, real time, {movie.size / 1024:.0f} KiB, rendered in '
                    f'{movie.render_time:.1f} s by `softleg-analyze BAG --animate FILE '
                    f'--start 0 --length {MOVIE_LENGTH:g} --fps {movie.fps:g}` '
                    '(the links from the description\'s frames, side view).\n')
    return f"""## The soft tentacle

The five-link soft tentacle of `softleg-urdf --tentacle 5`, shipped as `{robot.as_posix()}`
(installed under `share/softleg/robots/`): five uniform links of 0.1 m and 0.05 kg standing
upright on series-elastic joints (softleg_control/description/tentacle.py). Its first mode
({m.coordinate} the modal coordinate) excited and held by the same controller as the leg's, the
adaptive law on the exact normal mode's energy at {m.target:g} {unit}, on MuJoCo ({backend},
{m.duration:g} s, `config/description.yaml`), by

    softleg-experiment --robot-description {robot.as_posix()} --mode 1 --amplitude {m.target:g} \\
        --backend {backend} --duration {m.duration:g}

| quantity | run | exact normal mode | difference |
| --- | --- | --- | --- |
{table}

Off the manifold, each non-modal joint's largest distance from the embedding over the last
third: {others}.
The exact values are the normal mode's of amplitude {m.target:g} {unit}
(`nnm_family`); the run's period is short of it by the velocity filter's lag
(`config/description.yaml`, `velocity_cutoff_hz`).

From rest: the run starts exactly at the equilibrium (every joint at 0, at rest, zero motor
command: a description run has no initial offset). The first joint state off it is at
t = {rise.seed_time:.3f} s, {rise.seed_size:.1e} {unit}: the embedding's fit leaves
`X(0, 0)` a round-off from the equilibrium ({rise.reference_offset:.1e} {unit} in the
controller's first state), the PD term commands it, and from that motion on the adaptive
law pushes with `sign({m.coordinate}_dot)` inside the gate (which contains the equilibrium).
No tiny offset is needed, but the start rests on that round-off: an embedding exact at the
origin, on a plant with no noise, would stay at rest.

{figures}
"""


@command
def main(argv: Sequence[str] | None = None) -> int:
    """Run the tentacle, write the section and its figures; returns the exit status."""
    parser = section_parser('tentacle', __doc__,
                            reuse='analyse the bag already in --out instead of running again')
    parser.add_argument('--robot', type=Path, default=ROBOT, help='the tentacle description')
    parser.add_argument('--duration', type=float, default=DURATION)
    parser.add_argument('--amplitude', type=float, default=AMPLITUDE)
    parser.add_argument('--backend', choices=('headless', 'ros'), default='headless')
    parser.add_argument('--no-figures', action='store_true', help='the section alone')
    args = parser.parse_args(argv)
    try:
        bag = (args.out / f'1_{args.amplitude:g}' if args.reuse
               else run_showcase(args.robot, args.out, args.duration, args.amplitude,
                                 args.backend))
        run = load_run(bag)
        metrics = summary_metrics(bag)
        rise = approach(run)
        movie = strip = None
        times = []
        if not args.no_figures:
            figures = args.report.parent / args.figures
            movie = animate(run, figures / 'tentacle.gif', fps=MOVIE_FPS, start=0.0,
                            duration=MOVIE_LENGTH, size=SIZE)
            last = float(run.t[-1]) - metrics.period
            times = last + metrics.period * np.arange(STRIP_FRAMES) / STRIP_FRAMES
            strip = still_strip(run, figures / 'tentacle_strip.png', times, size=SIZE)
        write_section(args.report, BEGIN, END, section(metrics, rise, args.robot, args.backend,
                                                       movie, strip, times, args.report.parent))
    except (SoftlegError, OSError) as err:
        print(f'tentacle_report: error: {err}', file=sys.stderr)
        return 1
    print(f'tentacle: amplitude {metrics.amplitude_reached:.5f} / {metrics.target:g}, period '
          f'{metrics.period:.4f} / {metrics.period_exact:.4f} s, t_90 {rise.t_90:.3f} s, '
          f'first peak {rise.first_peak:.5f}, settled {rise.settled_at:.2f} s')
    print(f'wrote {args.report} (tentacle section)'
          + (f', {movie.path} ({movie.size / 1024:.0f} KiB) and {strip}' if movie else ''))
    return 0


if __name__ == '__main__':
    sys.exit(main())
