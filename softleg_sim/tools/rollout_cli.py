"""``softleg-rollout``: integrate the joint-space plant open loop and write the trajectory as CSV.

Example::

    softleg-rollout --profile ideal --theta 0.3 --r 0.64 --duration 5 --rate 100 --out traj.csv
    softleg-rollout --engine mujoco --theta 0.3 --duration 5     # the same leg on MuJoCo

The initial state is polar (``--theta --r --theta-dot --r-dot``; the angle and the length
default to the leg's equilibrium ``(theta*, r*)``, upright for massless links) or joint (``--x1
--x2 --x1-dot --x2-dot``); the motor displacements stay at ``--displacement d1 d2`` [rad]
throughout. The leg comes from the ``leg.*`` parameters of ``--params-file``
(``config/softleg.yaml``), its link masses overridden by ``--link-mass`` [kg] and
``--link-inertia`` [kg m^2]; the effects from the profile (whose link masses are extras on top
of the leg's). One CSV row per
period ``1 / rate``, from ``t = 0`` to ``duration``, columns
``t,x1,x2,x1_dot,x2_dot,theta,r,energy`` [s, rad, rad, rad/s, rad/s, rad, m, J] of the true
(noise-free) state; ``energy`` is the plant's mechanical energy (link masses and motor
displacements included). A bad initial state exits with status 2, a fall or the singularity
during the run with status 1 after writing the rows up to it.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from contextlib import nullcontext

from softleg_control.config import config_file, leg_parameters, load_parameters
from softleg_control.errors import SoftlegError, StateError
from softleg_control.models.leg import LegModel
from softleg_control.tools.cli import command, fail
from softleg_control.tools.output import output_file
from softleg_sim.profiles import load_profile
from softleg_sim.simulation import ENGINES, Simulation, joint_state_from_polar

__all__ = ['COLUMNS', 'main']

COLUMNS = ('t', 'x1', 'x2', 'x1_dot', 'x2_dot', 'theta', 'r', 'energy')
PROG = 'softleg-rollout'
NODE_NAME = 'softleg_simulator'
DISPLACEMENT_LIMIT = math.pi
"""Largest ``|d_i|`` [rad] of ``--displacement``."""


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=PROG, description='Integrate the soft leg open loop and write CSV '
        f'with columns {",".join(COLUMNS)}.')
    parser.add_argument('--profile', default='ideal',
                        help='plant effects preset, config/profile_<name>.yaml (default ideal)')
    parser.add_argument('--params-file', default='softleg.yaml',
                        help='ROS 2 parameter file with the leg.* parameters '
                        '(default config/softleg.yaml)')
    parser.add_argument('--link-mass', type=float,
                        help='mass of each link [kg] (default: leg.link_mass of the file)')
    parser.add_argument('--link-inertia', type=float,
                        help='inertia of each link about its centre [kg m^2] (default: '
                             'leg.link_inertia of the file)')
    polar = parser.add_argument_group('polar initial state (default: at rest at the '
                                      'equilibrium (theta*, r*))')
    polar.add_argument('--theta', type=float, help='swing angle [rad] (default theta*)')
    polar.add_argument('--r', type=float, help='leg length [m] (default r*)')
    polar.add_argument('--theta-dot', type=float, help='[rad/s] (default 0)')
    polar.add_argument('--r-dot', type=float, help='[m/s] (default 0)')
    joint = parser.add_argument_group('joint initial state (instead of the polar one)')
    joint.add_argument('--x1', type=float, help='lower link angle [rad]')
    joint.add_argument('--x2', type=float, help='upper link angle [rad]')
    joint.add_argument('--x1-dot', type=float, help='[rad/s] (default 0)')
    joint.add_argument('--x2-dot', type=float, help='[rad/s] (default 0)')
    parser.add_argument('--displacement', type=float, nargs=2, default=(0.0, 0.0),
                        metavar=('D1', 'D2'),
                        help='constant motor displacements [rad], |d| <= pi (default 0 0)')
    parser.add_argument('--duration', type=float, default=5.0, help='[s] (default 5)')
    parser.add_argument('--rate', type=float, default=100.0,
                        help='output rate [Hz], one row per period (default 100)')
    parser.add_argument('--max-substep', type=float, default=1e-3,
                        help='longest RK4 substep [s] (default 0.001)')
    parser.add_argument('--engine', choices=ENGINES, default='native',
                        help='physics engine: native (the joint-space plant) or mujoco '
                             '(default native)')
    parser.add_argument('--out', default='-', help='CSV file (default - for stdout)')
    return parser


def _initial_state(args, model: LegModel):
    joint_given = [v is not None for v in (args.x1, args.x2, args.x1_dot, args.x2_dot)]
    polar_given = [v is not None for v in (args.theta, args.r, args.theta_dot, args.r_dot)]
    if any(joint_given):
        if any(polar_given):
            fail(PROG, 'give the initial state in polar (--theta ...) or joint (--x1 ...) '
                         'coordinates, not both')
        if args.x1 is None or args.x2 is None:
            fail(PROG, 'a joint initial state needs both --x1 and --x2')
        return args.x1, args.x2, args.x1_dot or 0.0, args.x2_dot or 0.0
    theta_star, r_star = model.equilibrium()
    theta = theta_star if args.theta is None else args.theta
    r = r_star if args.r is None else args.r
    return joint_state_from_polar(model, theta, r, args.theta_dot or 0.0, args.r_dot or 0.0)


@command
def main(argv: list[str] | None = None) -> int:
    """Run the rollout; returns the exit status (0 ok, 1 fell during the run, 2 bad input)."""
    parser = _parser()
    args = parser.parse_args(argv)
    for name in ('duration', 'rate', 'max_substep'):
        value = getattr(args, name)
        if not math.isfinite(value) or value < 0.0 or (value == 0.0 and name != 'duration'):
            fail(PROG, f'--{name.replace("_", "-")} must be a finite number '
                         f'{">=" if name == "duration" else ">"} 0, got {value!r}')
    try:
        params = load_parameters(config_file(args.params_file), NODE_NAME)
        for name in ('link_mass', 'link_inertia'):
            if getattr(args, name) is not None:
                params[f'leg.{name}'] = getattr(args, name)
        leg = leg_parameters(params)
        model = LegModel(leg)
        effects = load_profile(args.profile)
        initial = _initial_state(args, model)
        sim = Simulation(leg, effects, args.rate, 0, initial, args.displacement,
                         displacement_limit=DISPLACEMENT_LIMIT, max_substep=args.max_substep,
                         engine=args.engine)
    except SoftlegError as err:
        fail(PROG, err)
    steps = round(args.duration * 1e9 / sim.period_ns)
    try:
        out = (nullcontext(sys.stdout) if args.out == '-'
               else open(output_file(args.out), 'w', newline=''))
    except SoftlegError as err:
        fail(PROG, err)
    return _write(out, sim, model, steps)


def _write(out, sim: Simulation, model: LegModel, steps: int) -> int:
    """Write the CSV rows of ``steps`` periods into ``out``; 1 if the leg fell, else 0."""
    with out as stream:
        writer = csv.writer(stream)
        writer.writerow(COLUMNS)
        for k in range(steps + 1):
            if k:
                try:
                    sim.step()
                except StateError as err:
                    print(f'{PROG}: error: {err}', file=sys.stderr)
                    return 1
            x1, x2, x1_dot, x2_dot = sim.state
            theta, r = model.joint_to_polar(x1, x2)
            writer.writerow((sim.time, x1, x2, x1_dot, x2_dot, theta, r, sim.energy()))
    return 0


if __name__ == '__main__':
    sys.exit(main())
