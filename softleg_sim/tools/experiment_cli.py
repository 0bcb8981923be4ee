"""``softleg-experiment``: the paper's alpha sweep, every run recorded to MCAP and analysed.

Each run (one per ``--alpha``) simulates the leg from the same initial state for ``--duration``
seconds under the Eigenmanifold controller and writes the bag ``OUT/alpha_<alpha>``; then the
runs are analysed (:mod:`softleg_control.bags.analysis`): a table on screen, ``OUT/summary.json``
and the figures in ``OUT/figures``.

Backends
--------
``ros`` (default)
    The three ROS 2 nodes in this process, talking over DDS as separate processes would
    (:func:`softleg_sim.experiment.ros_nodes.run_ros`). Lockstep by default; ``--realtime``
    paces the simulator by the wall clock.
``headless``
    The same cores in one Python loop, in the order the lockstep nodes run them, writing the
    same topics with the same stamps to the same kind of bag
    (:func:`softleg_sim.experiment.headless.run_headless`). For fast sweeps; for the same seed
    its joint states equal the ROS lockstep run's.

Parameters come from ``config/softleg.yaml`` (``--config``;
:mod:`softleg_sim.experiment.runs`); ``--alpha``, ``--duration``, ``--profile``, ``--seed``
override them, and ``--set controller.kp=300`` / ``--set simulator.initial.theta=0.1`` any
other (values in YAML syntax). ``--set leg.link_mass=0.15`` sets the leg of both nodes (the
``/**`` section: the controller knows the links), ``--set simulator.leg.link_mass=0.15`` the
simulated leg's only (links unknown to the controller).

What runs for a robot unless told is its model's
(:attr:`~softleg_control.models.base.MechanicalModel.runs`: parameter file, duration, the alpha
sweep or one run by mode, default amplitudes). ``--robot quadruped --mode M --amplitude A``
runs the soft quadruped (``docs/MODEL.md`` section 9; parameters from ``config/quadruped.yaml``
unless ``--config``): one run ``M_A`` on MuJoCo from rest at the equilibrium, the adaptive law
targeting the energy of the mode's exact normal mode of amplitude ``A`` (x [m] for sway, z [m]
for heave, psi [rad] for pitch; defaults 0.05, 0.01, 0.02; ``A > 0``: for an energy band
instead, ``--set controller.amplitude_target=0.0`` with the band and the fit domain by
``--set``), the embedding fitted over twice ``A``. Its bag also holds ``/body/odometry`` and
``/feet/contacts``, from which its table and ``summary.json`` entry come
(:func:`~softleg_control.bags.quadruped_metrics.analyze_quadruped`: amplitude about the
equilibrium, period and the exact one, energies, distance to the manifold, the other modes'
share, foot normal force, slip) with one line on the amplitude against ``A``.

``--robot-description FILE [--springs FILE] --mode N --amplitude A`` runs any robot given by
its description instead (a floating base stands on a floor; its summary adds the feet's
``min_normal_force`` and ``slip``) (a URDF/MJCF with springs: no code; parameters from
``config/description.yaml`` unless ``--config``): one run ``N_A`` on MuJoCo
(:class:`~softleg_sim.description.DescriptionSimulation`) from rest at its equilibrium, mode
``N`` (1-based index in ascending linear frequency, or a declared name; default the model's),
the adaptive law targeting the exact normal mode of amplitude ``A`` of the modal coordinate
(its unit), the embedding fitted over twice ``A``. Its table and ``summary.json`` entry
(:func:`~softleg_control.bags.description_metrics.analyze_description`: ``amplitude_reached``,
``period``, ``period_exact``, ``manifold_distance``, ``energy``, ...) come from its joint
states, with one line on them against the exact normal mode.

Output safety: each run's bag directory is made by that run (``os.mkdir``; a name taken, even
by another process meanwhile, is refused and left alone), ``summary.json`` and the figures are
written to temporary names and renamed, and an earlier sweep's summary and figures stay until
this sweep's are in place. A write that fails (a full disk) ends the sweep with one line
naming the path and the free space; the chunks of the bag that reached the disk are kept for
``softleg-record --recover``, and the run's parameters with them (written at the bag's start).

``--study all|dissipation|amplitude|push`` runs the studies beyond the paper instead
(:mod:`softleg_sim.tools.studies`: headless, no bags), ``--report`` / ``--figure-dir`` placing
their section and figures; the runs are tasks of a Dask cluster, local (``--workers``) or at
``--scheduler``, as ``softleg-sweep``'s (:mod:`softleg_sim.tools.sweep`).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from softleg_control.bags.analysis import analyze_bag
from softleg_control.bags.description_metrics import DescriptionMetrics
from softleg_control.bags.description_metrics import target_line as description_line
from softleg_control.bags.figures import write_figures
from softleg_control.bags.live import DEFAULT_PORT
from softleg_control.bags.quadruped_metrics import QuadrupedMetrics
from softleg_control.bags.reading import load_run
from softleg_control.bags.recording import bag_files, remove_bag
from softleg_control.errors import SoftlegError
from softleg_control.models import DEFAULT_ROBOT, available_models, companion
from softleg_control.tools.cli import command
from softleg_control.tools.output import output_folder, write_text
from softleg_sim.experiment.headless import run_headless
from softleg_sim.experiment.ros_nodes import run_ros
from softleg_sim.experiment.runs import (
    STOP,
    Interrupted,
    RunOutcome,
    RunSpec,
    build_specs,
    run_robot,
)

__all__ = ['main', 'band_line', 'target_line']

DEFAULT_ALPHAS = (0.2, 0.3, 0.5, 0.7, 0.9)
"""The paper's alpha values [N m]."""


SWEEP_ONLY = ('alpha', 'duration', 'profile', 'seed', 'backend', 'realtime', 'set', 'no_figures',
              'robot', 'robot_description', 'springs', 'mode', 'amplitude', 'live', 'excite')
"""Options of the sweep that ``--study`` refuses (the studies fix their own runs)."""


STUDY_ONLY = ('report', 'figure_dir', 'scheduler', 'workers')
"""Options of ``--study`` that the sweep refuses."""


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='softleg-experiment',
        description='Run the alpha sweep in simulation, record each run, analyse the bags.')
    parser.add_argument('--alpha', type=float, nargs='+', default=list(DEFAULT_ALPHAS),
                        help='energy gains [N m], one run each (default: the paper\'s)')
    parser.add_argument('--duration', type=float, default=None,
                        help='simulated time per run [s] (default 15, the quadruped 35; 0: '
                             'until Ctrl-C, which keeps the finished runs and the closed '
                             'partial bag)')
    parser.add_argument('--profile', choices=('hardware', 'ideal'), default=None,
                        help="plant effects preset (default the config's: hardware for the "
                             'leg, ideal for the quadruped)')
    parser.add_argument('--robot', choices=available_models(), default=None,
                        help=f'the robot (default {DEFAULT_ROBOT}: the alpha sweep; '
                             'quadruped: one run of --mode at --amplitude on MuJoCo)')
    parser.add_argument('--robot-description', type=Path, default=None, metavar='FILE',
                        help='instead of --robot: the robot of this URDF/MJCF (fixed base), one '
                             'run of --mode at --amplitude on MuJoCo (config/description.yaml)')
    parser.add_argument('--springs', type=Path, default=None, metavar='FILE',
                        help='--robot-description: its springs YAML (default: the springs in '
                             'the description)')
    parser.add_argument('--mode', default=None,
                        help='a robot run by mode (the quadruped, a description): the mode '
                             'excited, its 1-based index in ascending linear frequency or a '
                             "declared name (the quadruped's sway, heave, pitch; default the "
                             "config's, else the model's)")
    parser.add_argument('--amplitude', type=float, default=None,
                        help="a robot run by mode: the target of the mode's modal coordinate "
                             'about the equilibrium [rad or m], > 0 (the quadruped: sway 0.05 '
                             'm, heave 0.01 m, pitch 0.02 rad by default; a description needs '
                             'it)')
    parser.add_argument('--seed', type=int, default=None, help='sensor noise seed')
    parser.add_argument('--backend', choices=('ros', 'headless'), default=None,
                        help='ROS nodes (default; --excite: headless) or one Python loop '
                             'without DDS')
    parser.add_argument('--realtime', action='store_true',
                        help='ROS backend: pace the simulator by the wall clock')
    parser.add_argument('--live', type=int, nargs='?', const=DEFAULT_PORT, default=None,
                        metavar='PORT',
                        help='headless backend: stream each run while it runs, in real time, '
                             'on a Foxglove WebSocket ws://localhost:PORT (default '
                             f'{DEFAULT_PORT}; subprotocol foxglove.sdk.v1: the current '
                             'Foxglove app connects, Lichtblick and older Foxglove Studio '
                             'do not)')
    parser.add_argument('--out', type=Path, default=Path('runs/experiment'),
                        help='output directory (default runs/experiment)')
    parser.add_argument('--config', default='softleg.yaml', help='parameter file')
    parser.add_argument('--set', action='append', default=[], metavar='GROUP.NAME=VALUE',
                        help='override a parameter: controller.kp=300, simulator.seed=3, '
                             'leg.link_mass=0.15 (both nodes)')
    parser.add_argument('--no-figures', action='store_true', help='skip the figures')
    parser.add_argument('--overwrite', action='store_true',
                        help='replace bags of the same runs left in OUT by an earlier sweep')
    parser.add_argument('--excite', type=float, default=None, metavar='SECONDS',
                        help='instead of the sweep: one run of the identification excitation '
                             '(softleg_control/identification/excite.py; the leg, or the '
                             '--robot-description robot), headless unless --backend ros '
                             '(the simulator node against an excitation node), to the bag '
                             'OUT/excite for softleg-identify')
    parser.add_argument('--study', nargs='+', choices=('all', 'dissipation', 'amplitude', 'push'),
                        help='instead of the sweep: the studies beyond the paper, headless '
                             '(softleg_sim/tools/studies.py); results in OUT/studies.json')
    parser.add_argument('--report', type=Path, default=None,
                        help='--study: Markdown file to write the "Beyond the paper" section to')
    parser.add_argument('--figure-dir', type=Path, default=None,
                        help='--study: directory of the figures (default OUT/figures)')
    parser.add_argument('--scheduler', default=None, metavar='tcp://HOST:PORT',
                        help='--study: the Dask scheduler of the runs (default: a local '
                             'cluster, as softleg-sweep)')
    parser.add_argument('--workers', type=int, default=None,
                        help='--study: worker processes of the local cluster (default: the '
                             'cores)')
    return parser


class _Refused(Exception):
    """What the sweep refuses before any run: the message goes to stderr, exit status 2."""


@command
def main(argv: Sequence[str] | None = None) -> int:
    """Console script ``softleg-experiment``; 0 when every run completes, 1 otherwise."""
    parser = _parser()
    args = parser.parse_args(argv)
    _check_options(parser, args)
    if args.study:
        return _studies(args)
    if args.excite is not None:
        from softleg_control.identification.excite import experiment_excite

        args.backend = args.backend or 'headless'
        return experiment_excite(args, build_specs, run_robot, _ros_context)
    args.backend = args.backend or 'ros'
    try:
        return _sweep(parser, args)
    except _Refused as refused:
        print(f'softleg-experiment: {refused}', file=sys.stderr)
        return 2


def _check_options(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """Refuse (``parser.error``) the sweep's options with ``--study`` and the studies' without."""
    given = [name for name, value in vars(args).items() if value != parser.get_default(name)]
    sweep_only = [f'--{name.replace("_", "-")}' for name in given if name in SWEEP_ONLY]
    study_only = [f'--{name.replace("_", "-")}' for name in given if name in STUDY_ONLY]
    if args.study and sweep_only:
        parser.error(f'{", ".join(sweep_only)}: not an option of --study (the studies fix their '
                     'own runs)')
    if not args.study and study_only:
        parser.error(f'{", ".join(study_only)}: only with --study')


def _studies(args: argparse.Namespace) -> int:
    """``--study``: the studies beyond the paper, on a Dask cluster (:mod:`.studies`)."""
    from softleg_sim.tools.studies import STUDIES, run_studies
    from softleg_sim.tools.sweep import dask_client

    names = STUDIES if 'all' in args.study else tuple(args.study)
    try:
        with dask_client(args.scheduler, args.workers) as client:
            return run_studies(names, args.out, args.report, args.figure_dir, args.config,
                               client)
    except SoftlegError as err:   # a result, figure or report that cannot be written
        print(f'softleg-experiment: {err}', file=sys.stderr)
        return 1


def _sweep(parser: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    """The sweep: its runs checked, run one after the other, analysed (module docstring).

    Raises
    ------
    _Refused
        For what it refuses before any run.
    """
    _check_sweep_options(parser, args)
    try:
        specs = build_specs(args)
    except SoftlegError as err:
        raise _Refused(err) from err
    out = _claim_output(args, specs)
    context = _ros_context() if args.backend == 'ros' else None
    live = _live_view(args.live) if args.live is not None else None
    if args.backend == 'headless':   # a compiled loop set up once per process, not in a run
        warm_up = getattr(companion(run_robot(args), 'simulation'), 'warm_up', None)
        if warm_up is not None:
            warm_up()
    sweep_start = time.perf_counter()
    try:
        outcomes, interrupted = _run_specs(args, specs, out, context, live)
    except SoftlegError as err:
        print(f'\nsoftleg-experiment: {err}', file=sys.stderr)
        return 1
    sweep_wall = time.perf_counter() - sweep_start
    try:
        _report(args, specs, out, outcomes, interrupted, sweep_wall)
    except SoftlegError as err:   # a bag that cannot be read, a summary that cannot be written
        print(f'softleg-experiment: {err}', file=sys.stderr)
        return 1
    if interrupted is not None:
        return 128 + STOP.signal
    return 0 if all(o.status == 'complete' for o in outcomes) else 1


def _check_sweep_options(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """Refuse options that do not go together in a sweep (``parser.error``, :class:`_Refused`)."""
    described = args.robot_description is not None
    if described and args.robot is not None:
        parser.error('--robot-description: the robot is the description\'s, not --robot')
    if args.springs is not None and not described:
        parser.error('--springs: only with --robot-description')
    robot = run_robot(args)
    if not robot.runs.by_mode and (args.mode is not None or args.amplitude is not None):
        parser.error(f'--mode and --amplitude: the {robot.name} runs the alpha sweep (a robot '
                     'run by mode: --robot quadruped, --robot-description)')
    if args.amplitude is not None and not args.amplitude > 0.0:
        parser.error(f'--amplitude must be > 0, got {args.amplitude:g} (the target of the '
                     "mode's dominant coordinate; for an energy band: --set "
                     'controller.amplitude_target=0.0 and the band by --set)')
    if args.realtime and args.backend == 'headless':
        raise _Refused('--realtime needs the ros backend')
    if args.live is not None and args.backend != 'headless':
        raise _Refused('--live needs --backend headless (a ROS graph without tf2_msgs cannot '
                       'carry /tf)')


def _claim_output(args: argparse.Namespace, specs: Sequence[RunSpec]) -> Path:
    """The output folder, with none of the runs' bags in it (``--overwrite`` removes them).

    An earlier sweep's summary and figures stay until this one's replace them (a sweep that
    fails keeps them: see :func:`_report`); each bag directory is claimed by the run that
    creates it.

    Raises
    ------
    _Refused
        If the folder cannot be made, or a run's bag is there (not a bag, with ``--overwrite``).
    """
    try:
        out = output_folder(args.out)
    except SoftlegError as err:
        raise _Refused(f'error: --out {err}') from err
    taken = [out / s.name for s in specs if os.path.lexists(out / s.name)]
    if taken and args.overwrite:
        not_bags = [str(p) for p in taken if bag_files(p) is None]
        if not_bags:
            raise _Refused(f'not bags, left alone: {not_bags}')
        try:
            for path in taken:
                remove_bag(path)
        except SoftlegError as err:
            raise _Refused(f'--overwrite: {err}') from err
        taken = []
    if taken:
        raise _Refused(f'bags exist already: {[str(p) for p in taken]}; choose another --out '
                       'or --overwrite')
    others = sorted(p.name for p in out.iterdir() if (p / 'metadata.yaml').exists()
                    and p.name not in {s.name for s in specs})
    if others:
        print(f'note: {out} also holds bags of earlier runs, not of this sweep: {others}')
    return out


def _ros_context():
    """An initialized rclpy context whose SIGINT and SIGTERM are the sweep's (:data:`STOP`)."""
    import rclpy

    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    from rclpy.signals import SignalHandlerOptions

    context = rclpy.Context()   # SIGINT and SIGTERM are the sweep's (STOP), not rclpy's
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    return context


def _live_view(port: int):
    """``--live``: the Foxglove WebSocket the headless runs stream to.

    Raises
    ------
    _Refused
        If the port is taken.
    """
    from softleg_control.bags.live import LiveView

    try:
        live = LiveView(port=port)
    except RuntimeError as err:  # the port is taken
        raise _Refused(f'--live {port}: {err}') from err
    print(f'live: Foxglove WebSocket at ws://localhost:{live.port} (Foxglove: Open '
          'connection; the layout docs/foxglove/softleg.json)', flush=True)
    return live


def _run_specs(args: argparse.Namespace, specs: Sequence[RunSpec], out: Path, context,
               live) -> tuple[list[RunOutcome], dict[str, Any] | None]:
    """Run every spec in turn: the outcomes, and what a stop (:data:`STOP`) interrupted.

    The signal handlers, the live view and the ROS context are released on every way out.

    Raises
    ------
    SoftlegError
        If a run fails (not for a stop).
    """
    outcomes = []
    interrupted = None
    STOP.signal = 0
    handlers = {number: signal.signal(number, _stop) for number in (signal.SIGINT,
                                                                     signal.SIGTERM)}
    try:
        interactive = sys.stdout.isatty()  # a live line on a terminal, none in a log
        over_live = '\r' if interactive else ''   # a log's lines start with their text
        for i, spec in enumerate(specs):
            def progress(t: float, spec: RunSpec = spec, i: int = i) -> None:
                if interactive:
                    print(f'\r[{i + 1}/{len(specs)}] {spec.name}: t = {t:5.1f} / '
                          f'{spec.duration:g} s', end='', flush=True)

            progress(0.0)
            if args.backend == 'ros':
                outcome = run_ros(spec, out / spec.name, context, progress)
            else:
                outcome = run_headless(spec, out / spec.name, progress, live)
            outcomes.append(outcome)
            print(f'{over_live}[{i + 1}/{len(specs)}] {spec.name}: '
                  f'{outcome.status}, {outcome.steps} '
                  f'steps in {outcome.wall_time:.1f} s wall '
                  f'({spec.duration / outcome.wall_time:.1f}x real time)', flush=True)
            if outcome.lockstep_timeouts:
                print(f'warning: {outcome.lockstep_timeouts} lockstep timeouts: the run is not '
                      'deterministic', file=sys.stderr)
            if outcome.lost_states or outcome.unanswered:
                print(f'warning: {spec.name}: the realtime loop lost '
                      f'{outcome.lost_states} joint states and left {outcome.unanswered} of '
                      f'{outcome.steps} unanswered (load {os.getloadavg()[0]:.1f} on '
                      f'{os.cpu_count()} CPUs): three nodes in one process without real-time '
                      'priority miss 1 kHz deadlines; README "In real time" runs them as '
                      'processes under chrt -f', file=sys.stderr)
    except Interrupted as err:
        interrupted = {'run': specs[len(outcomes)].name, 'time': err.time,
                       'signal': signal.Signals(STOP.signal).name}
        bag = out / interrupted['run']
        interrupted['bag'] = str(bag) if bag.exists() else None
        print(f'\nsoftleg-experiment: {interrupted["signal"]}: {err}; '
              + (f'its partial bag {str(bag)!r} is closed (not analysed)' if bag.exists()
                 else 'nothing of it recorded'), file=sys.stderr)
    finally:
        for number, handler in handlers.items():
            signal.signal(number, handler)
        if live is not None:
            live.close()
        if context is not None:
            import rclpy

            rclpy.try_shutdown(context=context)
    return outcomes, interrupted


def _report(args: argparse.Namespace, specs: Sequence[RunSpec], out: Path,
            outcomes: Sequence[RunOutcome], interrupted: dict[str, Any] | None,
            sweep_wall: float) -> None:
    """Analyse the finished runs: the table, ``OUT/summary.json`` and the figures.

    Raises
    ------
    SoftlegError
        If a bag cannot be read or the summary or a figure cannot be written.
    """
    from softleg_control.tools.analyze_cli import format_table

    finished = specs[:len(outcomes)]
    runs = [load_run(out / spec.name) for spec in finished]
    metrics = [analyze_bag(out / spec.name, run)
               for spec, run in zip(finished, runs, strict=True)]
    if metrics:
        print(format_table(metrics))
        if isinstance(metrics[0], QuadrupedMetrics):
            print('\n'.join(target_line(m) for m in metrics))
        elif isinstance(metrics[0], DescriptionMetrics):
            print('\n'.join(description_line(m) for m in metrics))
        else:
            print(band_line(metrics, float(specs[0].controller.get('energy_lower', math.nan))))
    summary = {
        'backend': args.backend, 'mode': specs[0].simulator['mode'],
        'profile': specs[0].simulator.get('profile'), 'duration': specs[0].duration,
        'sweep_wall_time': sweep_wall,
        'runs': [dict(m.to_dict(), bag=str(out / s.name), status=o.status, steps=o.steps,
                      wall_time=o.wall_time, lockstep_timeouts=o.lockstep_timeouts,
                      lost_states=o.lost_states, unanswered=o.unanswered)
                 for m, s, o in zip(metrics, finished, outcomes, strict=True)],
        'interrupted': interrupted,
        'not_run': [s.name for s in specs[len(outcomes) + (interrupted is not None):]],
    }
    write_text(out / 'summary.json', json.dumps(summary, indent=2) + '\n')
    print(f'wrote {out / "summary.json"} ({len(finished)} of {len(specs)} runs; sweep: '
          f'{sweep_wall:.1f} s wall)')
    written = write_figures(runs, out / 'figures') if not args.no_figures else []
    for path in written:
        print(f'wrote {path}')
    # the new summary is in place: an earlier sweep's figures go now, not before (a sweep
    # that fails leaves the earlier summary and figures together)
    for stale in sorted(set((out / 'figures').glob('*.png')) - set(written)):
        stale.unlink(missing_ok=True)


def band_line(metrics: Sequence[Any], lower: float) -> str:
    """One line on the table's model energies ``E(X, Xdot)`` against the band's ``E-`` [J].

    Below it in every run is the paper's finding (1): with dissipation, each alpha settles at
    an energy of its own, short of the band; unless a run is too short to settle (its steady
    state, the last third, holds no full period: the period is NaN), which the line says then.
    """
    highest = max(m.model_energy_max for m in metrics)
    if highest < lower:
        short = [m for m in metrics if not math.isfinite(m.period)]
        if short:
            return (f'every run stays below E- = {lower:g} J (highest E(X) {highest:.3f} J), '
                    f'but {len(short)} of {len(metrics)} runs ({short[0].duration:.3g} s) are '
                    'too short to settle (no full period in their last third): run longer '
                    '(--duration 15) to compare with the band')
        return (f'every run stays below E- = {lower:g} J (highest E(X) {highest:.3f} J): the '
                "paper's finding (1), with dissipation no alpha reaches the band")
    reached = [m.label for m in metrics if m.model_energy_max >= lower]
    return (f'E(X) reaches E- = {lower:g} J in {len(reached)} of {len(metrics)} runs '
            f'({", ".join(reached)})')


def target_line(metrics: QuadrupedMetrics) -> str:
    """One line on a quadruped run: amplitude against the target, period against the exact one."""
    if not metrics.target > 0.0:
        return (f'{metrics.mode}: {metrics.coordinate} amplitude {metrics.amplitude:.5f} '
                f'{metrics.unit}, period {metrics.period:.4f} s (the energy band, no target)')
    return (f'{metrics.mode}: {metrics.coordinate} amplitude {metrics.amplitude:.5f} '
            f'{metrics.unit} against the target {metrics.target:g} {metrics.unit} '
            f'({100 * (metrics.amplitude / metrics.target - 1):+.1f} %), period '
            f'{metrics.period:.4f} s against the exact normal mode\'s '
            f'{metrics.exact_period:.4f} s')


def _stop(number: int, frame) -> None:
    """SIGINT / SIGTERM handler of the sweep: :data:`STOP`, a second one ends it at once."""
    if STOP.is_set():
        raise KeyboardInterrupt
    STOP.signal = number


if __name__ == '__main__':
    sys.exit(main())
