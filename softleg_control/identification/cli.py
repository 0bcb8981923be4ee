"""``softleg-identify BAG [BAG ...] --out FILE [--report]``: a robot's parameters from its bags.

Each bag's joint angles and motor commands (``/joint_states``, the command topic; read without
ROS by :func:`~softleg_control.bags.reading.load_run`) go into the least-squares fit of
:mod:`softleg_control.identification.fit`. The prior, whose body mass, link length and
gravity are taken as known, is the controller's leg of ``--config`` (``config/softleg.yaml`` by
default).

The output is a ROS 2 parameter file the controller, the simulator and ``softleg-manifold`` take
as they are: the identified leg under ``/**`` (``leg.*``, every node), and under
``softleg_simulator`` the identified joint friction and motor lag as ``effects.*`` (with the
profile's extra links set to zero: the identified leg has them), so that ``softleg-experiment
--config FILE`` simulates the identified robot. ``--report`` prints the identified values
against the prior with their standard errors, the identified model's equilibrium and linear
frequencies, the fit's quality, and writes the figure of measured against predicted joint
accelerations (``--figure``, default beside ``--out``).

``--robot-description PRIOR.urdf [--springs FILE]`` identifies that robot instead
(:class:`~softleg_control.identification.description.DescriptionRegressor`: its links' mass
scales, springs, joints' damping and friction, the motor lag), the first link's mass taken as
known (``--link-mass KG``, the prior's by default); the output is the identified URDF
(:func:`~softleg_control.identification.description.identified_urdf`, springs included), which
``softleg-manifold`` and ``softleg-experiment`` take as ``--robot-description FILE``.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import yaml

from softleg_control.errors import SoftlegError
from softleg_control.identification.description import DescriptionRegressor
from softleg_control.identification.fit import (
    CUTOFF_HZ,
    Identification,
    LegRegressor,
    Recording,
    identify,
)
from softleg_control.models.leg import LegModel, LegParameters

__all__ = ['recording_of_bag', 'parameter_document', 'report_text', 'description_report',
           'write_figure', 'main']


def recording_of_bag(path: Path) -> Recording:
    """The :class:`Recording` of one bag: each joint state with the command then in force.

    A joint state at ``t_k`` takes the last command recorded at or before ``t_k`` (the one
    the lockstep loop holds over ``[t_k, t_{k+1})``); before the first command, the run's
    ``initial_command``.

    Raises
    ------
    RecordingError
        If the bag cannot be read.
    IdentificationError
        If it holds no commands or its samples are not uniformly spaced.
    """
    from softleg_control.bags.reading import load_run
    from softleg_control.errors import IdentificationError

    run = load_run(path)
    if run.command.shape[0] == 0:
        raise IdentificationError(f'bag {str(path)!r} holds no motor commands')
    initial = np.asarray(run.parameters.get('simulator', {}).get(
        'initial_command', [0.0] * run.command.shape[1]), dtype=float)
    index = np.searchsorted(run.command_t_ns, run.t_ns, side='right') - 1
    command = np.where((index >= 0)[:, None], run.command[np.maximum(index, 0)], initial)
    return Recording(run.name, (run.t_ns - run.t_ns[0]) * 1e-9, run.position, command, initial)


def parameter_document(result: Identification, sources: Sequence[str]) -> str:
    """The parameter file of ``result`` (module docstring), with a header naming ``sources``."""
    leg = result.identified
    values = result.values
    header = [
        f'# Identified by softleg-identify from {", ".join(sources)}.',
        f'# Fit: {result.duration:.1f} s, condition number {result.condition:.1f}, residual '
        f'rms {result.residual_rms:.4g} N m; body mass, link length and gravity from the prior.',
        f'# Per joint: stiffness {values["stiffness_1"]:.5g}, {values["stiffness_2"]:.5g} '
        f'N m/rad; spring rest offset {LegRegressor.spring_offset(values):.3g} rad (not in the '
        'model).',
    ]
    effects = {'damping': 0.5 * (values['damping_1'] + values['damping_2']),
               'coulomb_friction': 0.5 * (values['friction_1'] + values['friction_2']),
               'motor_time_constant': result.lag,
               'lower_link_mass': 0.0, 'lower_link_inertia': 0.0,
               'upper_link_mass': 0.0, 'upper_link_inertia': 0.0}
    document = {
        '/**': {'ros__parameters': {'leg': {name: float(getattr(leg, name))
                                            for name in LegParameters.__dataclass_fields__}}},
        'softleg_simulator': {'ros__parameters': {'effects': {
            name: float(value) for name, value in effects.items()}}},
    }
    return '\n'.join(header) + '\n' + yaml.safe_dump(document, sort_keys=False)


def _prior_value(name: str, prior: LegParameters) -> float:
    rest = 0.5 * prior.rest_knee_bend
    return {'link_mass': prior.link_mass, 'link_inertia': prior.link_inertia,
            'stiffness_1': prior.stiffness, 'stiffness_2': prior.stiffness,
            'spring_moment_1': prior.stiffness * rest,
            'spring_moment_2': -prior.stiffness * rest}.get(name, math.nan)


def report_text(result: Identification, prior: LegParameters) -> str:
    """The identified values against the prior, derived quantities and the fit's quality."""
    lines = [f'{"parameter":<18} {"prior":>12} {"identified":>12} {"std error":>10}  unit']
    for name, unit in zip(result.names, result.units, strict=True):
        held = ' (held at 0)' if name in result.held else ''
        known = _prior_value(name, prior)
        lines.append(f'{name:<18} {"-" if math.isnan(known) else f"{known:.6g}":>12} '
                     f'{result.values[name]:>12.6g} {result.errors[name]:>10.2g}  {unit}{held}')
    lines.append(f'{"motor lag":<18} {"":>12} {result.lag:>12.6g} {"":>10}  s')
    before, after = LegModel(prior), result.model
    lines.append(f'{"swing inertia":<18} {_swing_inertia(before):>12.6g} '
                 f'{_swing_inertia(after):>12.6g} {result.effective_inertia_error:>10.2g}  '
                 'kg m^2 (M_tt at the equilibrium)')
    for label, old, new, unit in (
            ('equilibrium theta', before.equilibrium()[0], after.equilibrium()[0], 'rad'),
            ('equilibrium r', before.equilibrium()[1], after.equilibrium()[1], 'm'),
            ('swing frequency', before.linear_frequencies()[0], after.linear_frequencies()[0],
             'rad/s'),
            ('radial frequency', before.linear_frequencies()[1],
             after.linear_frequencies()[1], 'rad/s')):
        lines.append(f'{label:<18} {old:>12.6g} {new:>12.6g} {"":>10}  {unit}')
    lines.append(_fit_line(result, 'joints 1, 2'))
    return '\n'.join(lines)


def _fit_line(result: Identification, joints: str) -> str:
    """The report's line on the fit: samples, band, conditioning, residual and acceleration rms."""
    error = result.measured - result.predicted
    return (f'fit: {result.samples} samples over {result.duration:.1f} s, equations '
            f'filtered at {result.band:.3g} Hz, condition number {result.condition:.1f}, '
            f'residual rms {result.residual_rms:.4g} N m; acceleration rms measured '
            + ', '.join(f'{v:.4g}' for v in np.sqrt(np.mean(result.measured ** 2, axis=0)))
            + ', error ' + ', '.join(f'{v:.3g}' for v in np.sqrt(np.mean(error ** 2, axis=0)))
            + f' rad/s^2 ({joints})')


def _swing_inertia(model: LegModel) -> float:
    """``M_tt`` [kg m^2] at the model's equilibrium: the swing's effective inertia."""
    return float(model.mass_matrix(model.equilibrium())[0][0])


def write_figure(result: Identification, path: Path) -> Path:
    """Measured against predicted joint accelerations over time, and their scatter."""
    import matplotlib

    matplotlib.use('Agg')
    from matplotlib import pyplot as plt

    joints = result.measured.shape[1]
    figure, axes = plt.subplots(joints, 2, figsize=(11, 3 * joints), squeeze=False,
                                gridspec_kw={'width_ratios': [3, 1]})
    for j in range(joints):
        ax = axes[j][0]
        ax.plot(result.t, result.measured[:, j], lw=0.8, label='measured (filtered)')
        ax.plot(result.t, result.predicted[:, j], lw=0.8, ls='--', label='identified model')
        ax.plot(result.t, result.measured[:, j] - result.predicted[:, j], lw=0.5,
                color='tab:gray', label='measured - predicted')
        ax.set_ylabel(f'x{j + 1}_ddot [rad/s^2]')
        ax.legend(loc='upper right', fontsize=8)
        scatter = axes[j][1]
        scatter.plot(result.measured[::10, j], result.predicted[::10, j], ',', alpha=0.5)
        span = np.abs(result.measured[:, j]).max()
        scatter.plot([-span, span], [-span, span], 'k-', lw=0.5)
        scatter.set_xlabel('measured')
        scatter.set_ylabel('predicted')
    axes[-1][0].set_xlabel('t [s]')
    figure.suptitle('softleg-identify: joint accelerations, measured against predicted')
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='softleg-identify',
        description="Identify the leg's (or a description robot's) physical parameters from "
                    'recorded bags (joint angles and motor commands) and write them as a '
                    'parameter file (a URDF).')
    parser.add_argument('bags', nargs='+', type=Path, metavar='BAG', help='bag directories')
    parser.add_argument('--out', type=Path, required=True, metavar='FILE',
                        help='parameter file to write (YAML, the config/softleg.yaml form; '
                             'with --robot-description the identified URDF)')
    parser.add_argument('--report', action='store_true',
                        help='print identified against prior values and the fit quality, '
                             'and write the figure')
    parser.add_argument('--figure', type=Path, default=None, metavar='PNG',
                        help='--report: the figure (default FILE with .png)')
    parser.add_argument('--config', default='softleg.yaml', metavar='FILE',
                        help="parameter file of the prior: the controller's leg (its body "
                             'mass, link length and gravity are taken as known)')
    parser.add_argument('--robot-description', type=Path, default=None, metavar='FILE',
                        help='the prior: a fixed-base URDF with springs (instead of the leg)')
    parser.add_argument('--springs', type=Path, default=None, metavar='FILE',
                        help="--robot-description: its springs YAML")
    parser.add_argument('--link-mass', type=float, default=None, metavar='KG',
                        help="--robot-description: the first moving link's weighed mass "
                             "(default: the prior's)")
    parser.add_argument('--cutoff', type=float, default=CUTOFF_HZ, metavar='HZ',
                        help='zero-phase low-pass cut-off of the positions before they are '
                             f'differentiated [Hz] (default {CUTOFF_HZ:g}; the equations are '
                             "filtered again at the excitation's band edge, from the commands)")
    return parser


def description_report(result: Identification, regressor: DescriptionRegressor) -> str:
    """A description's identified values against the prior's, its frequencies, the fit."""
    prior = regressor.prior
    known: dict[str, float] = {f'mass_scale_{link}': 1.0 for link in regressor.links}
    for spring in prior.robot.springs:
        known[f'stiffness_{spring.name}'] = spring.stiffness
        known[f'spring_moment_{spring.name}'] = spring.stiffness * spring.reference
    for joint in prior.robot.joints:
        known[f'damping_{joint.name}'] = joint.damping
        known[f'friction_{joint.name}'] = joint.friction
    width = max(len(n) for n in result.names) + 1
    lines = [f'{"parameter":<{width}} {"prior":>12} {"identified":>12} {"std error":>10}  unit',
             f'{"mass_scale_" + regressor.links[0]:<{width}} {1.0:>12.6g} '
             f'{regressor.scale:>12.6g} {"known":>10}  1']
    for name, unit in zip(result.names, result.units, strict=True):
        held = ' (held at 0)' if name in result.held else ''
        lines.append(f'{name:<{width}} {known[name]:>12.6g} {result.values[name]:>12.6g} '
                     f'{result.errors[name]:>10.2g}  {unit}{held}')
    lines.append(f'{"motor lag":<{width}} {"":>12} {result.lag:>12.6g} {"":>10}  s')
    lines.append(f'{"trace M":<{width}} {"":>12} {result.effective_inertia:>12.6g} '
                 f'{result.effective_inertia_error:>10.2g}  kg m^2 (at the equilibrium)')
    before = prior.linear_modes().frequencies
    after = result.model.linear_modes().frequencies
    for index, (old, new) in enumerate(zip(before, after, strict=True), start=1):
        lines.append(f'{f"frequency {index}":<{width}} {old:>12.6g} {new:>12.6g} {"":>10}  '
                     'rad/s')
    lines.append(_fit_line(result, ', '.join(prior.joints)))
    return '\n'.join(lines)


def _identify_description(args: argparse.Namespace) -> int:
    """``softleg-identify --robot-description``: 0 done, 1 identification failed, 2 bad input."""
    from softleg_control.models.description import load_description

    try:
        prior = load_description(args.robot_description, args.springs)
        regressor = DescriptionRegressor(prior, known_mass=args.link_mass)
        recordings = [recording_of_bag(path) for path in args.bags]
    except SoftlegError as err:
        print(f'softleg-identify: {err}', file=sys.stderr)
        return 2
    try:
        result = identify(recordings, regressor, cutoff_hz=args.cutoff)
    except SoftlegError as err:
        print(f'softleg-identify: {err}', file=sys.stderr)
        return 1
    header = (f'<!-- Identified by softleg-identify from {", ".join(map(str, args.bags))} '
              f'(prior {args.robot_description}): {result.duration:.1f} s, condition number '
              f'{result.condition:.1f}, motor lag {result.lag:.3g} s; the mass of '
              f'{regressor.links[0]} known. -->\n')
    return _write(args, result, header + result.identified,
                  lambda: description_report(result, regressor))


def main(argv: Sequence[str] | None = None) -> int:
    """Console script ``softleg-identify``: 0 done, 1 identification failed, 2 bad input."""
    from softleg_control.config import config_file, leg_parameters, load_parameters

    parser = _parser()
    args = parser.parse_args(argv)
    if not (math.isfinite(args.cutoff) and args.cutoff > 0.0):
        parser.error(f'--cutoff must be a finite frequency > 0 Hz, got {args.cutoff:g}')
    if args.robot_description is None and (args.springs is not None
                                           or args.link_mass is not None):
        parser.error('--springs and --link-mass: only with --robot-description')
    if args.robot_description is not None:
        return _identify_description(args)
    try:
        prior = leg_parameters(load_parameters(config_file(args.config), 'softleg_controller'))
        recordings = [recording_of_bag(path) for path in args.bags]
    except SoftlegError as err:
        print(f'softleg-identify: {err}', file=sys.stderr)
        return 2
    try:
        result = identify(recordings, LegRegressor(prior), cutoff_hz=args.cutoff)
    except SoftlegError as err:
        print(f'softleg-identify: {err}', file=sys.stderr)
        return 1
    return _write(args, result, parameter_document(result, [str(p) for p in args.bags]),
                  lambda: report_text(result, prior))


def _write(args, result, text: str, report) -> int:
    """Write ``text`` to ``--out``, then with ``--report`` print ``report()`` and the figure.

    Returns the exit status: 0, or 2 (one line) when ``--out`` cannot be written.
    """
    try:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text)
    except OSError as err:
        print(f'softleg-identify: cannot write --out {str(args.out)!r}: {err}', file=sys.stderr)
        return 2
    print(f'wrote {args.out}')
    if args.report:
        print(report())
        figure = args.figure if args.figure is not None else args.out.with_suffix('.png')
        print(f'wrote {write_figure(result, figure)}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
