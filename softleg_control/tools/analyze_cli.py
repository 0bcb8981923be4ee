"""``softleg-analyze BAG...``: metrics, figures and controller replay of recorded runs (no ROS).

Examples::

    softleg-analyze runs/demo/alpha_0.5
    softleg-analyze runs/demo/alpha_* --json summary.json --figures runs/demo/figures
    softleg-analyze runs/demo/alpha_0.5 --replay
    softleg-analyze runs/realtime --diagnostics     # the nodes' deadline totals (/diagnostics)
    softleg-analyze runs/demo/alpha_0.5 --animate leg.gif --speed 0.5 --start 10 --length 4
    softleg-analyze runs/quadruped/heave/heave_0.01   # the quadruped's table (below)

A quadruped bag (its controller's ``robot: quadruped``) gets the quadruped's table,
:func:`~softleg_control.bags.quadruped_metrics.analyze_quadruped` on its ``/body/odometry`` and
``/feet/contacts``: the amplitude of the mode's dominant coordinate about the equilibrium (m or
rad), the period and the exact normal mode's, the model energy ``E(X)``, the true one (the model
at the ground-truth body state), the largest deviation of each other body coordinate from the
manifold, the other linear modes' share of the energy, the smallest foot normal force and the
slip; its JSON entry holds the same (``robot: quadruped``).

Exit status: 0; 1 if a bag cannot be read; 3 if ``--replay`` finds a command not reproduced.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from softleg_control.bags.analysis import analyze_bag
from softleg_control.bags.description_metrics import DescriptionMetrics
from softleg_control.bags.figures import write_figures
from softleg_control.bags.leg_metrics import RunMetrics
from softleg_control.bags.quadruped_metrics import QuadrupedMetrics
from softleg_control.bags.reading import load_body, load_diagnostics, load_run
from softleg_control.bags.replay import replay
from softleg_control.config import config_file, load_parameters
from softleg_control.control.controller import controller_from_parameters
from softleg_control.errors import RecordingError, SoftlegError
from softleg_control.tools.cli import command, progress
from softleg_control.tools.output import output_file, output_folder, write_text

__all__ = ['main', 'format_table', 'format_diagnostics']

_COLUMNS = (  # header, attribute, scale, format
    ('run', 'label', None, '{}'),
    ('amp [rad]', 'amplitude', 1.0, '{:.4f}'),
    ('period [s]', 'period', 1.0, '{:.4f}'),
    ('t90 [s]', 'transient_time', 1.0, '{:.2f}'),
    ('E(X) mean [J]', 'model_energy_mean', 1.0, '{:.3f}'),
    ('E(X) min [J]', 'model_energy_min', 1.0, '{:.3f}'),
    ('E(X) max [J]', 'model_energy_max', 1.0, '{:.3f}'),
    ('E true [J]', 'true_energy_mean', 1.0, '{:.3f}'),
    ('{c}-X rms [m{u}]', 'tracking_rms', 1e3, '{:.3f}'),
    ('{c}-X max [m{u}]', 'tracking_max', 1e3, '{:.3f}'),
    ('E in [J]', 'energy_injected', 1.0, '{:.3f}'),
)

PROG = 'softleg-analyze'


def _cell(value, scale, fmt: str) -> str:
    if isinstance(value, float):
        if not math.isfinite(value):
            return '-'
        value *= scale
    return fmt.format(value)


def _milli(value: float, unit: str) -> str:
    """``value`` [m or rad] in mm or mrad, with its unit."""
    return f'{1e3 * value:.3f} m{unit}' if math.isfinite(value) else '-'


def _per_name(values: dict[str, float], cell: Callable[[str, float], str]) -> str:
    return ', '.join(f'{name} {cell(name, value)}' for name, value in values.items())


_QUADRUPED_COLUMNS: tuple[tuple[str, Callable[[QuadrupedMetrics], str]], ...] = (
    ('run', lambda m: m.label),
    ('amp', lambda m: f'{_cell(m.amplitude, 1.0, "{:.5f}")} {m.unit}'),
    ('period [s]', lambda m: _cell(m.period, 1.0, '{:.4f}')),
    ('exact [s]', lambda m: _cell(m.exact_period, 1.0, '{:.4f}')),
    ('E(X) mean [J]', lambda m: _cell(m.model_energy_mean, 1.0, '{:.3f}')),
    ('E(X) min [J]', lambda m: _cell(m.model_energy_min, 1.0, '{:.3f}')),
    ('E(X) max [J]', lambda m: _cell(m.model_energy_max, 1.0, '{:.3f}')),
    ('E true [J]', lambda m: _cell(m.true_energy_mean, 1.0, '{:.3f}')),
    ('off manifold (max)', lambda m: _per_name(
        m.deviations, lambda name, value: _milli(value, m.units[name]))),
    ('other modes [%]', lambda m: _per_name(
        m.contamination, lambda name, value: _cell(value, 100.0, '{:.2g}'))),
    ('min F_n [N]', lambda m: _cell(m.min_normal_force, 1.0, '{:.2f}')),
    ('slip [mm]', lambda m: _cell(m.slip, 1e3, '{:.3f}')),
)
"""The quadruped's table (:class:`QuadrupedMetrics`): header, cell of a run."""

_DESCRIPTION_COLUMNS: tuple[tuple[str, Callable[[DescriptionMetrics], str]], ...] = (
    ('run', lambda m: m.label),
    ('amp', lambda m: f'{_cell(m.amplitude_reached, 1.0, "{:.5f}")} {m.unit}'),
    ('period [s]', lambda m: _cell(m.period, 1.0, '{:.4f}')),
    ('exact [s]', lambda m: _cell(m.period_exact, 1.0, '{:.4f}')),
    ('E(X) mean [J]', lambda m: _cell(m.model_energy_mean, 1.0, '{:.4f}')),
    ('E [J]', lambda m: _cell(m.energy, 1.0, '{:.4f}')),
    ('E exact [J]', lambda m: _cell(m.energy_exact, 1.0, '{:.4f}')),
    ('off manifold (max)', lambda m: _per_name(
        m.deviations, lambda name, value: _milli(value, m.units[name]))),
    ('other modes [%]', lambda m: _per_name(
        m.contamination, lambda name, value: _cell(value, 100.0, '{:.2g}'))),
)
"""A robot description's table (:class:`DescriptionMetrics`): header, cell of a run."""


def format_table(metrics: Sequence[RunMetrics] | Sequence[QuadrupedMetrics]
                 | Sequence[DescriptionMetrics],
                 extra: Sequence[Sequence[str]] = (),
                 extra_header: Sequence[str] = ()) -> str:
    """A plain-text table of ``metrics``, one row per run (``-``: not available).

    The leg's columns for :class:`RunMetrics`, the quadruped's for :class:`QuadrupedMetrics`,
    a description's for :class:`DescriptionMetrics` (one kind per table).
    """
    first = metrics[0] if metrics else None
    columns = {QuadrupedMetrics: _QUADRUPED_COLUMNS,
               DescriptionMetrics: _DESCRIPTION_COLUMNS}.get(type(first))
    if columns is not None:
        header = [name for name, _ in columns] + list(extra_header)
        rows = [[cell(m) for _, cell in columns] for m in metrics]
    else:
        tracked = {'c': first.tracking_coordinate, 'u': first.tracking_unit} if first else {
            'c': 'q', 'u': ''}
        header = [c[0].format(**tracked) for c in _COLUMNS] + list(extra_header)
        rows = [[_cell(getattr(m, attr), scale, fmt) for _, attr, scale, fmt in _COLUMNS]
                for m in metrics]
    if extra:
        rows = [row + list(more) for row, more in zip(rows, extra, strict=True)]
    widths = [max(len(str(x)) for x in column) for column in zip(header, *rows, strict=True)]
    lines = ['  '.join(h.rjust(w) for h, w in zip(header, widths, strict=True))]
    lines += ['  '.join(c.rjust(w) for c, w in zip(row, widths, strict=True)) for row in rows]
    return '\n'.join(lines)


def format_diagnostics(labels: Sequence[str],
                       statuses: Sequence[dict[str, list[tuple[int, dict[str, str]]]]]) -> str:
    """Each node's last ``/diagnostics`` status: one table per node, a key a row, a run a column.

    ``statuses`` as :func:`load_diagnostics` returns them, one per run (``-``: not in that run).
    """
    names = list(dict.fromkeys(name for runs in statuses for name in runs))
    if not names:
        return 'no /diagnostics in these bags'
    blocks = []
    for name in names:
        last = [runs[name][-1][1] if name in runs else {} for runs in statuses]
        keys = list(dict.fromkeys(key for values in last for key in values))
        rows = [[name, *labels]] + [[key, *(values.get(key, '-') for values in last)]
                                    for key in keys]
        widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
        blocks.append('\n'.join(
            '  '.join(cell.ljust(w) if i == 0 else cell.rjust(w)
                      for i, (cell, w) in enumerate(zip(row, widths, strict=True)))
            for row in rows))
    return '\n\n'.join(blocks)


def bag_paths(paths: Sequence[Path]) -> list[Path]:
    """The bags of the command line.

    A bag's ``metadata.yaml`` or ``.mcap`` stands for its folder, a folder of bags (a sweep's
    ``OUT``) for every bag in it, sorted.

    Raises
    ------
    RecordingError
        If a path is neither a bag, a file of one, nor a folder holding bags.
    """
    bags = []
    for path in paths:
        if path.is_file() and (path.name == 'metadata.yaml' or path.suffix == '.mcap'):
            bags.append(path.parent)
        elif path.is_dir() and not (path / 'metadata.yaml').exists():
            inner = sorted(p for p in path.iterdir() if (p / 'metadata.yaml').exists())
            if not inner:
                raise RecordingError(f'{str(path)!r} is not a bag (no metadata.yaml) and holds '
                                     'none: give bag folders such as runs/demo/alpha_0.5')
            bags += inner
        else:
            bags.append(path)
    return bags


def _controller_factory(params_file: str | None, run):
    """The replay's controller from ``--params-file`` (None: the run's stored parameters).

    ``--replay`` does not need ``--params-file``: a bag without stored controller parameters
    (recorded by hand) is replayed with the config's, and a note says so, since a mismatch
    may then be the parameters'.
    """
    if params_file is None:
        if 'controller' not in run.parameters:
            print(f'softleg-analyze: note: {run.name} stores no controller parameters '
                  f'(recorded by hand?): replayed with the config\'s ({config_file()}); '
                  '--params-file FILE gives the ones the controller ran with',
                  file=sys.stderr)
        return None
    params = load_parameters(config_file(params_file), 'softleg_controller')
    params.setdefault('joint_names', list(run.joint_names))
    return lambda: controller_from_parameters(params)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=PROG, description='Metrics, figures and replay of softleg bags.')
    parser.add_argument('bags', nargs='+', type=Path, metavar='BAG',
                        help='bag directories (metadata.yaml + .mcap)')
    parser.add_argument('--json', metavar='FILE',
                        help="write the metrics as JSON to FILE ('-': standard output)")
    parser.add_argument('--figures', metavar='DIR', type=Path,
                        help='write the PNG figures into DIR')
    parser.add_argument('--replay', action='store_true',
                        help='re-run the controller core on the recorded joint states and '
                             'compare its commands with the recorded ones')
    parser.add_argument('--diagnostics', action='store_true',
                        help="report each node's last /diagnostics status (its deadline totals: "
                             'fresh, late, missing commands, command age, wall lag, ...)')
    parser.add_argument('--params-file', metavar='FILE', default=None,
                        help='--replay: the controller\'s parameter file for bags that '
                             'store none (recorded by hand; default: the config\'s)')
    parser.add_argument('--joint-names', nargs='+', default=None, metavar='NAME',
                        help="the model's joints in the joint states, in its order (default: "
                             "every joint of the joint states, in theirs)")
    animation = parser.add_argument_group(
        'animation (softleg_control/bags/animation.py: the leg, springs, manifold ghost, '
        'energy bar; the quadruped at its /body/odometry pose, legs, manifold body)')
    animation.add_argument('--animate', metavar='FILE', type=Path,
                           help='draw the one BAG into FILE: .gif (Pillow) or .mp4 (needs '
                                'ffmpeg on PATH)')
    animation.add_argument('--speed', type=float, default=1.0,
                           help='simulated seconds per playback second (default 1: real time)')
    animation.add_argument('--fps', type=float, default=15.0,
                           help='frames per second of FILE (default 15)')
    animation.add_argument('--start', type=float, default=0.0,
                           help='simulated time of the first frame [s] (default 0)')
    animation.add_argument('--length', type=float, default=None,
                           help='simulated time shown [s] (default: to the end of the run)')
    return parser


@command
def main(argv: Sequence[str] | None = None) -> int:
    """Console script ``softleg-analyze``."""
    args = _parser().parse_args(argv)
    try:
        paths = bag_paths(args.bags)
        progress(PROG, f'reading and analysing {len(paths)} bag{"s" * (len(paths) != 1)}')
        runs = [load_run(path, joint_names=args.joint_names) for path in paths]
        metrics = [analyze_bag(path, run) for path, run in zip(paths, runs, strict=True)]
        if args.replay:
            progress(PROG, 'replaying the controller on the recorded states')
        replays = [replay(run, _controller_factory(args.params_file, run))
                   for run in runs] if args.replay else []
        statuses = [load_diagnostics(path) for path in args.bags] if args.diagnostics else []
        if args.figures:
            progress(PROG, f'drawing the figures into {args.figures}')
        figures = write_figures(runs, output_folder(args.figures)) if args.figures else []
        if args.animate is not None:
            from softleg_control.bags.animation import animate, scene_class

            if len(runs) != 1:
                raise RecordingError(f'--animate draws one bag, got {len(runs)}')
            movie = animate(runs[0], output_file(args.animate), speed=args.speed,
                            fps=args.fps, start=args.start, duration=args.length,
                            body=load_body(paths[0]) if scene_class(runs[0]).needs_body
                            else None)
            print(f'wrote {movie.path}: {movie.frames} frames at {movie.fps:g} fps '
                  f'(x{movie.speed:g}), {movie.size / 1024:.0f} KiB in '
                  f'{movie.render_time:.1f} s', file=sys.stderr)
    except SoftlegError as err:
        print(f'softleg-analyze: error: {err}', file=sys.stderr)
        return 1
    report = [m.to_dict() for m in metrics]
    extra, extra_header = [], []
    if replays:
        extra_header = ['replay max |dd| [rad]', 'reproduced']
        for item, result in zip(report, replays, strict=True):
            item['replay'] = {'steps': result.steps, 'compared': result.compared,
                              'reference': result.reference,
                              'max_abs_difference': result.max_abs_difference,
                              'reproduced': result.reproduced, 'tolerance': result.tolerance}
            extra.append([f'{result.max_abs_difference:.3g}',
                          'yes' if result.reproduced else 'NO'])
    for item, runs in zip(report, statuses, strict=False):
        item['diagnostics'] = {name: samples[-1][1] for name, samples in runs.items()}
    if args.json != '-':
        kinds = [[i for i, m in enumerate(metrics) if isinstance(m, kind)]
                 for kind in (RunMetrics, QuadrupedMetrics, DescriptionMetrics)]
        print('\n\n'.join(format_table([metrics[i] for i in rows],
                                        [extra[i] for i in rows] if extra else (), extra_header)
                           for rows in kinds if rows))
        if statuses:
            print()
            print(format_diagnostics([m.label for m in metrics], statuses))
        for path in figures:
            print(f'wrote {path}')
    if args.json:
        text = json.dumps(report, indent=2)
        if args.json == '-':
            print(text)
        else:
            try:
                write_text(args.json, text + '\n')
            except SoftlegError as err:
                print(f'softleg-analyze: error: --json {err}', file=sys.stderr)
                return 1
            print(f'wrote {args.json}')
    if replays and not all(r.reproduced for r in replays):
        return 3
    return 0


if __name__ == '__main__':
    sys.exit(main())
