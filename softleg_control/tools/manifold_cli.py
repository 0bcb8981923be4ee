"""``softleg-manifold``: fit the Eigenmanifold embedding of a leg and check it on the exact modes.

Reads the leg from a softleg parameter file (the ``leg.*`` parameters the controller sees:
``/**`` merged with the ``softleg_controller`` section), lets flags override single values,
fits the Galerkin embedding of a mode (``--mode``, default ``swing``), computes the exact normal
modes of a list of signed amplitudes and prints a report: linear frequencies, equilibrium,
embedding coefficients, and a table of amplitude / turning points / energy / period / embedding
error / Floquet stability. ``--json`` prints the same as JSON, ``--save`` writes the embedding
for the controller, ``--plot`` draws the manifold with the orbits on it.

A mode's amplitude ``A`` is measured from the equilibrium: its turning point is
``theta* + A`` (``docs/MODEL.md`` section 8); with link masses the leg leans (``theta* != 0``),
so the report gives both ``amplitude`` and ``theta_turn``.

Examples::

    softleg-manifold
    softleg-manifold --order 6 --amplitude 0.6 --amplitudes -0.3 0.1 0.3 0.5 --json
    softleg-manifold --link-mass 0.15 --link-inertia 0.0015 --amplitudes 0.2936 -0.3064
    softleg-manifold --stiffness 30.0 --save runs/embedding.yaml --plot runs/manifold.png
    softleg-manifold --robot quadruped --mode pitch --amplitudes 0.01 0.02 --json

``--robot quadruped`` (``docs/MODEL.md`` section 9) reads ``leg.*`` and ``quadruped.*``; its
report (:func:`model_report`) names the body coordinates: ``equilibrium`` {``x``, ``z``,
``psi``, ``energy``}, ``linear_frequencies`` {``sway``, ``heave``, ``pitch``}, per orbit the
turning points ``x_turn``, ``z_turn``, ``psi_turn``, ``x_far`` ... The mode's default fit
domain and amplitudes are :data:`QUADRUPED_DEFAULTS`.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import asdict, fields
from pathlib import Path
from typing import Any

import numpy as np

from softleg_control.config import config_file, leg_parameters, load_parameters
from softleg_control.errors import DescriptionError, SoftlegError
from softleg_control.manifold.embedding import Embedding, fit_embedding
from softleg_control.manifold.normal_modes import embedding_error, nnm_family
from softleg_control.models import MODELS
from softleg_control.models.base import MechanicalModel
from softleg_control.models.description import load_description
from softleg_control.models.leg import LegModel, LegParameters
from softleg_control.models.quadruped import QuadrupedModel, quadruped_parameters
from softleg_control.tools.cli import command
from softleg_control.tools.output import output_file

__all__ = ['main', 'build_parser', 'report']

PROG = 'softleg-manifold'
NODE_NAME = 'softleg_controller'
"""Node section whose ``leg.*`` parameters the tool reads (the leg the controller sees)."""

DEFAULT_AMPLITUDES = (0.1, 0.2, 0.3, 0.4, 0.5)
DEFAULT_FIT_AMPLITUDE = 0.5
QUADRUPED_DEFAULTS = {'sway': (0.1, (0.02, 0.05, 0.08)), 'heave': (0.02, (0.005, 0.01, 0.02)),
                      'pitch': (0.04, (0.01, 0.02, 0.04))}
"""Quadruped mode -> (fit-domain amplitude, table amplitudes) [m, or rad for pitch]."""
DESCRIPTION_DEFAULTS = (0.1, (0.02, 0.05, 0.1))
"""A robot description's (fit-domain amplitude, table amplitudes) [rad or m of the modal
coordinate]."""
_UNITS = {'mass': 'kg', 'link_length': 'm', 'stiffness': 'N m/rad', 'rest_knee_angle': 'rad',
          'gravity': 'm/s^2', 'link_mass': 'kg', 'link_inertia': 'kg m^2'}


def build_parser() -> argparse.ArgumentParser:
    """Command-line parser of ``softleg-manifold``."""
    parser = argparse.ArgumentParser(
        prog=PROG, description='Fit the swing Eigenmanifold embedding of the leg and compare it '
                               'with the exact normal modes.')
    parser.add_argument('--config', metavar='FILE', default='softleg.yaml',
                        help='ROS 2 parameter file with leg.* (default: the installed '
                             'softleg.yaml)')
    leg = parser.add_argument_group('leg parameters (override the config file)')
    for field in fields(LegParameters):
        leg.add_argument(f'--{field.name.replace("_", "-")}', type=float, metavar='VALUE',
                         dest=field.name, help=f'leg.{field.name} [{_UNITS[field.name]}]')
    parser.add_argument('--robot', choices=sorted(MODELS), default='leg',
                        help='the model (default leg)')
    parser.add_argument('--mode', choices=list(dict.fromkeys(
                            m for model in MODELS.values() for m in model.modes)), default=None,
                        help="normal mode (default the robot's first: swing, sway)")
    parser.add_argument('--robot-description', metavar='FILE', type=Path, default=None,
                        help='a URDF or MJCF with series-elastic springs: the robot instead of '
                             '--robot (softleg_control.models.description); modes by index')
    parser.add_argument('--springs', metavar='FILE', type=Path, default=None,
                        help='springs YAML for --robot-description (stiffness, reference, a '
                             'coefficient per joint; feet)')
    parser.add_argument('--order', type=int, default=4, help='polynomial order, even >= 2 '
                                                             '(default 4)')
    parser.add_argument('--amplitude', type=float, default=None,
                        help='amplitude of the fit domain [rad, or m for the radial mode] '
                             '(default 0.5; quadruped: sway 0.1, heave 0.02, pitch 0.04)')
    parser.add_argument('--amplitudes', type=float, nargs='+', metavar='A', default=None,
                        help='signed amplitudes of the exact normal modes in the table, from '
                             'the equilibrium [rad, or m] (default 0.1 0.2 0.3 0.4 0.5; '
                             'quadruped: QUADRUPED_DEFAULTS)')
    parser.add_argument('--json', action='store_true', help='print the report as JSON')
    parser.add_argument('--save', metavar='FILE', type=Path,
                        help='write the embedding to FILE (.yaml, .yml or .json)')
    parser.add_argument('--plot', metavar='FILE', type=Path,
                        help='draw the manifold r = X(theta, theta_dot) with the exact orbits '
                             '(PNG)')
    return parser


def _parameters(args: argparse.Namespace) -> tuple[dict[str, Any], str]:
    path = config_file(args.config)
    params = load_parameters(path, NODE_NAME)
    for field in fields(LegParameters):
        value = getattr(args, field.name)
        if value is not None:
            params[f'leg.{field.name}'] = value
    return params, str(path)


def _mode_entry(orbit, deviation) -> dict[str, Any]:
    """One normal mode's JSON entry.

    Amplitude, turning and far points by coordinate, energy, period, Floquet multipliers
    ``[re, im]``, stability and the embedding's deviation from the orbit.
    """
    entry = {'amplitude': orbit.amplitude}
    for suffix, point in (('turn', orbit.q_turn), ('far', orbit.q_far)):
        entry.update({f'{name}_{suffix}': float(v)
                      for name, v in zip(orbit.coordinates, point, strict=True)})
    entry.update(energy=orbit.energy, period=orbit.period,
                 floquet=[[float(mu.real), float(mu.imag)] for mu in orbit.floquet],
                 stable=orbit.stable, x_error=deviation.x_error,
                 x_dot_error=deviation.x_dot_error)
    return entry


def model_report(model: MechanicalModel, embedding: Embedding, orbits,
                 config: str | None = None) -> dict[str, Any]:
    """Machine-readable report of a model other than the leg (the quadruped's ``--json``).

    Keys: ``config``, ``robot``, ``parameters`` (the model's, nested), ``mode``,
    ``equilibrium`` (each coordinate by name [m or rad], ``energy`` [J]),
    ``linear_frequencies`` (each mode by name [rad/s]), ``embedding``, ``normal_modes`` (per
    orbit ``amplitude``, ``<coordinate>_turn``, ``<coordinate>_far``, ``energy``, ``period``,
    ``floquet``, ``stable``, ``x_error``, ``x_dot_error`` as in :func:`report`).
    """
    equilibrium = dict(zip(model.coordinates, map(float, model.equilibrium()), strict=True))
    linear = model.linear_modes()
    modes = [_mode_entry(orbit, dev)
             for orbit, dev in zip(orbits, embedding_error(embedding, orbits), strict=True)]
    return {
        'config': config,
        'robot': model.name,
        'parameters': asdict(model.params),
        'mode': embedding.mode,
        'equilibrium': {**equilibrium, 'energy': model.equilibrium_energy()},
        'linear_frequencies': {name: linear.frequency(name) for name in model.modes},
        'embedding': embedding.to_dict(),
        'normal_modes': modes,
    }


def _model_text(data: dict[str, Any], model: MechanicalModel) -> str:
    """Text form of :func:`model_report` of ``model``."""
    units = dict(zip(model.coordinates, model.units, strict=True))
    emb = data['embedding']
    names = model.coordinates
    lines = [f'softleg Eigenmanifold: {data["robot"]}', f'config: {data["config"]}',
             'equilibrium: ' + ', '.join(f'{n}* = {data["equilibrium"][n]:.6f} {units[n]}'
                                         for n in names)
             + f', energy {data["equilibrium"]["energy"]:.4f} J',
             'linear frequencies: ' + ', '.join(f'{n} {w:.5g} rad/s' for n, w in
                                                data['linear_frequencies'].items()),
             f'{data["mode"]} embedding: order {emb["order"]}, fit amplitude '
             f'{emb["amplitude"]:g} {units[emb["coordinates"][0]]}, residual '
             f'{emb["residual"]:.3e}', '',
             f'exact {data["mode"]} normal modes and the embedding error along them:',
             '  ' + '  '.join(f'{n + "_turn":>10}' for n in names)
             + f'  {"energy [J]":>10}  {"period [s]":>10}  {"max|X-q|":>9}  stable']
    lines += ['  ' + '  '.join(f'{m[n + "_turn"]:10.6f}' for n in names)
              + f'  {m["energy"]:10.4f}  {m["period"]:10.6f}  {m["x_error"]:9.2e}  '
              f'{"yes" if m["stable"] else "no"}' for m in data['normal_modes']]
    return '\n'.join(lines)


def report(model: LegModel, embedding: Embedding, orbits, config: str | None = None
           ) -> dict[str, Any]:
    """Machine-readable report (what ``--json`` prints).

    Keys: ``config`` (file read, or None), ``leg`` (parameters), ``mode``, ``equilibrium``
    (``theta`` [rad], ``radius`` [m], ``energy`` [J]), ``linear_frequencies`` (``swing``,
    ``radial`` [rad/s]), ``embedding`` (:meth:`Embedding.to_dict`), ``normal_modes`` (one entry
    per orbit: ``amplitude`` [rad or m], ``theta_turn`` [rad], ``r_turn`` [m] (the turning
    point), ``theta_far``, ``r_far`` (the far turning point), ``energy`` [J], ``period`` [s],
    ``floquet`` (the four multipliers as ``[re, im]``, the trivial pair first), ``stable``,
    ``x_error``, ``x_dot_error`` (the embedding's largest deviation along the orbit, [m] and
    [m/s] for the swing mode)).
    """
    swing, radial = model.linear_frequencies()
    theta_star, r_star = model.equilibrium()
    deviations = embedding_error(embedding, orbits)
    modes = [_mode_entry(orbit, dev) for orbit, dev in zip(orbits, deviations, strict=True)]
    return {
        'config': config,
        'leg': asdict(model.params),
        'mode': embedding.mode,
        'equilibrium': {'theta': float(theta_star), 'radius': float(r_star),
                        'energy': model.equilibrium_energy()},
        'linear_frequencies': {'swing': swing, 'radial': radial},
        'embedding': embedding.to_dict(),
        'normal_modes': modes,
    }


def _monomial(modal: str, i: int, j: int) -> str:
    parts = [f'{name}^{power}' if power > 1 else name
             for name, power in (('u', i), (f'{modal}_dot', j)) if power]
    return ' '.join(parts) or '1'


def _text(data: dict[str, Any]) -> str:
    leg = data['leg']
    eq = data['equilibrium']
    freq = data['linear_frequencies']
    emb = data['embedding']
    modal, *others = emb['coordinates']
    units = dict(zip(LegModel.coordinates, LegModel.units, strict=True))
    lines = [
        'softleg Eigenmanifold',
        f'config: {data["config"]}',
        'leg: ' + ', '.join(f'{name} {leg[name]:g} {_UNITS[name]}' for name in _UNITS),
        f'equilibrium: theta* = {eq["theta"]:.7f} rad, r* = {eq["radius"]:.6f} m, energy '
        f'{eq["energy"]:.4f} J',
        f'linear frequencies: swing {freq["swing"]:.5f} rad/s (period '
        f'{2 * math.pi / freq["swing"]:.5f} s), radial {freq["radial"]:.5f} rad/s (period '
        f'{2 * math.pi / freq["radial"]:.5f} s)',
        '',
        f'{data["mode"]} embedding: order {emb["order"]}, Galerkin fit over the ellipse u^2 + '
        f'({modal}_dot / {emb["frequency"]:.4f})^2 <= {emb["amplitude"]:g}^2 with u = {modal} - '
        f'{emb["modal_equilibrium"]:.7g} {units[modal]}, residual {emb["residual"]:.3e}',
    ]
    for name in others:
        for title, powers, values in (
                (f'{name} [{units[name]}] =', emb['x_powers'], emb['x_coefficients'][name]),
                (f'{name}_dot [{units[name]}/s] =', emb['x_dot_powers'],
                 emb['x_dot_coefficients'][name])):
            lines.append(f'  {title}')
            lines += [f'    {c:+.6e}  {_monomial(modal, i, j)}'
                      for (i, j), c in zip(powers, values, strict=True) if c != 0.0]
    lines += ['', f'exact {data["mode"]} normal modes and the embedding error along them:',
              f'  {"amplitude":>9}  {"theta_turn":>10}  {"r_turn":>8}  {"theta_far":>9}  '
              f'{"energy":>9}  {"period":>8}  {"max|X-q|":>9}  {"max|Xdot-q_dot|":>15}  stable',
              f'  {"":>9}  {"[rad]":>10}  {"[m]":>8}  {"[rad]":>9}  {"[J]":>9}  {"[s]":>8}  '
              f'{"[mm]":>9}  {"[mm/s]":>15}']
    lines += [f'  {m["amplitude"]:9.4f}  {m["theta_turn"]:10.5f}  {m["r_turn"]:8.5f}  '
              f'{m["theta_far"]:9.5f}  {m["energy"]:9.4f}  {m["period"]:8.5f}  '
              f'{1e3 * m["x_error"]:9.4f}  {1e3 * m["x_dot_error"]:15.4f}  '
              f'{"yes" if m["stable"] else "no"}'
              for m in data['normal_modes']]
    return '\n'.join(lines)


def plot_manifold(path: Path, embedding: Embedding, orbits) -> Path:
    """Draw the surface ``q_k = X(x_m, x_m_dot)`` over the fit domain with the exact orbits.

    ``q_k`` the first non-modal coordinate (for the swing mode the paper's Fig. 5b: axes
    ``theta`` [rad], ``theta_dot`` [rad/s], ``r`` [m]). Rendered without a display
    (matplotlib's Agg canvas); parent directories are created.
    """
    from matplotlib.figure import Figure

    modal_name, other = embedding.coordinates[:2]
    k = MODELS[embedding.model].coordinates.index(other)
    radius, angle = np.meshgrid(np.linspace(0.0, 1.0, 30), np.linspace(0.0, 2 * math.pi, 73))
    x_m = embedding.modal_equilibrium + embedding.amplitude * radius * np.cos(angle)
    x_m_dot = embedding.frequency * embedding.amplitude * radius * np.sin(angle)
    surface, _ = embedding.reference(x_m, x_m_dot)
    figure = Figure(figsize=(8.0, 6.0), layout='constrained')
    axes = figure.add_subplot(projection='3d')
    axes.plot_surface(x_m, x_m_dot, surface[k], cmap='viridis', alpha=0.55, linewidth=0,
                      antialiased=True)
    for orbit in orbits:
        axes.plot(orbit.q[orbit.modal], orbit.q_dot[orbit.modal], orbit.q[k], color='black',
                  linewidth=1.2)
    model = MODELS[embedding.model]
    modal_unit = model.units[model.coordinates.index(modal_name)]
    axes.set_xlabel(f'{modal_name} [{modal_unit}]')
    axes.set_ylabel(f'{modal_name}_dot [{modal_unit}/s]')
    axes.set_zlabel(f'{other} [{model.units[k]}]')
    axes.set_title(f'Eigenmanifold {other} = X({modal_name}, {modal_name}_dot), order '
                   f'{embedding.order}; exact normal modes in black')
    axes.view_init(elev=25.0, azim=-60.0)
    figure.savefig(output_file(path), dpi=120)
    return path


@command
def main(argv: list[str] | None = None) -> int:
    """Run ``softleg-manifold``; returns the exit status (0 ok, 1 on a softleg error)."""
    args = build_parser().parse_args(argv)
    try:
        params, config = _parameters(args)
        if args.robot_description is not None or args.robot == 'description':
            if args.robot_description is None:
                raise DescriptionError('--robot description needs --robot-description FILE')
            model = load_description(args.robot_description, args.springs)
            fit, amplitudes = DESCRIPTION_DEFAULTS
            config = str(args.robot_description)
        elif args.robot == 'leg':
            model = LegModel(leg_parameters(params))
            fit, amplitudes = DEFAULT_FIT_AMPLITUDE, DEFAULT_AMPLITUDES
        else:
            model = QuadrupedModel(quadruped_parameters(params))
            fit, amplitudes = QUADRUPED_DEFAULTS[model.mode_name(model.modal_index(args.mode))]
        embedding = fit_embedding(model, order=args.order, amplitude=args.amplitude or fit,
                                  mode=args.mode)
        orbits = nnm_family(model, args.amplitudes or amplitudes, mode=args.mode)
        data = (report(model, embedding, orbits, config) if model.name == 'leg'
                else model_report(model, embedding, orbits, config))
        if args.save is not None:
            data['saved'] = str(embedding.save(output_file(args.save)))
        if args.plot is not None:
            data['plot'] = str(plot_manifold(output_file(args.plot), embedding, orbits))
    except (SoftlegError, OSError) as err:
        print(f'{PROG}: error: {err}', file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(data, indent=2))
    else:
        print(_text(data) if model.name == 'leg' else _model_text(data, model))
        for key, what in (('saved', 'embedding written to'), ('plot', 'plot written to')):
            if key in data:
                print(f'{what} {data[key]}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
