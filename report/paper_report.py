"""REPORT.md section on the paper's experiment, from two recorded sweeps (``make report``).

Reads the ``summary.json`` and bags that ``softleg-experiment`` wrote for the ``hardware`` alpha
sweep and for an ``ideal`` (no dissipation) run, checks the paper's four findings on them, and
writes the section between the markers ``<!-- paper:begin -->`` and ``<!-- paper:end -->`` of
the report (other sections of the file are kept). The findings are computed from the data; the
verdict column says whether the simulation agrees.

Usage::

    python -m report.paper_report --hardware runs/report/hardware \
        --ideal runs/report/ideal --report REPORT.md --figures docs/figures/paper
"""

from __future__ import annotations

import json
import shutil
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from report import section_parser
from softleg_control.bags.reading import load_run
from softleg_control.bags.runs import controller_parameters, run_model, state_series
from softleg_control.bags.signals import zero_crossings
from softleg_control.errors import SoftlegError
from softleg_control.tools.cli import command

BEGIN = '<!-- paper:begin -->'
END = '<!-- paper:end -->'
PAPER_TRANSIENT = 2.0
"""The paper's transient at alpha = 0.5 N m [s] ("a short transient lasting for about 2 s")."""

SPREAD_LIMIT = 0.05
"""Largest relative spread of the steady half-cycle peaks of a "stable, repeatable" swing."""

TRACKING_LIMIT = 1e-3
"""Largest steady ``r - X`` RMS [m] of a swing "close to the manifold"."""


def load_summary(directory: Path) -> dict[str, Any]:
    """The ``summary.json`` of a sweep directory.

    Raises
    ------
    SoftlegError
        If the file is missing or not JSON.
    """
    path = directory / 'summary.json'
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as err:
        raise SoftlegError(f'could not read sweep summary {str(path)!r}: {err}') from err


def peak_spread(bag: Path) -> float:
    """Largest relative spread ``(max - min) / median`` of the steady turning points of theta.

    Forward and backward turning points apart (the extremes of each half swing between
    crossings of theta = 0, dead band 5 % of the largest swing): unmodelled link masses make the
    two directions differ by design, which says nothing about repeatability. Steady state: the
    last third of the run, as in the analysis. A small spread means the oscillation repeats
    itself swing after swing.
    """
    run = load_run(bag)
    series = state_series(run, run_model(run))
    t, theta = run.t, series.q[series.modal]
    times, _ = zero_crossings(t, theta, 0.05 * float(np.max(np.abs(theta))))
    start = t[-1] - (t[-1] - t[0]) / 3.0
    turns: dict[bool, list[float]] = {True: [], False: []}
    for a, b in zip(times[:-1], times[1:], strict=True):
        segment = theta[(t >= a) & (t < b)]
        if a >= start and segment.size:
            forward = bool(np.mean(segment) > 0.0)
            turns[forward].append(abs(segment.max() if forward else segment.min()))
    spreads = [(max(v) - min(v)) / float(np.median(v)) for v in turns.values() if len(v) >= 2]
    return float(max(spreads)) if spreads else float('nan')


def _monotone(values: Sequence[float]) -> bool:
    return all(b > a for a, b in zip(values[:-1], values[1:], strict=True))


@dataclass(frozen=True)
class SweepFacts:
    """What the prose of the section cites from the runs' parameters (not fixed text).

    Attributes
    ----------
    window : tuple of float
        The controller's gate ``[window_lower, window_upper]`` [rad].
    initial_theta : float
        The simulated leg's initial swing angle [rad].
    link_mass, link_inertia : float
        The simulated links' mass [kg] and inertia [kg m^2] (lower link; leg's own plus the
        profile's extras).
    modelled_link_mass : float
        The link mass the controller's model knows [kg].
    """

    window: tuple[float, float]
    initial_theta: float
    link_mass: float
    link_inertia: float
    modelled_link_mass: float

    @classmethod
    def of_bag(cls, bag: Path) -> SweepFacts:
        """The facts of one recorded run (its ``custom_data``)."""
        from softleg_sim.simulation import settings_from_parameters

        run = load_run(bag)
        settings = settings_from_parameters(run.parameters.get('simulator', {}))
        controller = controller_parameters(run)
        leg, effects = settings.leg, settings.effects
        return cls(window=(float(controller.get('window_lower', -0.1)),
                           float(controller.get('window_upper', 0.1))),
                   initial_theta=settings.initial[0],
                   link_mass=leg.link_mass + effects.lower_link_mass,
                   link_inertia=leg.link_inertia + effects.lower_link_inertia,
                   modelled_link_mass=run_model(run).params.link_mass)


def paper_section(hardware: dict[str, Any], ideal: dict[str, Any], spreads: dict[str, float],
                  figures: Path, band: tuple[float, float], facts: SweepFacts) -> str:
    """Markdown of the paper-reproduction section (without the markers).

    Findings (1) and (2) compare the model energy ``E(X, Xdot)`` with the band, as the paper's
    regulator does; (3) needs peaks within :data:`SPREAD_LIMIT` and ``r - X`` RMS within
    :data:`TRACKING_LIMIT` (and says "slower" past :data:`PAPER_TRANSIENT`); (4) the ideal
    run's model energy inside the band. Each verdict can fail.
    """
    e_lower, e_upper = band
    runs = sorted(hardware['runs'], key=lambda run: run['alpha'])
    alphas = [run['alpha'] for run in runs]
    lines = [
        '## The paper\'s experiment, in simulation',
        '',
        'Generated by `make report` (`softleg-experiment` runs, then '
        '`python -m report.paper_report`); the verdicts are computed from the runs.',
        '',
        f'`hardware` profile (viscous and Coulomb joint friction, link masses, motor lag, sensor '
        f'noise and quantization), bang-bang regulator, band [{e_lower:g}, {e_upper:g}] J, '
        f'{hardware["duration"]:g} s per run, `{hardware["backend"]}` backend '
        f'({hardware["mode"]}); steady state = the last third of each run.',
        '',
        'Energies: `E(X, Xdot)` is the controller model\'s energy on the manifold, what the '
        'regulator compares with the band (the paper\'s comparison); *true* is the simulated '
        'leg\'s own mechanical energy (links included, from the run\'s simulator parameters).',
        '',
        '| alpha [N m] | amplitude [rad] | period [s] | transient t90 [s] | E(X) mean [J] '
        '| E(X) max [J] | E true mean [J] | r - X rms [mm] | peak spread [%] |',
        '|---|---|---|---|---|---|---|---|---|',
    ]
    for run in runs:
        lines.append(
            f'| {run["alpha"]:g} | {run["amplitude"]:.4f} | {run["period"]:.4f} '
            f'| {run["transient_time"]:.2f} | {run["model_energy_mean"]:.3f} '
            f'| {run["model_energy_max"]:.3f} | {_number(run["true_energy_mean"], 3)} '
            f'| {1e3 * run["tracking_rms"]:.2f} | {100 * spreads[run["name"]]:.1f} |')
    energy_max = max(run['model_energy_max'] for run in runs)
    energies = [run['model_energy_mean'] for run in runs]
    amplitudes = [run['amplitude'] for run in runs]
    at_half = min(runs, key=lambda run: abs(run['alpha'] - 0.5))
    ideal_run = ideal['runs'][0]
    # (4) is about the leg's energy: the true one (the ideal leg is the controller's model, so
    # this is the model energy of the true state); the controller's own estimate E(X, Xdot)
    # from filtered rates ripples around it and is shown beside.
    in_band = (e_lower <= ideal_run['true_energy_min']
               and ideal_run['true_energy_max'] <= e_upper)
    worst_spread = max(spreads.values())
    worst_tracking = max(run['tracking_rms'] for run in runs)
    slower = at_half['transient_time'] > PAPER_TRANSIENT
    steady = worst_spread <= SPREAD_LIMIT and worst_tracking <= TRACKING_LIMIT
    yes = {True: 'reproduced', False: '**not reproduced**'}
    lo, hi = facts.window
    lines += [
        '',
        '| paper\'s finding | in simulation | verdict |',
        '|---|---|---|',
        f'| (1) with dissipation E- is not reached; each alpha settles at its own energy '
        f'| highest energy of any run {energy_max:.3f} J < E- = {e_lower:g} J; steady energies '
        f'{", ".join(f"{e:.2f}" for e in energies)} J | '
        f'{yes[energy_max < e_lower and len(set(np.round(energies, 2))) == len(energies)]} |',
        f'| (2) larger alpha, larger oscillation and higher energy '
        f'| amplitude {amplitudes[0]:.3f} -> {amplitudes[-1]:.3f} rad over alpha '
        f'{alphas[0]:g} -> {alphas[-1]:g} N m, both increasing | '
        f'{yes[_monotone(amplitudes) and _monotone(energies)]} |',
        f'| (3) short transient (about {PAPER_TRANSIENT:g} s at alpha = 0.5), then a stable, '
        f'repeatable oscillation close to the manifold '
        f'| t90 = {at_half["transient_time"]:.2f} s at alpha = {at_half["alpha"]:g}; peaks '
        f'within {100 * worst_spread:.1f} % of each other (limit {100 * SPREAD_LIMIT:g} %); '
        f'r - X rms <= {1e3 * worst_tracking:.2f} mm (limit {1e3 * TRACKING_LIMIT:g} mm) '
        f'| {yes[False] if not steady else "reproduced, slower" if slower else yes[True]} |',
        f'| (4) without dissipation (`ideal`) the band is reached and held '
        f'| alpha = {ideal_run["alpha"]:g}, {ideal["duration"]:g} s: steady energy '
        f'{ideal_run["true_energy_min"]:.3f} .. {ideal_run["true_energy_max"]:.3f} J (the '
        f'controller\'s estimate E(X) {ideal_run["model_energy_min"]:.3f} .. '
        f'{ideal_run["model_energy_max"]:.3f} J), amplitude {ideal_run["amplitude"]:.3f} rad '
        f'| {yes[in_band]} |',
        '',
        f'![theta and r with the manifold reference]({figures.as_posix()}/fig4_{at_half["name"]}'
        f'.png)',
        '',
        f'![body path for every alpha]({figures.as_posix()}/fig5a_cartesian.png)'
        f' ![trajectories on the manifold]({figures.as_posix()}/fig5b_manifold.png)',
        '',
        f'![energy with the band]({figures.as_posix()}/energy.png)',
        '',
        '### Where the simulation differs from the paper, and why',
        '',
        '- The leg is not DLR\'s: `docs/MODEL.md` fixes illustrative parameters calibrated so '
        'that the paper\'s band lies on a moderate swing, and the `hardware` profile\'s friction '
        'is calibrated so that, as in the paper, no alpha reaches E-. Absolute amplitudes and '
        'energies are therefore those of this model, not of the experiment; the trends are the '
        'comparison.',
        f'- The transient {"is longer than" if slower else "is within"} the paper\'s '
        f'{PAPER_TRANSIENT:g} s: energy enters only through the [{lo:g}, {hi:g}] rad window, at '
        f'most alpha ({hi:g} - ({lo:g})) per swing, and the simulated leg starts from a '
        f'{facts.initial_theta:g} rad offset at rest; the paper gives neither its window nor its '
        'initial state.',
        f'- The simulated links carry {facts.link_mass:g} kg and {facts.link_inertia:g} kg m^2 '
        f'each; the controller\'s model knows {facts.modelled_link_mass:g} kg of it: the '
        'asymmetry the paper points to, left unmodelled here as in the paper. The manifold '
        'error is measured against the embedding the controller uses; "The leg with link '
        'masses" below measures what modelling them buys.',
    ]
    return '\n'.join(lines) + '\n'


def _number(value, digits: int) -> str:
    """``value`` with ``digits`` decimals, ``-`` when it is missing or NaN."""
    return '-' if value is None or value != value else f'{value:.{digits}f}'


def replace_between(text: str, begin: str, end: str, section: str) -> str:
    """``text`` with the part between the markers ``begin`` and ``end`` replaced (or appended).

    Everything outside the markers is kept.
    """
    block = f'{begin}\n{section}{end}\n'
    if begin in text and end in text:
        head, rest = text.split(begin, 1)
        tail = rest.split(end, 1)[1].lstrip('\n')
        return head + block + ('\n' + tail if tail else '')
    header = '' if text.strip() else '# softleg report\n\n'
    return text + ('\n' if text and not text.endswith('\n') else '') + header + block


def write_section(path: Path, begin: str, end: str, section: str) -> None:
    """Write ``section`` between the markers ``begin`` and ``end`` of the report ``path``.

    The rest of the file is kept (:func:`replace_between`); a missing file is created.
    """
    text = path.read_text() if path.exists() else ''
    path.write_text(replace_between(text, begin, end, section))


def replace_section(text: str, section: str) -> str:
    """``text`` with the paper section (:data:`BEGIN` .. :data:`END`) replaced or appended."""
    return replace_between(text, BEGIN, END, section)


@command
def main(argv: Sequence[str] | None = None) -> int:
    """Write the paper section of the report; returns the exit status."""
    parser = section_parser('paper', __doc__, runs=False)
    parser.add_argument('--hardware', type=Path, required=True, help='hardware sweep directory')
    parser.add_argument('--ideal', type=Path, required=True, help='ideal run directory')
    parser.add_argument('--band', type=float, nargs=2, default=(21.0, 22.0), metavar=('E-', 'E+'))
    args = parser.parse_args(argv)
    try:
        hardware, ideal = load_summary(args.hardware), load_summary(args.ideal)
        spreads = {run['name']: peak_spread(Path(run['bag'])) for run in hardware['runs']}
        target = args.report.parent / args.figures
        target.mkdir(parents=True, exist_ok=True)
        facts = SweepFacts.of_bag(Path(hardware['runs'][0]['bag']))
        section = paper_section(hardware, ideal, spreads, args.figures, tuple(args.band),
                                facts)
        for png in sorted((args.hardware / 'figures').glob('*.png')):
            if f'{args.figures.as_posix()}/{png.name}' in section:  # only the figures shown
                shutil.copyfile(png, target / png.name)
        write_section(args.report, BEGIN, END, section)
    except (SoftlegError, OSError, KeyError, IndexError) as err:
        print(f'paper_report: error: {err}', file=sys.stderr)
        return 1
    print(f'wrote {args.report} (paper section) and figures in {target}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
