"""``softleg-manifold``: a mode's Eigenmanifold embedding of any robot, checked on exact orbits.

Reads the robot from a softleg parameter file (the parameters the controller sees: ``/**``
merged with the ``softleg_controller`` section; ``--robot`` a built-in, ``leg`` or
``quadruped``, or a ``softleg.models`` plug-in), lets flags override the leg's values, fits the
Galerkin embedding of a mode (``--mode``: the 1-based index in ascending linear frequency or a
declared name; default the robot's first name, the leg's ``swing``, else 1), computes the exact
normal modes of a list of signed amplitudes and prints a report: equilibrium, linear modes,
embedding coefficients, and a table of amplitude / turning points / energy / period / embedding
error / Floquet stability. ``--json`` prints the same as JSON (:func:`report`: the same keys
for every robot), ``--save`` writes the embedding for the controller, ``--plot`` draws the
manifold with the orbits on it.

A mode's amplitude ``A`` is measured on its modal coordinate (``--modal-coordinate``; default
the largest share of the mode's linear shape, a declared name's own coordinate) from the
equilibrium: its turning point is ``q*_m + A`` (``docs/MODEL.md`` section 8); with link masses
the leg leans (``theta* != 0``), so the report gives both ``amplitude`` and the turning point.

Examples::

    softleg-manifold
    softleg-manifold --order 6 --amplitude 0.6 --amplitudes -0.3 0.1 0.3 0.5 --json
    softleg-manifold --link-mass 0.15 --link-inertia 0.0015 --amplitudes 0.2936 -0.3064
    softleg-manifold --stiffness 30.0 --save runs/embedding.yaml --plot runs/manifold.png
    softleg-manifold --robot quadruped --mode 3 --amplitudes 0.01 0.02 --json

A poor fit is reported on stderr, one line ``softleg-manifold: warning: ...`` (:func:`poor_fit`):
when along an exact orbit inside the fit domain the embedding's largest deviation exceeds
:data:`POOR_FIT` of the orbit's own excursion in the coordinates the embedding predicts. The long
steps (the fit, the exact orbits) are announced on stderr when it is a terminal.

The quadruped (``docs/MODEL.md`` section 9) reads ``leg.*`` and ``quadruped.*``. Each robot's
default fit domain and table amplitudes are its model's
(:meth:`~softleg_control.models.base.MechanicalModel.survey_amplitudes`).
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

from softleg_control.config import config_file, load_parameters
from softleg_control.errors import SoftlegError
from softleg_control.manifold.embedding import Embedding, fit_embedding
from softleg_control.manifold.normal_modes import embedding_error, nnm_family
from softleg_control.models import DEFAULT_ROBOT, model_from_parameters
from softleg_control.models.base import MechanicalModel, Mode
from softleg_control.models.leg import LegParameters
from softleg_control.tools.cli import command, progress, warn
from softleg_control.tools.output import output_file

__all__ = ['POOR_FIT', 'main', 'build_parser', 'poor_fit', 'report']

PROG = 'softleg-manifold'
NODE_NAME = 'softleg_controller'
"""Node section whose ``leg.*`` parameters the tool reads (the leg the controller sees)."""

POOR_FIT = 0.25
"""Largest deviation of a good embedding along an exact orbit, as a fraction of the orbit's
excursion (max - min) in the non-modal coordinates: a fit whose error is a quarter of the motion
it predicts does not describe that motion."""
_UNITS = {'mass': 'kg', 'link_length': 'm', 'stiffness': 'N m/rad', 'rest_knee_angle': 'rad',
          'gravity': 'm/s^2', 'link_mass': 'kg', 'link_inertia': 'kg m^2'}


def build_parser() -> argparse.ArgumentParser:
    """Command-line parser of ``softleg-manifold``."""
    parser = argparse.ArgumentParser(
        prog=PROG, description='Fit the Eigenmanifold embedding of a mode of a robot and compare '
                               'it with the exact normal modes.')
    parser.add_argument('--config', metavar='FILE', default='softleg.yaml',
                        help='ROS 2 parameter file with leg.* (default: the installed '
                             'softleg.yaml)')
    leg = parser.add_argument_group('leg parameters (override the config file)')
    for field in fields(LegParameters):
        leg.add_argument(f'--{field.name.replace("_", "-")}', type=float, metavar='VALUE',
                         dest=field.name, help=f'leg.{field.name} [{_UNITS[field.name]}]')
    parser.add_argument('--robot', default=DEFAULT_ROBOT,
                        help='the model: a built-in (leg, quadruped) or a softleg.models plug-in '
                             '(default leg)')
    parser.add_argument('--mode', default=None,
                        help="the mode: its 1-based index in ascending linear frequency, or a "
                             "name the robot declares (leg: swing, radial; quadruped: sway, "
                             "heave, pitch); default the robot's first name, else 1")
    parser.add_argument('--modal-coordinate', metavar='NAME', default=None,
                        help="coordinate the amplitudes are measured on (default the mode's "
                             'own: the largest share of its linear shape)')
    parser.add_argument('--robot-description', metavar='FILE', type=Path, default=None,
                        help='a URDF or MJCF with series-elastic springs: the robot instead of '
                             '--robot (docs/MODEL.md section 11); modes by index')
    parser.add_argument('--springs', metavar='FILE', type=Path, default=None,
                        help='springs YAML for --robot-description (stiffness, reference, a '
                             'coefficient per joint; feet)')
    parser.add_argument('--order', type=int, default=4, help='polynomial order, even >= 2 '
                                                             '(default 4)')
    parser.add_argument('--amplitude', type=float, default=None,
                        help='amplitude of the fit domain [units of the modal coordinate] '
                             '(default: leg 0.5; quadruped: sway 0.1, heave 0.02, pitch 0.04; '
                             'other robots 0.1)')
    parser.add_argument('--amplitudes', type=float, nargs='+', metavar='A', default=None,
                        help='signed amplitudes of the exact normal modes in the table, from '
                             'the equilibrium [units of the modal coordinate] (default: leg 0.1 '
                             '0.2 0.3 0.4 0.5; quadruped: sway 0.02 0.05 0.08, heave 0.005 0.01 '
                             '0.02, pitch 0.01 0.02 0.04; other robots 0.02 0.05 0.1)')
    parser.add_argument('--json', action='store_true', help='print the report as JSON')
    parser.add_argument('--save', metavar='FILE', type=Path,
                        help='write the embedding to FILE (.yaml, .yml or .json)')
    parser.add_argument('--plot', metavar='FILE', type=Path,
                        help='draw the manifold of the first non-modal coordinate with the exact '
                             'orbits (PNG)')
    return parser


def _parameters(args: argparse.Namespace) -> tuple[dict[str, Any], str]:
    path = config_file(args.config)
    params = load_parameters(path, NODE_NAME)
    for field in fields(LegParameters):
        value = getattr(args, field.name)
        if value is not None:
            params[f'leg.{field.name}'] = value
    return params, str(path)


def _model(args: argparse.Namespace, params: dict[str, Any]) -> MechanicalModel:
    """The model the tool works on, from the flags and the parameter file."""
    if args.robot_description is not None:
        from softleg_control.models.description import load_description

        return load_description(args.robot_description, args.springs)
    return model_from_parameters({**params, 'robot': args.robot})


def _by_name(model: MechanicalModel, values) -> dict[str, float]:
    return {name: float(v) for name, v in zip(model.coordinates, values, strict=True)}


def report(model: MechanicalModel, mode: Mode, embedding: Embedding, orbits,
           config: str | None = None) -> dict[str, Any]:
    """Machine-readable report (what ``--json`` prints), the same keys for every robot.

    ``coordinates`` (names of ``q``), ``equilibrium`` (``coordinates``: name -> value,
    ``energy`` [J]), ``linear_modes`` (ascending: ``frequency`` [rad/s], ``shape``: name ->
    entry of the ``M``-orthonormal shape, signed so that the modal coordinate's is positive, and
    ``name``, the declared alias or ''), ``mode`` (1-based index), ``modal_coordinate`` (name),
    ``normal_modes`` (per orbit: ``amplitude`` = ``turn[modal] - equilibrium[modal]`` (signed),
    ``turn`` (name -> value at the turning point, every rate zero), ``far`` (half a period
    later), ``period`` [s], ``energy`` [J], ``floquet`` (the ``2 n`` multipliers as ``[re,
    im]``, the trivial pair first), ``stable``, ``x_error``, ``x_dot_error`` (the embedding's
    largest deviation along the orbit, units of ``q`` and per second)); and ``model``,
    ``parameters``, ``config`` (file read, or None), ``embedding`` (:meth:`Embedding.to_dict`).
    """
    linear = model.linear_modes()
    shapes = []
    for j in range(len(linear.frequencies)):
        column = linear.shapes[:, j]
        sign = -1.0 if column[linear.modal[j]] < 0.0 else 1.0
        shapes.append({'frequency': float(linear.frequencies[j]), 'name': linear.names[j],
                       'shape': _by_name(model, sign * column)})
    modes = []
    for orbit, deviation in zip(orbits, embedding_error(embedding, orbits), strict=True):
        modes.append({
            'amplitude': orbit.amplitude, 'turn': _by_name(model, orbit.q_turn),
            'far': _by_name(model, orbit.q_far), 'period': orbit.period, 'energy': orbit.energy,
            'floquet': [[float(mu.real), float(mu.imag)] for mu in orbit.floquet],
            'stable': orbit.stable, 'x_error': deviation.x_error,
            'x_dot_error': deviation.x_dot_error})
    return {
        'coordinates': list(model.coordinates),
        'equilibrium': {'coordinates': _by_name(model, model.equilibrium()),
                        'energy': model.equilibrium_energy()},
        'linear_modes': shapes,
        'mode': mode.index,
        'modal_coordinate': mode.coordinate,
        'normal_modes': modes,
        'model': model.name,
        'parameters': asdict(model.params),
        'config': config,
        'embedding': embedding.to_dict(),
    }


def poor_fit(model: MechanicalModel, embedding: Embedding, orbits) -> str | None:
    """Why the fit is poor (one line naming the worst orbit, its error and what to try), or None.

    Only orbits inside the fit domain (``|A| <= embedding.amplitude``) count. An orbit's
    excursion is the largest ``max - min`` of its non-modal coordinates along it [units of
    q], floored at ``1e-6`` of the modal coordinate's, so that coordinates a symmetry keeps
    still do not turn rounding into a warning.
    """
    worst = None
    for orbit, deviation in zip(orbits, embedding_error(embedding, orbits), strict=True):
        if abs(orbit.amplitude) > embedding.amplitude:
            continue
        others = [k for k in range(len(orbit.coordinates)) if k != orbit.modal]
        size = max(float(np.max(np.ptp(orbit.q[others], axis=1))),
                   1e-6 * float(np.ptp(orbit.q[orbit.modal])))
        ratio = deviation.x_error / size
        if ratio > POOR_FIT and (worst is None or ratio > worst[0]):
            worst = (ratio, orbit.amplitude, deviation.x_error, size, others)
    if worst is None:
        return None
    ratio, amplitude, error, size, others = worst
    units = {model.units[k] for k in others}
    unit = f' {units.pop()}' if len(units) == 1 else ''
    return (f'poor fit (order {embedding.order}, amplitude {embedding.amplitude:g}, Galerkin '
            f'residual {embedding.residual:.3g}): along the exact orbit of amplitude '
            f'{amplitude:g} the embedding is off by {error:.3g}{unit} ({ratio:.0%} of the '
            f"orbit's excursion {size:.3g}{unit}, above {POOR_FIT:.0%}); try a smaller "
            f'--amplitude or the default order')


def _monomial(modal: str, i: int, j: int) -> str:
    parts = [f'{name}^{power}' if power > 1 else name
             for name, power in (('u', i), (f'{modal}_dot', j)) if power]
    return ' '.join(parts) or '1'


def _text(data: dict[str, Any], units: dict[str, str]) -> str:
    """Text form of :func:`report` (``units``: coordinate name -> unit)."""
    names = data['coordinates']
    eq = data['equilibrium']
    emb = data['embedding']
    modal, *others = emb['coordinates']
    chosen = data['linear_modes'][data['mode'] - 1]
    title = chosen['name'] or f'mode {data["mode"]}'
    parameters = ', '.join(f'{k} {v:g} {_UNITS.get(k, "")}'.rstrip() for k, v in
                           data['parameters'].items() if isinstance(v, (int, float)))
    lines = [
        f'softleg Eigenmanifold: {data["model"]}',
        f'config: {data["config"]}',
        f'parameters: {parameters}',
        'equilibrium: ' + ', '.join(f'{n}* = {eq["coordinates"][n]:.7f} {units[n]}'
                                    if units[n] == 'rad' else
                                    f'{n}* = {eq["coordinates"][n]:.6f} {units[n]}'
                                    for n in names) + f', energy {eq["energy"]:.4f} J',
        'linear frequencies: ' + ', '.join(
            f'{j + 1}{" " + m["name"] if m["name"] else ""} {m["frequency"]:.5f} rad/s (period '
            f'{2 * math.pi / m["frequency"]:.5f} s)' for j, m in enumerate(data['linear_modes'])),
        f'mode {data["mode"]} ({title}), modal coordinate {data["modal_coordinate"]}',
        '',
        f'{title} embedding: order {emb["order"]}, Galerkin fit over the ellipse u^2 + '
        f'({modal}_dot / {emb["frequency"]:.4f})^2 <= {emb["amplitude"]:g}^2 with u = {modal} - '
        f'{emb["modal_equilibrium"]:.7g} {units[modal]}, residual {emb["residual"]:.3e}',
    ]
    for name in others:
        for label, powers, values in (
                (f'{name} [{units[name]}] =', emb['x_powers'], emb['x_coefficients'][name]),
                (f'{name}_dot [{units[name]}/s] =', emb['x_dot_powers'],
                 emb['x_dot_coefficients'][name])):
            lines.append(f'  {label}')
            lines += [f'    {c:+.6e}  {_monomial(modal, i, j)}'
                      for (i, j), c in zip(powers, values, strict=True) if c != 0.0]
    lines += ['', f'exact {title} normal modes and the embedding error along them:',
              f'  {"amplitude":>9}  ' + '  '.join(f'{n + "_turn":>10}' for n in names)
              + f'  {modal + "_far":>10}  {"energy":>9}  {"period":>8}  {"max|X-q|":>9}  '
              f'{"max|Xdot-q_dot|":>15}  stable',
              f'  {"[" + units[modal] + "]":>9}  '
              + '  '.join(f'{"[" + units[n] + "]":>10}' for n in names)
              + f'  {"[" + units[modal] + "]":>10}  {"[J]":>9}  {"[s]":>8}  {"[q]":>9}  '
              f'{"[q/s]":>15}']
    lines += [f'  {m["amplitude"]:9.4f}  ' + '  '.join(f'{m["turn"][n]:10.5f}' for n in names)
              + f'  {m["far"][modal]:10.5f}  {m["energy"]:9.4f}  {m["period"]:8.5f}  '
              f'{m["x_error"]:9.2e}  {m["x_dot_error"]:15.2e}  '
              f'{"yes" if m["stable"] else "no"}'
              for m in data['normal_modes']]
    return '\n'.join(lines)


def plot_manifold(path: Path, model: MechanicalModel, embedding: Embedding, orbits) -> Path:
    """Draw the surface ``q_k = X(x_m, x_m_dot)`` over the fit domain with the exact orbits.

    ``q_k`` the first non-modal coordinate (for the swing mode the paper's Fig. 5b: axes
    ``theta`` [rad], ``theta_dot`` [rad/s], ``r`` [m]). Rendered without a display
    (matplotlib's Agg canvas); parent directories are created.
    """
    from matplotlib.figure import Figure

    modal_name, other = embedding.coordinates[:2]
    k = 1 if embedding.modal == 0 else 0    # the first non-modal coordinate, in q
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
    units = dict(zip(model.coordinates, model.units, strict=True))
    axes.set_xlabel(f'{modal_name} [{units[modal_name]}]')
    axes.set_ylabel(f'{modal_name}_dot [{units[modal_name]}/s]')
    axes.set_zlabel(f'{other} [{units[other]}]')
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
        if args.robot_description is not None:
            config = str(args.robot_description)
        model = _model(args, params)
        mode = model.mode(args.mode, args.modal_coordinate)
        fit, amplitudes = model.survey_amplitudes(mode)
        amplitudes = args.amplitudes or amplitudes
        progress(PROG, f'fitting the {mode.name or f"mode {mode.index}"} embedding of the '
                       f'{model.name} (order {args.order})')
        embedding = fit_embedding(model, order=args.order, amplitude=args.amplitude or fit,
                                  mode=mode.index, modal_coordinate=mode.coordinate)
        progress(PROG, f'computing {len(amplitudes)} exact normal modes')
        orbits = nnm_family(model, amplitudes, mode=mode.index,
                            modal_coordinate=mode.coordinate)
        data = report(model, mode, embedding, orbits, config)
        why = poor_fit(model, embedding, orbits)
        if why is not None:
            warn(PROG, why)
        if args.save is not None:
            data['saved'] = str(embedding.save(output_file(args.save)))
        if args.plot is not None:
            data['plot'] = str(plot_manifold(output_file(args.plot), model, embedding, orbits))
    except (SoftlegError, OSError) as err:
        print(f'{PROG}: error: {err}', file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(data, indent=2))
    else:
        print(_text(data, dict(zip(model.coordinates, model.units, strict=True))))
        for key, what in (('saved', 'embedding written to'), ('plot', 'plot written to')):
            if key in data:
                print(f'{what} {data[key]}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
