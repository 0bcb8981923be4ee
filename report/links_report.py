"""REPORT.md section "The leg with link masses": known against unknown links (``make report``).

The paper: "a model taking into account the legs mass should be considered, therefore breaking
the symmetry of (X, Xdot)". Here the simulated leg has links of ``LINK_MASS`` kg and
``LINK_INERTIA`` kg m^2 each, and the controller either knows them (its model and manifold are
the simulated leg's) or not (the paper's massless model), on the ``ideal`` profile (no
dissipation: the links are the only difference) and the ``hardware`` profile (whose links are
unmodelled extras: "known" then tells the controller about them). Runs: ``softleg-experiment``,
headless backend (bit for bit the ROS nodes' commands, ``test/test_experiment.py``), alpha
0.5 N m, 20 s.

Equal swings. With the paper's absolute band ``[21, 22] J`` the informed controller, whose
model energy includes the links' rest energy (``E*`` 20.7210 J against 19.7634 J), holds a
smaller swing than the uninformed one; to compare the actuation at the same swing its band is
raised by ``E*_links - E*_massless`` (row "same band" shows the plain band too). The informed
manifold is fitted over 0.35 rad: beyond 0.4 rad the link-mass manifold bends towards the
straight leg and an order-4 polynomial over 0.5 rad misses the 0.3 rad orbits by 3 mm.

Identified. The seventh run ("hardware, links identified") is the controller on the leg
``softleg-identify`` finds in one ``IDENTIFY_SECONDS`` excitation of the ``hardware`` leg
(``softleg-experiment --excite``; docs/GUIDE.md, "Identified from its bags"), its band raised
by the identified leg's rest energy as the informed one's.

Metrics over the steady state (the last third): the leg's RMS distance to the *true* manifold
``r - X_true(theta, theta_dot)`` (order-6 embedding of the simulated leg over 0.35 rad, within
0.04 mm of its exact orbits), ``r - X`` of the controller's own reference, the RMS of the motor
commands, the model energy ``E(X, Xdot)`` and the true energy, and the median forward and
backward turning points of ``theta``. The command splits into the energy term's share
``alpha tau_E / (2 k)`` on each joint and the PD part (the rest: what holds the leg on the
manifold), each reported as its RMS.

Dissipation floor. Over a steady state the motors put in what the damping and the friction
take: ``k <d . x_dot> = P``, ``P = <c_v |x_dot|^2 + F_c x_dot . tanh(x_dot / v_c)>`` [W]
(the simulated leg's effects at its true joint rates). With the RMS over the samples and both
joints, as the command's, Cauchy-Schwarz gives ``<d . x_dot> <= sqrt(2) d_rms
<|x_dot|^2>^(1/2)``: no motor displacement keeping up that motion has an RMS below
``P / (k sqrt(2 <|x_dot|^2>))`` (:func:`dissipation_floor`; reached by ``d = c x_dot / k``,
the motor lag, 10 ms of a 1.3 s period, ignored), whatever the controller's model.

Usage::

    python -m report.links_report --out runs/links --report REPORT.md \
        --figures docs/figures/links
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from report import section_parser
from report.paper_report import write_section
from softleg_control.bags.leg_metrics import analyze
from softleg_control.bags.reading import load_run
from softleg_control.bags.runs import state_series
from softleg_control.bags.signals import steady_mask, zero_crossings
from softleg_control.errors import SoftlegError
from softleg_control.manifold.embedding import fit_embedding
from softleg_control.manifold.normal_modes import nnm_family
from softleg_control.models.leg import LegModel, LegParameters
from softleg_control.tools.cli import command
from softleg_sim.simulation import settings_from_parameters
from softleg_sim.tools.experiment_cli import main as experiment

BEGIN = '<!-- links:begin -->'
END = '<!-- links:end -->'
LINK_MASS = 0.15
"""Mass of each simulated link [kg] (the ``hardware`` profile's)."""
LINK_INERTIA = 0.0015
"""Inertia of each simulated link about its centre [kg m^2]."""
INFORMED_AMPLITUDE = 0.35
"""Fit domain [rad] of the informed controller's embedding."""
DISTANCE_LIMIT = 0.3e-3
"""Largest RMS distance [m] to the true manifold of a leg that "follows its natural dynamics"."""
COMMAND_RATIO = 0.5
"""Largest command RMS of the informed controller relative to the uninformed one."""
IDENTIFY_SECONDS = 60.0
"""Simulated excitation [s] of the identified run's identification (the issue's "at most
60 s")."""


@dataclass(frozen=True)
class Case:
    """One run of the comparison: a name, the profile and the ``--set`` overrides."""

    name: str
    profile: str
    label: str
    overrides: tuple[str, ...]


def cases() -> list[Case]:
    """The five runs (module docstring); the informed band is raised by ``E*`` of the links."""
    informed = informed_overrides(LegParameters(link_mass=LINK_MASS, link_inertia=LINK_INERTIA))
    both = (f'leg.link_mass={LINK_MASS}', f'leg.link_inertia={LINK_INERTIA}')
    controller = (f'controller.leg.link_mass={LINK_MASS}',
                  f'controller.leg.link_inertia={LINK_INERTIA}')
    simulator = (f'simulator.leg.link_mass={LINK_MASS}',
                 f'simulator.leg.link_inertia={LINK_INERTIA}')
    return [
        Case('ideal-unknown', 'ideal', 'ideal, links unknown', simulator),
        Case('ideal-known', 'ideal', 'ideal, links known', both + informed),
        Case('ideal-known-band', 'ideal', 'ideal, links known, same band',
             both + informed[:1]),
        Case('hardware-unknown', 'hardware', 'hardware, links unknown', ()),
        Case('hardware-known', 'hardware', 'hardware, links known', controller + informed),
    ]


@dataclass(frozen=True)
class LinkMetrics:
    """The comparison's numbers for one run (module docstring; lengths [m], energies [J])."""

    case: Case
    distance_rms: float
    tracking_rms: float
    command_rms: float
    pd_command_rms: float
    energy_command_rms: float
    model_energy: float
    true_energy: float
    forward_turn: float
    backward_turn: float
    amplitude: float
    dissipation_floor: float


def informed_overrides(leg: LegParameters) -> tuple[str, ...]:
    """The informed controller's ``--set``: embedding over 0.35 rad, band raised by ``E*``.

    The band ``[21, 22] J`` of the massless leg moved by ``leg``'s rest energy over the
    massless one's, so that the informed leg holds the uninformed one's swing.
    """
    shift = LegModel(leg).equilibrium_energy() - LegModel().equilibrium_energy()
    return (f'controller.embedding_amplitude={INFORMED_AMPLITUDE}',
            f'controller.energy_lower={21.0 + shift:.4f}',
            f'controller.energy_upper={22.0 + shift:.4f}')


def identified_case(leg_file: Path) -> Case:
    """The run of the controller on the identified leg of ``leg_file`` (softleg-identify's)."""
    from softleg_control.config import leg_parameters, load_parameters

    values = load_parameters(leg_file, 'softleg_controller')
    leg = [f'controller.{name}={value!r}' for name, value in values.items()
           if name.startswith('leg.')]
    return Case('hardware-identified', 'hardware', 'hardware, links identified',
                tuple(leg) + informed_overrides(leg_parameters(values)))


QUIET = ('simulator.effects.position_noise=0.0', 'simulator.effects.encoder_resolution=0.0')
"""The ``hardware`` profile without its sensor noise and encoder steps."""


def quiet(case: Case) -> Case:
    """``case`` without the sensor noise (:data:`QUIET`): the PD part's share of the noise."""
    return Case(f'{case.name}-quiet', case.profile, f'{case.label}, no sensor noise',
                case.overrides + QUIET)


def identify_hardware(out: Path, seconds: float = IDENTIFY_SECONDS) -> Path:
    """Excite the ``hardware`` leg for ``seconds`` [s] and identify it: the leg file written.

    Raises
    ------
    SoftlegError
        If the excitation or the identification fails.
    """
    from softleg_control.identification.cli import main as identify

    if experiment(['--excite', f'{seconds:g}', '--profile', 'hardware', '--out', str(out),
                   '--overwrite']) != 0:
        raise SoftlegError('the identification excitation failed')
    leg_file = out / 'leg.yaml'
    if identify([str(out / 'excite'), '--out', str(leg_file)]) != 0:
        raise SoftlegError(f'softleg-identify of {out / "excite"} failed')
    return leg_file


def true_leg(simulator: dict) -> LegModel:
    """The simulated leg as a model: its own links plus the profile's (alike) extras.

    Raises
    ------
    SoftlegError
        If the profile's lower and upper links differ (no such model).
    """
    settings = settings_from_parameters(simulator)
    leg, e = settings.leg, settings.effects
    if (e.lower_link_mass, e.lower_link_inertia) != (e.upper_link_mass, e.upper_link_inertia):
        raise SoftlegError('the profile\'s lower and upper links differ: no leg model has them')
    return LegModel(LegParameters(
        mass=leg.mass, link_length=leg.link_length, stiffness=leg.stiffness,
        rest_knee_angle=leg.rest_knee_angle, gravity=leg.gravity,
        link_mass=leg.link_mass + e.lower_link_mass,
        link_inertia=leg.link_inertia + e.lower_link_inertia))


def turning_points(t: np.ndarray, theta: np.ndarray, centre: float) -> tuple[float, float]:
    """Median forward (max) and backward (min) turning points of ``theta`` [rad].

    Between consecutive crossings of ``theta = centre`` (hysteresis 0.01 rad) the extreme of
    each half swing.
    """
    times, _ = zero_crossings(t, theta - centre, 0.01)
    forward, backward = [], []
    for start, end in zip(times[:-1], times[1:], strict=True):
        segment = theta[(t >= start) & (t < end)]
        if segment.size:
            if np.mean(segment) > centre:
                forward.append(segment.max())
            else:
                backward.append(segment.min())
    return _median(forward), _median(backward)


def _median(values: list[float]) -> float:
    return float(np.median(values)) if values else math.nan


def dissipation_floor(rates: np.ndarray, simulator: dict) -> float:
    """The smallest command RMS [rad] that keeps up joint ``rates`` (module docstring).

    ``rates`` [rad/s] shape (n, 2), the true ones; ``simulator`` the run's flat simulator
    parameters (its leg's stiffness, its profile's damping and friction).
    """
    settings = settings_from_parameters(simulator)
    e = settings.effects
    power = np.mean(np.sum(e.damping * rates ** 2 + e.coulomb_friction * rates
                           * np.tanh(rates / e.coulomb_velocity), axis=1))
    return float(power / (settings.leg.stiffness
                          * math.sqrt(2.0 * np.mean(np.sum(rates ** 2, axis=1)))))


def measure(case: Case, bag: Path, truths: dict) -> LinkMetrics:
    """The :class:`LinkMetrics` of one recorded run."""
    run = load_run(bag)
    metrics = analyze(run)
    truth = true_leg(run.parameters['simulator'])
    if truth.params not in truths:
        truths[truth.params] = fit_embedding(truth, order=6, amplitude=INFORMED_AMPLITUDE)
    manifold = truths[truth.params]
    series = state_series(run, truth, modal=0)
    steady = steady_mask(run.t)
    distance = series.r[steady] - manifold(series.theta[steady], series.theta_dot[steady])[0]
    commands = run.command[steady_mask((run.command_t_ns - run.t_ns[0]) * 1e-9)]
    # The PD part of the command: the energy term alpha tau_E on theta reaches each joint as
    # J^T (alpha tau_E, 0) = alpha tau_E / 2, a displacement alpha tau_E / (2 k).
    state_steady = steady_mask((run.state_t_ns - run.t_ns[0]) * 1e-9)
    energy_part = (run.state['alpha'] * run.state['tau_E'])[state_steady] / (
        2.0 * truth.params.stiffness)
    pd = np.column_stack([run.state['d1'][state_steady], run.state['d2'][state_steady]])
    pd = pd - energy_part[:, None]
    pd = pd[np.all(np.isfinite(pd), axis=1)]
    energy_part = energy_part[np.isfinite(energy_part)]
    forward, backward = turning_points(run.t[steady], series.theta[steady],
                                       float(truth.equilibrium()[0]))
    return LinkMetrics(case, float(np.sqrt(np.mean(distance ** 2))), metrics.tracking_rms,
                       float(np.sqrt(np.mean(commands ** 2))), float(np.sqrt(np.mean(pd ** 2))),
                       float(np.sqrt(np.mean(energy_part ** 2))),
                       metrics.model_energy_mean,
                       metrics.true_energy_mean, forward, backward, metrics.amplitude,
                       dissipation_floor(run.velocity[steady], run.parameters['simulator']))


def run_cases(out: Path, duration: float) -> list[LinkMetrics]:
    """Run every case with ``softleg-experiment`` into ``out/<case>`` and measure it.

    Then the identified case, on the leg identified into ``out/identify``, and the
    ``hardware`` rows again without the sensor noise (:func:`quiet`).

    Raises
    ------
    SoftlegError
        If a run fails.
    """
    truths: dict = {}
    results = []
    identified = identified_case(identify_hardware(out / 'identify'))
    by_name = {c.name: c for c in cases()}
    for case in cases() + [identified] + [
            quiet(c) for c in (by_name['hardware-unknown'], by_name['hardware-known'],
                               identified)]:
        argv = ['--alpha', '0.5', '--duration', f'{duration:g}', '--profile', case.profile,
                '--backend', 'headless', '--out', str(out / case.name), '--overwrite',
                '--no-figures']
        for override in case.overrides:
            argv += ['--set', override]
        if experiment(argv) != 0:
            raise SoftlegError(f'the {case.name} run failed')
        results.append(measure(case, out / case.name / 'alpha_0.5', truths))
    return results


def write_figure(results: Sequence[LinkMetrics], out: Path, path: Path) -> Path:
    """The asymmetric manifold drawn like the paper's Fig. 5b, with the ideal runs on it.

    Left: the surface ``r = X_true(theta, theta_dot)`` of the link-mass leg with the steady
    trajectories of the informed and the uninformed controller. Right: the section
    ``theta_dot = 0`` (the turning points) of the link-mass and the massless manifold, with the
    exact normal modes' turning points.
    """
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    links = LegModel(LegParameters(link_mass=LINK_MASS, link_inertia=LINK_INERTIA))
    massless = LegModel()
    true_manifold = fit_embedding(links, order=6, amplitude=INFORMED_AMPLITUDE)
    massless_manifold = fit_embedding(massless, order=6, amplitude=INFORMED_AMPLITUDE)
    fig = plt.figure(figsize=(12, 5))
    ax = fig.add_subplot(1, 2, 1, projection='3d')
    radius, angle = np.meshgrid(np.linspace(0.0, 1.0, 20), np.linspace(0.0, 2 * np.pi, 41))
    theta = true_manifold.modal_equilibrium + INFORMED_AMPLITUDE * radius * np.cos(angle)
    rate = true_manifold.frequency * INFORMED_AMPLITUDE * radius * np.sin(angle)
    ax.plot_surface(theta, rate, true_manifold(theta, rate)[0], alpha=0.3, color='tab:gray',
                    linewidth=0)
    for result in results:
        if result.case.name in ('ideal-known', 'ideal-unknown'):
            run = load_run(out / result.case.name / 'alpha_0.5')
            series = state_series(run, links, modal=0)
            steady = steady_mask(run.t)
            ax.plot(series.theta[steady], series.theta_dot[steady], series.r[steady], lw=0.7,
                    label=result.case.label)
    ax.set_xlabel('theta [rad]')
    ax.set_ylabel('theta_dot [rad/s]')
    ax.set_zlabel('r [m]')
    ax.set_title('the link-mass leg\'s Eigenmanifold, ideal runs')
    ax.legend(fontsize='small')
    ax2 = fig.add_subplot(1, 2, 2)
    span = np.linspace(-0.33, 0.33, 200)
    ax2.plot(span, 1e3 * true_manifold(span, 0.0 * span)[0], label='links 0.15 kg: X(theta, 0)')
    ax2.plot(span, 1e3 * massless_manifold(span, 0.0 * span)[0], '--',
             label='massless: X(theta, 0)')
    theta_star = links.equilibrium()[0]
    orbits = nnm_family(links, [turn - theta_star for turn in (0.1, 0.2, 0.3, -0.1, -0.2, -0.3)],
                        samples=5)
    ax2.plot([o.theta_turn for o in orbits], [1e3 * o.r_turn for o in orbits], 'k.',
             label='exact normal modes (turning points)')
    ax2.axvline(theta_star, color='k', lw=0.5, ls=':')
    ax2.set_xlabel('theta at rest [rad]')
    ax2.set_ylabel('r [mm]')
    ax2.set_title('turning points: the links break the symmetry')
    ax2.legend(fontsize='small')
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def links_section(results: Sequence[LinkMetrics], figure: Path) -> str:
    """Markdown of the section (without the markers); the verdicts are computed here."""
    by_name = {r.case.name: r for r in results}
    lines = [
        '## The leg with link masses',
        '',
        'Generated by `make report` (`python -m report.links_report`): '
        f'links of {LINK_MASS:g} kg and {LINK_INERTIA:g} kg m^2 each on the simulated leg; '
        'alpha 0.5 N m, 20 s, headless runs; steady state = the last third. "Known": the '
        'controller\'s model and manifold have the links (fitted over '
        f'{INFORMED_AMPLITUDE:g} rad, band raised by the links\' rest energy so that both hold '
        'the same swing); "unknown": the paper\'s massless model; "identified": the leg '
        f'softleg-identify finds in one {IDENTIFY_SECONDS:g} s excitation of the `hardware` '
        'leg, told nothing of its links.',
        '',
        '| run | to true manifold rms [mm] | r - X rms [mm] | command rms [mrad] '
        '| PD part rms [mrad] | energy part rms [mrad] | dissipation floor [mrad] | E(X) [J] '
        '| E true [J] | forward turn [rad] | backward turn [rad] |',
        '|---|---|---|---|---|---|---|---|---|---|---|',
    ]
    for r in results:
        lines.append(
            f'| {r.case.label} | {1e3 * r.distance_rms:.3f} | {1e3 * r.tracking_rms:.3f} '
            f'| {1e3 * r.command_rms:.3f} | {1e3 * r.pd_command_rms:.3f} '
            f'| {1e3 * r.energy_command_rms:.3f} | {1e3 * r.dissipation_floor:.3f} '
            f'| {r.model_energy:.3f} | {r.true_energy:.3f} '
            f'| {r.forward_turn:+.4f} | {r.backward_turn:+.4f} |')
    yes = {True: 'reproduced', False: '**not reproduced**'}
    rows = ['', '| claim | measured | verdict |', '|---|---|---|']
    pairs = [('ideal', 'knowing', 'known'), ('hardware', 'knowing', 'known')]
    if 'hardware-identified' in by_name:
        pairs.append(('hardware', 'identifying', 'identified'))
    for profile, verb, kind in pairs:
        known, unknown = by_name[f'{profile}-{kind}'], by_name[f'{profile}-unknown']
        ratio = known.command_rms / unknown.command_rms
        pd_ratio = known.pd_command_rms / unknown.pd_command_rms
        rows.append(
            f'| {profile}: {verb} the links, the leg follows its natural manifold '
            f'(<= {1e3 * DISTANCE_LIMIT:g} mm) | {1e3 * known.distance_rms:.3f} mm {kind}, '
            f'{1e3 * unknown.distance_rms:.3f} mm unknown | '
            f'{yes[known.distance_rms <= DISTANCE_LIMIT]} |')
        rows.append(
            f'| {profile}: following the natural dynamics costs less actuation (command rms '
            f'{kind} <= {COMMAND_RATIO:g} x unknown) | {ratio:.2f} x at swings '
            f'{known.amplitude:.3f} / {unknown.amplitude:.3f} rad | '
            f'{yes[ratio <= COMMAND_RATIO]} |')
        rows.append(
            f'| {profile}: the PD part (what holds the leg on the manifold) costs less '
            f'({kind} <= {COMMAND_RATIO:g} x unknown) | {pd_ratio:.2f} x | '
            f'{yes[pd_ratio <= COMMAND_RATIO]} |')
    lines += rows
    ideal_known, hardware = by_name['ideal-known'], by_name['hardware-known']
    hardware_lower = float(next(o for o in hardware.case.overrides
                                if o.startswith('controller.energy_lower=')).split('=')[1])
    below = hardware.model_energy < hardware_lower
    pd_ratio = hardware.pd_command_rms / by_name['hardware-unknown'].pd_command_rms
    lines += [
        '',
        f'![the link-mass manifold and its turning points]({figure.as_posix()})',
        '',
        f'The links lean the equilibrium forward and make the manifold asymmetric: the informed '
        f'leg turns at {ideal_known.forward_turn:+.3f} and {ideal_known.backward_turn:+.3f} '
        f'rad, not at opposite angles. On `hardware` the model energy stays '
        f'{"below" if below else "in"} the informed band '
        f'(lower end {hardware_lower:.3f} J): the energy term works against the dissipation '
        f'{"all the time and dominates the command" if below else "only at times"}; '
        f'the PD part falls to {pd_ratio:.2f} x. '
        f'With the plain band (row "same band") the informed '
        f'model\'s energy includes the links\' rest energy, so the same [21, 22] J is a smaller '
        f'swing ({by_name["ideal-known-band"].amplitude:.3f} rad). On `hardware` the distance '
        'to the true manifold includes what the manifold does not model: friction, the motor '
        'lag and the sensor noise.',
    ]
    unknown = by_name['hardware-unknown']
    informed = [r for r in (hardware, by_name.get('hardware-identified')) if r is not None]
    lines += [
        '',
        'The command is the energy term\'s share (`alpha tau_E / (2 k)` on each joint) plus '
        'the PD part. On `hardware` the energy part, which replaces what the dissipation takes '
        'and no model of the links removes, is '
        f'{1e3 * unknown.energy_command_rms:.3f} mrad RMS unknown and '
        + ', '.join(f'{1e3 * r.energy_command_rms:.3f} {r.case.name.split("-")[1]}'
                    for r in informed)
        + '; the PD part, what the model changes, is '
        f'{1e3 * unknown.pd_command_rms:.3f} mrad unknown and '
        + ', '.join(f'{1e3 * r.pd_command_rms:.3f} {r.case.name.split("-")[1]} '
                    f'({r.pd_command_rms / unknown.pd_command_rms:.2f} x)' for r in informed)
        + '.',
    ]
    target = COMMAND_RATIO * unknown.command_rms
    floors = [r.dissipation_floor for r in informed]
    lines += [
        '',
        'Column "dissipation floor": the smallest command RMS that keeps up the run\'s motion '
        'against the damping and the friction (the dissipated power over the stiffness times '
        'the joint rates\' RMS, Cauchy-Schwarz: report/links_report.py), whatever the model. '
        f'On `hardware` it is {1e3 * unknown.dissipation_floor:.3f} mrad unknown and '
        + ', '.join(f'{1e3 * r.dissipation_floor:.3f} {r.case.name.split("-")[1]}'
                    for r in informed)
        + f'; {COMMAND_RATIO:g} x the unknown run\'s command is {1e3 * target:.3f} mrad, '
        + ('below the informed runs\' floor: no controller holding the same swing meets the '
           'whole-command claim on `hardware`, with any model; the energy law\'s pulses spend '
           + ', '.join(f'{r.energy_command_rms / r.dissipation_floor:.2f}'
                       for r in informed)
           + ' x the floor.'
           if min(floors) > target else 'above the informed runs\' floor.'),
    ]
    quiet_rows = [by_name.get(f'{name}-quiet') for name in
                  ('hardware-unknown', 'hardware-known', 'hardware-identified')]
    if all(quiet_rows):
        still, known_quiet, identified_quiet = quiet_rows
        lines += [
            '',
            'Without the sensor noise and the encoder steps (rows "no sensor noise") the PD part '
            f'is {1e3 * still.pd_command_rms:.3f} mrad unknown, '
            f'{1e3 * known_quiet.pd_command_rms:.3f} known '
            f'({known_quiet.pd_command_rms / still.pd_command_rms:.2f} x) and '
            f'{1e3 * identified_quiet.pd_command_rms:.3f} identified '
            f'({identified_quiet.pd_command_rms / still.pd_command_rms:.2f} x): the '
            'manifold-forcing part '
            + (f'meets <= {COMMAND_RATIO:g} x, and the rest of the PD part on `hardware` is '
               'the controller\'s answer to the noise'
               if identified_quiet.pd_command_rms <= COMMAND_RATIO * still.pd_command_rms
               else f'misses <= {COMMAND_RATIO:g} x')
            + '. The whole command is '
            f'{identified_quiet.command_rms / still.command_rms:.2f} x even so: the energy '
            'part does not change with the model.',
        ]
    return '\n'.join(lines) + '\n'


@command
def main(argv: Sequence[str] | None = None) -> int:
    """Run the comparison and write its section of the report; returns the exit status."""
    parser = section_parser('links', __doc__)
    parser.add_argument('--duration', type=float, default=20.0, help='simulated time [s]')
    args = parser.parse_args(argv)
    try:
        results = run_cases(args.out, args.duration)
        figure = args.figures / 'link_manifold.png'
        write_figure(results, args.out, args.report.parent / figure)
        write_section(args.report, BEGIN, END, links_section(results, figure))
    except (SoftlegError, OSError, KeyError) as err:
        print(f'links_report: error: {err}', file=sys.stderr)
        return 1
    print(f'wrote {args.report} (link-mass section) and {figure}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
