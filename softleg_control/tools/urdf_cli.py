"""``softleg-urdf``: write the robot description (URDF) generated from the robot's parameters.

Reads the robot from a softleg parameter file (the ``leg.*`` and, for ``--robot quadruped``,
``quadruped.*`` parameters the simulator sees: ``/**`` merged with the ``softleg_simulator``
section), lets flags override single values and prints the URDF of
:func:`~softleg_control.description.urdf.leg_urdf`,
:func:`~softleg_control.description.quadruped.quadruped_urdf`, a robot that is a description
alone (:data:`~softleg_control.description.DESCRIPTIONS`: ``--robot spatial_quadruped``, its
default parameters) or, with ``--tentacle N``,
:func:`~softleg_control.description.tentacle.tentacle_urdf` to stdout, or writes it to
``--out``. The description is complete (springs, gravity and pinned feet in the softleg
extension): :func:`~softleg_control.models.description.load_description` and
``softleg-manifold --robot-description`` read it as it is. The leg's and the quadruped's are
always generated, never installed as files, so they cannot drift from the parameters (the
shipped ``robots/tentacle_5.urdf`` and ``robots/spatial_quadruped.urdf`` are this tool's
output, held equal to it by tests).

Examples::

    softleg-urdf > softleg.urdf
    softleg-urdf --link-mass 0.15 --link-inertia 0.0015 --out runs/softleg.urdf
    softleg-urdf --params-file my_leg.yaml
    softleg-urdf --robot quadruped --hip-offset 0.25 --out runs/quadruped.urdf
    softleg-urdf --tentacle 5 --out runs/tentacle.urdf
    softleg-urdf --robot spatial_quadruped --out runs/spatial_quadruped.urdf
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import fields
from pathlib import Path

from softleg_control.config import config_file, load_parameters
from softleg_control.description import DESCRIPTIONS
from softleg_control.description.tentacle import tentacle_urdf
from softleg_control.errors import OutputError, ParameterError, SoftlegError
from softleg_control.models import DEFAULT_ROBOT, MODELS, companion, model_class
from softleg_control.models.leg import LegParameters
from softleg_control.models.quadruped import quadruped_parameters
from softleg_control.tools.cli import command

__all__ = ['main', 'build_parser', 'urdf']

PROG = 'softleg-urdf'
NODE_NAME = 'softleg_simulator'
"""Node section whose parameters the tool reads (the robot the simulator moves)."""

ROBOTS = (tuple(name for name, cls in MODELS.items() if 'urdf' in cls.companions)
          + tuple(DESCRIPTIONS))
"""Robots the tool describes: the models with a ``urdf`` part (the simulator's ``robot``), then
the robots that are descriptions alone."""

_UNITS = {'mass': 'kg', 'link_length': 'm', 'stiffness': 'N m/rad', 'rest_knee_angle': 'rad',
          'gravity': 'm/s^2', 'link_mass': 'kg', 'link_inertia': 'kg m^2'}
_BODY_UNITS = {'body_mass': 'kg', 'pitch_inertia': 'kg m^2', 'hip_offset': 'm'}


def build_parser() -> argparse.ArgumentParser:
    """Command-line parser of ``softleg-urdf``."""
    parser = argparse.ArgumentParser(
        prog=PROG, description='Print the URDF of the leg or the quadruped, generated from '
                               'its parameters.')
    parser.add_argument('--robot', choices=ROBOTS,
                        help='which robot (default: the parameter file\'s robot, else leg; '
                             f'{", ".join(DESCRIPTIONS)}: a description alone, its default '
                             'parameters)')
    parser.add_argument('--params-file', metavar='FILE', default='softleg.yaml',
                        help='ROS 2 parameter file with leg.*, quadruped.* and robot '
                             '(default: the installed softleg.yaml)')
    leg = parser.add_argument_group('leg parameters (override the parameter file)')
    for field in fields(LegParameters):
        leg.add_argument(f'--{field.name.replace("_", "-")}', type=float, metavar='VALUE',
                         dest=field.name, help=f'leg.{field.name} [{_UNITS[field.name]}]')
    body = parser.add_argument_group('quadruped body (override the parameter file)')
    for name, unit in _BODY_UNITS.items():
        body.add_argument(f'--{name.replace("_", "-")}', type=float, metavar='VALUE', dest=name,
                          help=f'quadruped.{name} [{unit}]')
    parser.add_argument('--tentacle', type=int, metavar='N',
                        help='an N-link soft tentacle standing on series-elastic joints '
                             'instead (its links and springs are fixed: '
                             'softleg_control.description.tentacle; gravity from leg.gravity)')
    parser.add_argument('--name', help='robot name (default softleg, softleg_quadruped, '
                                       'softleg_tentacle)')
    parser.add_argument('--out', metavar='FILE', type=Path,
                        help='write the URDF to FILE (parent directories are created) instead '
                             'of stdout')
    return parser


def urdf(args: argparse.Namespace) -> str:
    """The URDF the parsed command line asks for.

    Raises
    ------
    ConfigError
        If the parameter file cannot be read.
    ParameterError
        If a parameter is unknown or out of range, or the file's ``robot`` is not in
        :data:`ROBOTS`.
    """
    params = load_parameters(config_file(args.params_file), NODE_NAME)
    flags = {f'leg.{field.name}': getattr(args, field.name) for field in fields(LegParameters)}
    flags |= {f'quadruped.{name}': getattr(args, name) for name in _BODY_UNITS}
    params |= {key: value for key, value in flags.items() if value is not None}
    if args.tentacle is not None:
        if args.robot is not None:
            raise ParameterError(f'--tentacle {args.tentacle} and --robot {args.robot}: give '
                                 'one robot')
        gravity = quadruped_parameters(params).leg.gravity
        return tentacle_urdf(args.tentacle, gravity, name=args.name or 'softleg_tentacle')
    robot = args.robot or params.get('robot', DEFAULT_ROBOT)
    if robot not in ROBOTS:
        raise ParameterError(f'robot must be one of {list(ROBOTS)}, got {robot!r}')
    named = {'name': args.name} if args.name else {}
    if robot in DESCRIPTIONS:
        return DESCRIPTIONS[robot](**named)
    cls = model_class(robot)
    return companion(cls, 'urdf')(cls.from_parameters(params).params, **named)


@command
def main(argv: list[str] | None = None) -> int:
    """Run ``softleg-urdf``; returns the exit status (0 ok, 1 on a softleg or file error)."""
    args = build_parser().parse_args(argv)
    try:
        if args.out is not None and args.out.is_dir():
            raise OutputError(f'--out {str(args.out)!r} is a directory: give a file name')
        text = urdf(args)
        if args.out is not None:
            args.out.parent.mkdir(parents=True, exist_ok=True)
            args.out.write_text(text)
    except (SoftlegError, OSError) as err:
        print(f'{PROG}: error: {err}', file=sys.stderr)
        return 1
    if args.out is None:
        sys.stdout.write(text)
    else:
        print(f'URDF written to {args.out}', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
