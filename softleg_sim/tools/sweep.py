"""``softleg-sweep``: a parameter grid of headless experiment runs on Dask.

``softleg-sweep --grid KEY=V1,V2,... [--grid ...] --out DIR`` runs every combination of the
grids' values as one headless run of ``softleg-experiment``
(:func:`softleg_sim.experiment.headless.run_headless`, bag included) and analyses it
(:func:`softleg_control.bags.leg_metrics.analyze`). Keys are those of ``softleg-experiment --set``
(``controller.alpha``, ``simulator.effects.damping``, ``leg.stiffness`` for both nodes, ...),
values in YAML syntax; the runs are built by the experiment's own
:func:`~softleg_sim.experiment.runs.build_specs`, so a grid point is exactly the run of
``softleg-experiment --backend headless --set KEY=V ...`` (without ``--alpha``: the
controller's ``alpha`` of the config and the sets).

Engine
------
Each run is a task of a :mod:`dask.distributed` cluster: by default a local cluster of
``--workers`` worker processes (one thread each: the loop is pure Python and holds the GIL),
or the existing cluster at ``--scheduler tcp://HOST:PORT``. The workers write the bags into
``DIR``, so a remote cluster needs ``DIR`` on a file system the workers share. The studies of
``softleg-experiment --study`` run on the same engine (:func:`dask_client`, :func:`run_tasks`).

Output
------
``DIR/bags/NAME``
    The bag of each run, ``NAME`` the grid point (``controller.alpha=0.3,leg.stiffness=40``).
``DIR/results/NAME.json``
    The row of a finished run, written by the client when the task returns. A sweep started
    again on the same ``DIR`` keeps these and runs only the others (resumable); the bag of a
    run that was cut off is replaced.
``DIR/results.csv``
    One row per grid point, in grid order: the grid keys (values as given), ``name``,
    ``status`` (``complete``, why the simulation stopped, or ``failed: ERROR`` for a run that
    raised: reported, written without metrics, retried by the next sweep on ``DIR``),
    ``steps``, ``wall_time`` [s] and the metric fields of ``summary.json``
    (:class:`~softleg_control.bags.analysis.RunMetrics`: ``amplitude``, ``model_energy_mean``,
    ``true_energy_mean``, ...; floats written exactly, ``nan`` where not available).
``DIR/figures/heatmap_METRIC.png``
    For a grid of two keys: :data:`HEATMAP_METRICS` over the two keys.

Progress (one line per finished run) goes to stdout, failures to stderr. Exit status 0 when
every run completes, 1 otherwise, 2 on a usage error.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import functools
import itertools
import json
import math
import os
import re
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

import yaml

from softleg_control.bags.leg_metrics import RunMetrics, analyze
from softleg_control.bags.reading import load_run
from softleg_control.bags.recording import remove_bag
from softleg_control.errors import ClusterError, ConfigError, SoftlegError
from softleg_control.tools.cli import command, fail
from softleg_control.tools.output import replacing, write_text
from softleg_sim.experiment.headless import run_headless
from softleg_sim.experiment.runs import SHARED_GROUPS, RunSpec, build_specs, parse_set
from softleg_sim.loop import warm_up

__all__ = ['GridPoint', 'HEATMAP_METRICS', 'METRIC_FIELDS', 'parse_grid', 'grid_points',
           'check_grid', 'point_spec', 'run_point', 'dask_client', 'run_tasks', 'run_sweep',
           'write_results', 'write_heatmaps', 'key_label', 'text_colour', 'main']

METRIC_FIELDS: tuple[str, ...] = tuple(f.name for f in fields(RunMetrics)
                                       if f.name not in ('name', 'label'))
"""Metric columns of ``results.csv``: the fields of ``summary.json``'s runs (``RunMetrics``)."""

RUN_FIELDS = ('name', 'status', 'steps', 'wall_time')
"""Columns of ``results.csv`` between the grid keys and the metrics."""

PROG = 'softleg-sweep'

HEATMAP_METRICS = ('amplitude', 'model_energy_mean', 'true_energy_mean', 'tracking_rms',
                   'energy_injected')
"""Metrics drawn as heat maps for a two-key grid."""

METRIC_UNITS = {'amplitude': 'rad', 'model_energy_mean': 'J', 'true_energy_mean': 'J',
                'tracking_rms': 'm', 'energy_injected': 'J'}
"""Unit of each of :data:`HEATMAP_METRICS` (the leg's: the swing angle, the leg length)."""

FAILED = 'failed'
"""Start of the status of a run that raised."""


@dataclass(frozen=True)
class GridPoint:
    """One combination of the grid's values.

    Attributes
    ----------
    values : tuple of (str, str)
        ``(key, value text)`` per grid key, in the order of the ``--grid`` options.
    """

    values: tuple[tuple[str, str], ...]

    @property
    def name(self) -> str:
        """Run name, ``KEY=V,KEY=V`` (the bag's directory name)."""
        return ','.join(f'{key}={value}' for key, value in self.values)

    @property
    def sets(self) -> list[str]:
        """The point as ``softleg-experiment --set`` arguments."""
        return [f'{key}={value}' for key, value in self.values]


def parse_grid(texts: Sequence[str]) -> list[tuple[str, list[str]]]:
    """``(key, value texts)`` of each ``--grid KEY=V1,V2,...``.

    Raises
    ------
    ConfigError
        If an argument has no ``=`` or no value, a value repeats or a key appears twice.
    """
    grid: list[tuple[str, list[str]]] = []
    for text in texts:
        key, sep, values = text.partition('=')
        items = [v.strip() for v in values.split(',')]
        if not sep or not key or not all(items):
            raise ConfigError(f'--grid {text!r}: expected KEY=V1,V2,... (KEY as in --set)')
        if len(set(items)) != len(items):
            raise ConfigError(f'--grid {text!r}: a value repeats')
        if key in (k for k, _ in grid):
            raise ConfigError(f'--grid key {key!r} given twice')
        grid.append((key, items))
    if not grid:
        raise ConfigError('no --grid given')
    return grid


def grid_points(grid: Sequence[tuple[str, Sequence[str]]]) -> list[GridPoint]:
    """Every combination of the grid's values, the last key varying fastest."""
    keys = [key for key, _ in grid]
    return [GridPoint(tuple(zip(keys, combo, strict=True)))
            for combo in itertools.product(*(values for _, values in grid))]


def point_spec(point: GridPoint, *, duration: float, config: str = 'softleg.yaml',
               profile: str | None = 'hardware', seed: int | None = None,
               sets: Sequence[str] = ()) -> RunSpec:
    """The headless run of ``point``: ``softleg-experiment --set`` of ``sets`` then the point's.

    Raises
    ------
    SoftlegError
        If a key is not a ``--set`` key or a value is invalid.
    """
    args = argparse.Namespace(config=config, duration=duration, realtime=False,
                              profile=profile, seed=seed, set=[*sets, *point.sets],
                              alpha=None, backend='headless')
    (spec,) = build_specs(args)
    return replace(spec, name=point.name)


def run_point(spec: RunSpec, bag: Path) -> dict[str, Any]:
    """Run ``spec`` headless into ``bag`` and analyse it (a Dask task).

    A bag left at ``bag`` by a run that was cut off is replaced (only the files a bag
    writer writes: :func:`~softleg_control.bags.recording.remove_bag`).

    Returns
    -------
    dict
        ``status``, ``steps``, ``wall_time`` [s] of the run and the :data:`METRIC_FIELDS`.
    """
    bag = Path(bag)
    if os.path.lexists(bag):
        remove_bag(bag)
    bag.parent.mkdir(parents=True, exist_ok=True)
    outcome = run_headless(spec, bag)
    metrics = analyze(load_run(bag))
    return {'status': outcome.status, 'steps': outcome.steps, 'wall_time': outcome.wall_time,
            **{name: getattr(metrics, name) for name in METRIC_FIELDS}}


@contextlib.contextmanager
def dask_client(scheduler: str | None = None, workers: int | None = None,
                timeout: float = 60.0) -> Iterator[Any]:
    """A :class:`distributed.Client` of ``scheduler``, or of a new local cluster.

    Parameters
    ----------
    scheduler : str, optional
        Address of a running scheduler (``tcp://HOST:PORT``); a local cluster when omitted.
    workers : int, optional
        Worker processes of the local cluster (one thread each); the machine's cores by
        default. With ``scheduler``: wait for this many workers.
    timeout : float
        Wall time [s] allowed to connect and for the workers to join.

    Raises
    ------
    ClusterError
        If nothing, or no Dask scheduler, answers at ``scheduler``, or its workers do not join
        within ``timeout``.

    Every worker there loads the compiled loop once before the first task
    (:func:`softleg_sim.loop.warm_up`: numba's set-up, 0.3-0.6 s per process), as
    ``softleg-experiment`` does before its runs.
    """
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=timeout)
        except Exception as err:   # whatever answered (or did not) is no Dask scheduler
            raise ClusterError(f'--scheduler {scheduler}: no Dask scheduler there '
                               f'({type(err).__name__}: {err})') from err
        with client:
            try:
                client.wait_for_workers(workers or 1, timeout=timeout)
            except TimeoutError as err:
                raise ClusterError(f'--scheduler {scheduler}: fewer than {workers or 1} '
                                   f'workers joined within {timeout:g} s') from err
            client.run(warm_up)
            yield client
        return
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                      dashboard_address='127.0.0.1:0', host='127.0.0.1') as cluster, \
            Client(cluster, timeout=timeout) as client:
        client.run(warm_up)
        yield client


def run_tasks(client: Any, function: Callable[..., Any], arguments: Sequence[tuple],
              done: Callable[[int, Any, BaseException | None], None] | None = None
              ) -> list[Any]:
    """``[function(*a) for a in arguments]``, each call a task of ``client`` (serial if None).

    Parameters
    ----------
    client : distributed.Client or None
    function : callable
        Importable by the workers (a module-level function).
    arguments : sequence of tuple
    done : callable, optional
        ``done(index, result, error)`` as each task ends, in the order they end; given, a
        failed task does not raise: its result is None.

    Raises
    ------
    Exception
        The first task's error, when ``done`` is not given.
    """
    results: list[Any] = [None] * len(arguments)
    if client is None:
        for i, args in enumerate(arguments):
            try:
                results[i] = function(*args)
            except Exception as err:
                if done is None:
                    raise
                done(i, None, err)
            else:
                if done is not None:
                    done(i, results[i], None)
        return results
    from distributed import as_completed

    futures = [client.submit(function, *args, pure=False) for args in arguments]
    index = {future.key: i for i, future in enumerate(futures)}
    try:
        for future in as_completed(futures):
            i = index[future.key]
            if future.status == 'error':
                if done is None:
                    future.result()  # raises the task's error
                done(i, None, future.exception())
            else:
                results[i] = future.result()
                if done is not None:
                    done(i, results[i], None)
    finally:
        client.cancel(futures)
    return results


def _result_path(out: Path, name: str) -> Path:
    return out / 'results' / f'{name}.json'


def _to_json(value: Any) -> Any:
    return None if isinstance(value, float) and not math.isfinite(value) else value


def _from_json(value: Any) -> Any:
    return math.nan if value is None else value


def run_sweep(points: Sequence[GridPoint], specs: Sequence[RunSpec | SoftlegError], out: Path,
              client: Any = None, echo: Callable[[str], None] = print,
              warn: Callable[[str], None] = lambda text: print(text, file=sys.stderr)
              ) -> list[dict[str, Any]]:
    """Run the points whose result is not in ``out`` yet; the rows of every point.

    Parameters
    ----------
    points : sequence of GridPoint
    specs : sequence of RunSpec or SoftlegError
        The run of each point, or why it could not be built (a failed run).
    out : Path
        Output directory (module docstring).
    client : distributed.Client, optional
        Engine of the tasks (serial in this process if None).
    echo, warn : callable
        Where progress and failures are printed.

    Returns
    -------
    list of dict
        Per point, in order: ``name``, ``status`` and, for a run that did not fail, ``steps``,
        ``wall_time`` and the :data:`METRIC_FIELDS` (NaN where not available).
    """
    out = Path(out)
    (out / 'results').mkdir(parents=True, exist_ok=True)
    rows: list[dict[str, Any] | None] = [None] * len(points)
    todo, kept = [], 0
    for i, (point, spec) in enumerate(zip(points, specs, strict=True)):
        path = _result_path(out, point.name)
        if isinstance(spec, SoftlegError):
            rows[i] = {'name': point.name, 'status': f'{FAILED}: {spec}'}
            warn(f'{point.name}: {FAILED}: {spec}')
        elif path.exists():
            data = json.loads(path.read_text())
            rows[i] = {'name': point.name, **{k: _from_json(v) for k, v in data.items()}}
            kept += 1
        else:
            todo.append(i)
    if kept:
        echo(f'{kept} of {len(points)} runs in {out} already (kept)')
    finished = [0]
    start = time.perf_counter()

    def done(j: int, result: dict[str, Any] | None, error: BaseException | None) -> None:
        i = todo[j]
        name = points[i].name
        finished[0] += 1
        count = f'[{finished[0]}/{len(todo)}]'
        if error is not None:
            rows[i] = {'name': name, 'status': f'{FAILED}: {type(error).__name__}: {error}'}
            warn(f'{count} {name}: {rows[i]["status"]}')
            return
        write_text(_result_path(out, name), json.dumps(
            {k: _to_json(v) for k, v in result.items()}, indent=1) + '\n')
        rows[i] = {'name': name, **result}
        echo(f'{count} {name}: {result["status"]}, {result["steps"]} steps, '
             f'{result["wall_time"]:.1f} s ({time.perf_counter() - start:.0f} s into the sweep)')

    run_tasks(client, run_point, [(specs[i], out / 'bags' / points[i].name) for i in todo],
              done)
    return rows


def write_results(path: Path, grid: Sequence[tuple[str, Sequence[str]]],
                  points: Sequence[GridPoint], rows: Sequence[dict[str, Any]]) -> Path:
    """``results.csv``: one row per point (module docstring)."""
    keys = [key for key, _ in grid]
    columns = [*keys, *RUN_FIELDS, *METRIC_FIELDS]
    with replacing(path) as partial, partial.open('w', newline='') as stream:
        writer = csv.DictWriter(stream, columns, restval='')
        writer.writeheader()
        for point, row in zip(points, rows, strict=True):
            writer.writerow({**dict(point.values), **row})
    return Path(path)


def text_colour(rgba: Sequence[float]) -> str:
    """Black on a light cell colour ``rgba`` (components in [0, 1]), white on a dark one.

    Light: a perceived luminance (ITU-R BT.601 weights) above one half.
    """
    red, green, blue = rgba[:3]
    return 'k' if 0.299 * red + 0.587 * green + 0.114 * blue > 0.5 else 'w'


def write_heatmaps(directory: Path, grid: Sequence[tuple[str, Sequence[str]]],
                   points: Sequence[GridPoint], rows: Sequence[dict[str, Any]]) -> list[Path]:
    """One heat map per :data:`HEATMAP_METRICS` of a two-key grid (failed runs blank)."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import numpy as np

    (row_key, row_values), (col_key, col_values) = grid
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    written = []
    for metric in HEATMAP_METRICS:
        table = np.full((len(row_values), len(col_values)), np.nan)
        for point, row in zip(points, rows, strict=True):
            values = dict(point.values)
            value = row.get(metric, math.nan)
            table[row_values.index(values[row_key]), col_values.index(values[col_key])] = \
                value if isinstance(value, (int, float)) else math.nan
        fig, ax = plt.subplots(figsize=(1.2 * len(col_values) + 3, 0.8 * len(row_values) + 2))
        image = ax.imshow(np.ma.masked_invalid(table), origin='lower', aspect='auto',
                          cmap='viridis')
        ax.set_xticks(range(len(col_values)), col_values)
        ax.set_yticks(range(len(row_values)), row_values)
        ax.set_xlabel(key_label(col_key))
        ax.set_ylabel(key_label(row_key))
        for (r, c), value in np.ndenumerate(table):
            if math.isfinite(value):
                ax.text(c, r, f'{value:.3g}', ha='center', va='center', fontsize=8,
                        color=text_colour(image.cmap(image.norm(value))))
        label = f'{metric} [{METRIC_UNITS[metric]}]'
        fig.colorbar(image, ax=ax, label=label)
        ax.set_title(label)
        fig.tight_layout()
        path = directory / f'heatmap_{metric}.png'
        try:
            with replacing(path) as partial:
                fig.savefig(partial, dpi=100)
        finally:
            plt.close(fig)
        written.append(path)
    return written


@functools.cache
def _units(node: str) -> dict[str, str]:
    """``{parameter: unit}`` of the node of ``--set node.NAME`` (its descriptions' ``[unit]``)."""
    from softleg_control.ros.node_main import declared_parameters

    if node == 'controller':
        from softleg_control.ros.controller_node import ControllerNode as make_node
    else:
        from softleg_sim.ros.simulator_node import SimulatorNode as make_node
    units = {}
    for name, (_, description) in declared_parameters(make_node)[1].items():
        found = re.search(r"\[([^]'\[]+)\]$", description)   # a unit, not a list of choices
        if found:
            units[name] = found.group(1)
    return units


def key_label(key: str) -> str:
    """Axis label of a grid key, with the parameter's unit: ``controller.alpha [N m]``."""
    group, _, name = key.partition('.')
    unit = _units('simulator' if group == 'simulator' else 'controller').get(
        key if group in SHARED_GROUPS else name)
    return f'{key} [{unit}]' if unit else key


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=PROG,
        description='Headless experiment runs over a parameter grid, as Dask tasks.')
    parser.add_argument('--grid', action='append', default=[], metavar='KEY=V1,V2,...',
                        required=True,
                        help='values of one parameter (KEY as in softleg-experiment --set); '
                             'every combination of the grids is one run')
    parser.add_argument('--duration', type=float, default=15.0,
                        help='simulated time per run [s] (default 15)')
    parser.add_argument('--backend', choices=('headless',), default='headless',
                        help='the runs\' backend (headless: the ROS one is no Dask task)')
    parser.add_argument('--profile', choices=('hardware', 'ideal'), default='hardware',
                        help='plant effects preset (default hardware)')
    parser.add_argument('--seed', type=int, default=None, help='sensor noise seed')
    parser.add_argument('--set', action='append', default=[], metavar='GROUP.NAME=VALUE',
                        help='a parameter of every run, as softleg-experiment --set')
    parser.add_argument('--config', default='softleg.yaml', help='parameter file')
    parser.add_argument('--out', type=Path, required=True, help='output directory')
    parser.add_argument('--scheduler', default=None, metavar='tcp://HOST:PORT',
                        help='an existing Dask scheduler (default: a local cluster)')
    parser.add_argument('--workers', type=int, default=None,
                        help='worker processes of the local cluster (default: the cores); '
                             'with --scheduler, the workers to wait for')
    parser.add_argument('--timeout', type=float, default=60.0,
                        help='wall time [s] allowed to reach the cluster and for its workers '
                             'to join (default 60)')
    parser.add_argument('--no-figures', action='store_true', help='skip the heat maps')
    return parser


def check_grid(grid: Sequence[tuple[str, Sequence[str]]]) -> None:
    """Refuse a grid key or value ``softleg-experiment --set`` would refuse, naming ``--grid``.

    Raises
    ------
    ConfigError
        A key that is no parameter (``controler.alpha``: the name meant), a value of the
        wrong type (``controller.alpha=abc``) or not YAML.
    """
    for key, values in grid:
        for value in values:
            try:
                parse_set(f'{key}={value}', option='--grid')
            except yaml.YAMLError as err:
                raise ConfigError(f'--grid {key}={value}: not a YAML value '
                                  f'({" ".join(str(err).split())})') from err


@command
def main(argv: Sequence[str] | None = None) -> int:
    """Console script ``softleg-sweep`` (module docstring)."""
    args = _parser().parse_args(argv)
    try:
        grid = parse_grid(args.grid)
        check_grid(grid)
        if args.workers is not None and args.workers < 1:
            raise ConfigError(f'--workers must be >= 1, got {args.workers}')
    except SoftlegError as err:
        fail(PROG, err)
    points = grid_points(grid)
    specs: list[RunSpec | SoftlegError] = []
    for point in points:
        try:
            specs.append(point_spec(point, duration=args.duration, config=args.config,
                                    profile=args.profile, seed=args.seed, sets=args.set))
        except ConfigError as err:  # a malformed key or file: nothing to run
            fail(PROG, err)
        except SoftlegError as err:  # an invalid value: that run fails, the others go on
            specs.append(err)
    out = args.out   # created by run_sweep, once the cluster is up
    start = time.perf_counter()
    todo = [point for point, spec in zip(points, specs, strict=True)
            if isinstance(spec, RunSpec) and not _result_path(out, point.name).exists()]
    print(f'softleg-sweep: {len(points)} runs of {args.duration:g} s, {len(todo)} to run'
          + (f' on {args.scheduler or "a local cluster"}' if todo else ''), flush=True)
    try:  # no cluster when every run is in OUT already
        with dask_client(args.scheduler, args.workers, args.timeout) if todo else \
                contextlib.nullcontext() as client:
            rows = run_sweep(points, specs, out, client,
                             echo=lambda text: print(text, flush=True))
    except (OSError, TimeoutError) as err:
        fail(PROG, f'the Dask cluster: {err}', status=1)
    except ClusterError as err:
        fail(PROG, err, status=1)
    except SoftlegError as err:   # a run's result that cannot be written (a full disk)
        fail(PROG, err, status=1)
    try:
        path = write_results(out / 'results.csv', grid, points, rows)
        failed = [row['name'] for row in rows if row['status'].startswith(FAILED)]
        print(f'wrote {path} ({len(rows)} runs, {len(failed)} failed; '
              f'{time.perf_counter() - start:.1f} s wall)')
        if len(grid) == 2 and not args.no_figures:
            for figure in write_heatmaps(out / 'figures', grid, points, rows):
                print(f'wrote {figure}')
    except SoftlegError as err:   # a full disk: the results of each run are kept in OUT
        fail(PROG, err, status=1)
    return 0 if all(row['status'] == 'complete' for row in rows) else 1


if __name__ == '__main__':
    sys.exit(main())
