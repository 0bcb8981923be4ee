"""``softleg-experiment``: the paper's alpha sweep, every run recorded to MCAP and analysed.

Each run (one per ``--alpha``) simulates the leg from the same initial state for ``--duration``
seconds under the Eigenmanifold controller and writes the bag ``OUT/alpha_<alpha>``; then the
runs are analysed (:mod:`softleg_control.bags.analysis`): a table on screen, ``OUT/summary.json``
and the figures in ``OUT/figures``.

Backends
--------
``ros`` (default)
    The three ROS 2 nodes — :class:`~softleg_sim.ros.simulator_node.SimulatorNode`,
    :class:`~softleg_control.ros.controller_node.ControllerNode` and the recorder
    (:class:`~softleg_control.ros.recorder_node.Recorder`) — in this process, one
    ``rclpy.experimental.EventsExecutor`` (about 3x the lockstep rate of the
    ``SingleThreadedExecutor``, BENCHMARKS.md), talking over DDS as separate processes would.
    Order: recorder, then controller (its command and state publishers matched with the
    recorder), then the
    simulator (it publishes ``t = 0`` once the controller and the recorder subscribe to
    ``/joint_states``). Lockstep by default; ``--realtime`` paces the simulator by the wall
    clock. The run ends when the simulator reports the end and the recorder holds a command and
    a controller state for every joint state.
``headless``
    The same cores (:class:`~softleg_sim.simulation.Simulation`,
    :class:`~softleg_control.control.controller.Controller`) in one Python loop, in the order the
    lockstep nodes run them (:func:`softleg_sim.loop.lockstep`, shared with the studies),
    writing the same four topics with the same stamps to the same kind of bag (messages
    serialized with the rosbags typestore). For fast sweeps; for the same seed
    its joint states equal the ROS lockstep run's.

Parameters come from ``config/softleg.yaml`` (``--config``); ``--alpha``, ``--duration``,
``--profile``, ``--seed`` override them, and ``--set controller.kp=300`` /
``--set simulator.initial.theta=0.1`` any other (values in YAML syntax). ``--set
leg.link_mass=0.15`` sets the leg of both nodes (the ``/**`` section: the controller knows the
links), ``--set simulator.leg.link_mass=0.15`` the simulated leg's only (links unknown to the
controller).

``--robot quadruped --mode M --amplitude A`` runs the soft quadruped instead (``docs/MODEL.md``
section 9; parameters from ``config/quadruped.yaml`` unless ``--config``): one run ``M_A`` on
MuJoCo from rest at the equilibrium, the adaptive law targeting the energy of the mode's exact
normal mode of amplitude ``A`` (x [m] for sway, z [m] for heave, psi [rad] for pitch; defaults
:data:`QUADRUPED_AMPLITUDES`; ``A > 0``: for an energy band instead, ``--set
controller.amplitude_target=0.0`` with the band and the fit domain by ``--set``), the
embedding fitted over twice ``A``. Its bag also holds ``/body/odometry`` and
``/feet/contacts``, from which its table and ``summary.json`` entry come
(:func:`~softleg_control.bags.analysis.analyze_quadruped`: amplitude about the equilibrium,
period and the exact one, energies, distance to the manifold, the other modes' share, foot
normal force, slip) with one line on the amplitude against ``A``.

Output safety: each run's bag directory is made by that run (``os.mkdir``; a name taken, even
by another process meanwhile, is refused and left alone), ``summary.json`` and the figures are
written to temporary names and renamed, and an earlier sweep's summary and figures stay until
this sweep's are in place. A write that fails (a full disk) ends the sweep with one line
naming the path and the free space; the chunks of the bag that reached the disk are kept for
``softleg-record --recover``, and the run's parameters with them (written at the bag's start).

``--study all|dissipation|amplitude|push`` runs the studies beyond the paper instead
(:mod:`softleg_sim.tools.studies`: headless, no bags), ``--report`` / ``--figure-dir`` placing
their
section and figures; the runs are tasks of a Dask cluster, local (``--workers``) or at
``--scheduler``, as ``softleg-sweep``'s (:mod:`softleg_sim.tools.sweep`).
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import os
import signal
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from softleg_control.bags.analysis import (
    CUSTOM_KEYS,
    QuadrupedMetrics,
    analyze_bag,
    load_run,
    write_figures,
)
from softleg_control.bags.blocks import FixedLayout
from softleg_control.bags.live import DEFAULT_PORT
from softleg_control.bags.recording import (
    DEFAULT_TOPICS,
    KNOWN_TOPICS,
    QUADRUPED_TOPICS,
    BagWriter,
    MessageEncoder,
    bag_files,
    remove_bag,
)
from softleg_control.bags.visuals import run_visuals
from softleg_control.config import config_file, did_you_mean, leg_parameters, load_parameters
from softleg_control.control.controller import ControllerGains, controller_from_parameters
from softleg_control.errors import ConfigError, SoftlegError
from softleg_control.tools.cli import command
from softleg_control.tools.output import output_folder, write_text
from softleg_control.topics import (
    BODY_ODOMETRY,
    CLOCK,
    COMMANDS,
    CONTROLLER_STATE,
    FOOT_CONTACTS,
    JOINT_STATES,
)
from softleg_sim.loop import lockstep, lockstep_blocks, warm_up
from softleg_sim.simulation import settings_from_parameters

__all__ = ['DURATIONS', 'RunSpec', 'RunOutcome', 'build_specs', 'parse_set', 'run_headless',
           'run_ros', 'main']

DEFAULT_ALPHAS = (0.2, 0.3, 0.5, 0.7, 0.9)
"""The paper's alpha values [N m]."""

DURATIONS = {'leg': 15.0, 'quadruped': 35.0}
"""Default ``--duration`` [s] per robot. The quadruped's slowest mode, sway (period 3.67 s at
its default amplitude), reaches its target in about 10 s; the analysis's steady state, the last
third of the run, then spans three of its periods, which its period needs (two upward
crossings at least)."""

QUADRUPED_AMPLITUDES = {'sway': 0.05, 'heave': 0.01, 'pitch': 0.02}
"""Default ``--amplitude`` of each quadruped mode (x [m], z [m], psi [rad]): the issue's."""

LOCKSTEP_TIMEOUT = 30.0
"""Shortest ``lockstep_timeout`` [s] of the experiment's simulator. Past it the simulator steps
without the command, which breaks determinism; with every node in one process the command only
comes late when the machine stalls, so the experiment waits rather than diverge (its own stall
detection, ``run_ros(timeout=...)``, still ends a dead run)."""



@dataclass(frozen=True)
class RunSpec:
    """One run of the sweep: its bag name and the flat parameters of both nodes.

    Attributes
    ----------
    name : str
        Bag directory name (``alpha_0.5``).
    alpha : float
        Energy gain [N m].
    simulator, controller : dict
        Flat parameters (``leg.*`` included) of ``softleg_simulator`` / ``softleg_controller``.
    backend : str
        ``ros`` or ``headless``.
    """

    name: str
    alpha: float
    simulator: dict[str, Any]
    controller: dict[str, Any]
    backend: str

    @property
    def duration(self) -> float:
        """Simulated time of the run [s]."""
        return float(self.simulator['duration'])

    def custom_data(self) -> dict[str, str]:
        """The run's parameters for the bag's ``metadata.yaml`` (read back by the analysis)."""
        leg = leg_parameters(self.simulator)
        run = {'alpha': self.alpha, 'duration': self.duration, 'backend': self.backend,
               'robot': self.simulator.get('robot', 'leg'),
               'profile': self.simulator.get('profile'), 'seed': self.simulator.get('seed'),
               'mode': self.simulator.get('mode')}
        return {CUSTOM_KEYS['leg']: json.dumps({f: getattr(leg, f)
                                                for f in leg.__dataclass_fields__}),
                CUSTOM_KEYS['controller']: json.dumps(self.controller),
                CUSTOM_KEYS['simulator']: json.dumps(self.simulator),
                CUSTOM_KEYS['run']: json.dumps(run)}


@dataclass(frozen=True)
class RunOutcome:
    """How a run ended.

    Attributes
    ----------
    steps : int
        Joint states recorded.
    wall_time : float
        Wall time of the run [s] (start of the nodes or loop to the closed bag).
    status : str
        ``complete``, or why the simulation stopped (fall, singularity).
    lockstep_timeouts : int
        Steps the lockstep simulator took without the command (0: deterministic).
    """

    steps: int
    wall_time: float
    status: str
    lockstep_timeouts: int = 0


class StopRequest:
    """The signal (SIGINT, SIGTERM) that asked a sweep to stop, 0 while none did.

    The run in progress stops at its next step, its bag is closed (or removed when it holds
    nothing) and :class:`Interrupted` is raised.
    """

    def __init__(self) -> None:
        self.signal = 0

    def is_set(self) -> bool:
        """Whether a stop was asked for."""
        return self.signal != 0


STOP = StopRequest()
"""The sweep's stop request, set by its signal handler."""


class Interrupted(SoftlegError):
    """A run stopped by :data:`STOP` (Ctrl-C, SIGTERM).

    ``time`` is the simulated time the run reached [s].
    """

    def __init__(self, name: str, time: float) -> None:
        super().__init__(f'{name} interrupted at t = {time:.1f} s')
        self.time = time


NODE_GROUPS = ('controller', 'simulator')
"""The nodes ``--set GROUP.NAME=VALUE`` addresses by name."""

SHARED_GROUPS = ('leg',)
"""Parameter groups of the ``/**`` section: ``--set leg.NAME=VALUE`` sets every node's."""


def _set_value(text: str, option: str = '--set') -> tuple[tuple[str, ...], str, Any]:
    """``(nodes, name, value)`` of a ``--set`` argument (module docstring).

    ``controller.NAME=V`` / ``simulator.NAME=V`` set that node's ``NAME``; ``leg.NAME=V`` sets
    ``leg.NAME`` of both, as the ``/**`` section of the parameter file does. ``option`` is
    the option named in errors (``softleg-sweep``'s ``--grid``).
    """
    key, sep, value = text.partition('=')
    group, dot, name = key.partition('.')
    if sep and dot and name and group in SHARED_GROUPS:
        return NODE_GROUPS, key, yaml.safe_load(value)
    if not sep or not dot or group not in NODE_GROUPS or not name:
        close = did_you_mean(group, NODE_GROUPS + SHARED_GROUPS)
        raise ConfigError(f'{option} {text!r}: expected controller.NAME=VALUE, '
                          'simulator.NAME=VALUE or leg.NAME=VALUE (both nodes)'
                          + (close.replace("'?", f".{name}'?") if close and name else close))
    return (group,), name, yaml.safe_load(value)


@functools.cache
def _declared_descriptors(node: str) -> tuple[str, dict[str, tuple[Any, Any]]]:
    """The node name and ``{parameter: (default, descriptor)}`` of ``node``, as it declares.

    ``node`` is ``controller`` or ``simulator``; the node itself is built once (its one list).
    """
    from softleg_control.ros.node_main import declared_descriptors

    if node == 'controller':
        from softleg_control.ros.controller_node import ControllerNode as make_node
    else:
        from softleg_sim.ros.simulator_node import SimulatorNode as make_node
    return declared_descriptors(make_node)


def _declared(node: str) -> dict[str, Any]:
    """Defaults of the parameters the node of ``--set node.NAME`` declares."""
    return {name: default for name, (default, _) in _declared_descriptors(node)[1].items()}


def check_as_nodes(simulator: dict[str, Any], controller: dict[str, Any]) -> None:
    """Refuse what the nodes would refuse of these parameters (``--backend headless`` too).

    The nodes' own checks (:func:`~softleg_control.ros.parameters.check_given` on their
    declarations): an unknown name, a wrong type, a value out of its range.

    Raises
    ------
    ParameterError
        Naming the node, the parameter and the value.
    """
    from softleg_control.ros.parameters import check_given

    for group, params in (('simulator', simulator), ('controller', controller)):
        check_given(*_declared_descriptors(group), params)


def _declared_value(node: str, name: str, value: Any, option: str = '--set') -> Any:
    """``value`` of ``--set node.name=value`` as the node takes it.

    An integer for a double parameter is that double (``kp=300`` is ``300.0``).

    Raises
    ------
    ConfigError
        If the node declares no ``name`` (with the closest name it declares) or ``value`` is
        of another type than the parameter (``alpha=abc``), naming ``option``.
    """
    from rclpy.parameter import Parameter

    from softleg_control.ros.parameters import wrong_type

    declared = _declared(node)
    if name not in declared:
        raise ConfigError(f'{option} {node}.{name}: softleg_{node} has no parameter {name!r}'
                          f'{did_you_mean(name, declared)}')
    if declared[name] not in (None, []):
        reason = wrong_type(f'softleg_{node}', name,
                            Parameter.Type.from_parameter_value(declared[name]), value)
        if reason:
            raise ConfigError(f'{option} {node}.{name}={value}: {reason}')
    if isinstance(declared[name], float) and isinstance(value, int) \
            and not isinstance(value, bool):
        return float(value)
    return value


def parse_set(text: str, option: str = '--set') -> list[tuple[str, str, Any]]:
    """``(node, name, value)`` of each node a ``--set`` argument sets, as the node takes it.

    Raises
    ------
    ConfigError
        If ``text`` is malformed, names no parameter or gives a value of the wrong type,
        naming ``option``.
    """
    nodes, name, value = _set_value(text, option)
    return [(node, name, _declared_value(node, name, value, option)) for node in nodes]


def build_specs(args: argparse.Namespace) -> list[RunSpec]:
    """The runs of the sweep from the config file and the command line.

    One run per ``args.alpha``; ``args.alpha = None`` gives the one run at the controller's
    ``alpha`` of the config and the ``--set`` overrides (``softleg-sweep``'s runs).

    Raises
    ------
    ConfigError
        If the config cannot be read or a ``--set`` is malformed.
    SoftlegError
        If the resulting simulator or controller parameters are invalid.
    """
    robot = getattr(args, 'robot', 'leg')
    quadruped = robot == 'quadruped'
    path = config_file('quadruped.yaml' if quadruped and args.config == 'softleg.yaml'
                       else args.config)
    simulator = load_parameters(path, 'softleg_simulator')
    controller = load_parameters(path, 'softleg_controller')
    duration = DURATIONS[robot] if args.duration is None else args.duration
    simulator.update(duration=float(duration), mode='realtime' if args.realtime
                     else 'lockstep')
    if args.profile is not None:
        simulator['profile'] = args.profile
    if args.seed is not None:
        simulator['seed'] = args.seed
    if quadruped:
        mode = args.mode or controller.get('mode') or 'sway'
        amplitude = QUADRUPED_AMPLITUDES.get(mode) if args.amplitude is None else args.amplitude
        simulator.update(robot=robot, engine='mujoco')
        controller.update(robot=robot, mode=mode)
        controller.update(regulator='adaptive', amplitude_target=float(amplitude),
                          embedding_amplitude=2.0 * float(amplitude))
    params = {'controller': controller, 'simulator': simulator}
    for text in args.set:
        for node, name, value in parse_set(text):
            if args.alpha is not None and node == 'controller' and name == 'alpha':
                raise ConfigError(f'--set {text!r}: the sweep sets alpha; give it as --alpha')
            params[node][name] = value
    if args.backend == 'ros':   # stored as run: wait_for_subscribers, lockstep_timeout
        simulator.update(wait_for_subscribers=2, lockstep_timeout=max(
            float(simulator.get('lockstep_timeout', 0.0)), LOCKSTEP_TIMEOUT))
    settings_from_parameters(simulator)  # validate once, before any run starts
    leg_parameters(controller)
    if quadruped:
        ControllerGains.from_parameters(controller)
        check_as_nodes(simulator, controller)
        name = f'{controller["mode"]}_{controller.get("amplitude_target", 0.0):g}'
        return [RunSpec(name, float(controller.get('alpha', 0.0)), dict(simulator),
                        dict(controller), args.backend)]
    specs = []
    # no --alpha (args.alpha None, softleg-sweep): the one run at the controller's own alpha
    for alpha in args.alpha if args.alpha is not None else [controller['alpha']]:
        params = dict(controller, alpha=float(alpha))
        ControllerGains.from_parameters(params)  # validate before any run starts
        check_as_nodes(simulator, params)   # what the nodes refuse, the headless backend too
        specs.append(RunSpec(f'alpha_{alpha:g}', float(alpha), dict(simulator), params,
                             args.backend))
    return specs


# ----------------------------------------------------------------- headless


BLOCK_STEPS = 1000
"""Steps :func:`run_headless` collects before it encodes and writes them (1 s simulated)."""

LIVE_BLOCK_STEPS = 10
"""The block with ``--live``: the viewer gets each message at most 10 ms of wall time late."""


def run_headless(spec: RunSpec, path: Path,
                 progress: Callable[[float], None] = lambda t: None,
                 live=None) -> RunOutcome:
    """Simulate and record one run without ROS (see the module docstring).

    The loop is :func:`softleg_sim.loop.lockstep`, in the lockstep nodes' order: ``/clock`` and
    the joint state at ``t_k``, the controller's command and state (bag time ``t_k``, the time
    the recorder's sim clock shows), the command held while the simulator steps to
    ``t_{k+1}``. The state at the end time is published and answered, as by the nodes. The
    visual topics (:func:`softleg_control.bags.visuals.run_visuals`) follow each joint state.
    The steps are recorded a block at a time (:class:`_BlockRecorder`; the bag's bytes equal
    those of writing each message as it comes, ``test/test_experiment.py``); the leg's loop runs
    a block at a time too (:func:`softleg_sim.loop.lockstep_blocks`: compiled, the same steps).
    ``live`` (a :class:`softleg_control.bags.live.LiveView`) streams every message and paces the
    loop by the wall clock, a block at a time.
    """
    start = time.perf_counter()
    settings = settings_from_parameters(spec.simulator)
    sim = settings.simulation()
    controller = controller_from_parameters(spec.controller)
    names = list(settings.joint_names)
    block = BLOCK_STEPS if live is None else LIVE_BLOCK_STEPS
    steps = 0
    # the bag directory is this run's once open() made it (os.mkdir): a bag another process
    # made is refused there and never removed here
    bag = BagWriter(path, custom_data=spec.custom_data(), tap=live).open()
    try:
        with bag:
            recorder = _BlockRecorder(bag, spec, names, controller, settings.robot != 'leg')
            try:
                if settings.robot == 'leg':
                    for rows in lockstep_blocks(sim, controller, names, settings.duration,
                                                block):
                        t_ns = int(rows.t_ns[-1])
                        if live is not None:
                            live.pace(t_ns)
                        recorder.add_block(rows)
                        recorder.write()
                        if steps // 1000 != (steps + len(rows.t_ns)) // 1000:
                            progress(t_ns * 1e-9)
                        steps += len(rows.t_ns)
                        if STOP.is_set():   # at the first step not run
                            raise Interrupted(spec.name, sim.time)
                else:
                    for step in lockstep(sim, controller, names, settings.duration):
                        m = step.measurement
                        t_ns = m.t_ns
                        if STOP.is_set():
                            raise Interrupted(spec.name, t_ns * 1e-9)
                        if live is not None:
                            live.pace(t_ns)
                        recorder.add(m, step.output)
                        steps += 1
                        if steps % block == 0:
                            recorder.write()
                            if steps % 1000 == 0:
                                progress(t_ns * 1e-9)
            finally:
                if bag.is_open:   # not after a failed write: the bag is closed then
                    recorder.write()   # the steps so far, also of a run stopped or failed
    except BaseException:
        if not steps:
            bag.remove()   # a run stopped at once leaves no empty bag
        raise
    status = 'complete' if sim.termination is None else str(sim.termination)
    return RunOutcome(steps, time.perf_counter() - start, status)


class _BlockRecorder:
    """The headless run's topics: each step's values into lists, encoded and written per block.

    :meth:`add` keeps a step's measurement and controller output; :meth:`write` encodes the
    steps kept (:class:`~softleg_control.bags.blocks.FixedLayout`, the visual topics by
    :meth:`~softleg_control.bags.visuals.BagVisuals.block`) and writes them
    (:meth:`~softleg_control.bags.recording.BagWriter.write_block`) in the order the lockstep
    nodes publish them at each step: ``/clock``, the quadruped's ``/body/odometry`` and
    ``/feet/contacts``, ``/joint_states``, the visual topics, the command, the controller
    state.
    """

    def __init__(self, bag: BagWriter, spec: RunSpec, names: list[str], controller,
                 body: bool) -> None:
        self._bag = bag
        self._controller = controller
        self._names = names
        self._encoder = MessageEncoder(bag.typestore)
        self._fields = controller.state_fields
        self._state_values = controller.state_values
        self._topics = {name: bag.add_topic(name, KNOWN_TOPICS[name]) for name in
                        (CLOCK, JOINT_STATES, COMMANDS, CONTROLLER_STATE)}
        self._visuals = run_visuals(bag, spec.simulator, spec.controller, with_body=True)
        self._body = None
        if body:
            self._topics.update({name: bag.add_topic(name, KNOWN_TOPICS[name])
                                 for name in (BODY_ODOMETRY, FOOT_CONTACTS)})
            from softleg_sim.quadruped import FOOT_FIELDS, body_odometry, foot_values

            self._foot_fields = FOOT_FIELDS
            self._body = (body_odometry, foot_values)
        self._layouts: dict[str, FixedLayout] = {}
        self._shape: tuple[int, int, int] | None = None   # position, velocity, effort lengths
        self._clear()

    def add_block(self, rows) -> None:
        """Keep a :class:`~softleg_sim.loop.LoopBlock` of steps (the leg's: no body)."""
        self._flush_rows()
        values = rows.values
        n = len(self._controller.model.coordinates)
        m = len(self._names)
        if self._shape is None:
            self._shape = (m, m, m)
        self._chunks.append((rows.t_ns, rows.joints, values[:, 5 * n:5 * n + m],
                             values[:, self._controller.state_index], None))

    def _flush_rows(self) -> None:
        if self._t:
            self._chunks.append((np.array(self._t, dtype=np.int64), np.array(self._joints),
                                 np.array(self._commands), np.array(self._states),
                                 np.array(self._bodies) if self._body is not None else None))
            self._t, self._joints, self._commands, self._states, self._bodies = [], [], [], [], []

    def _clear(self) -> None:
        self._chunks: list[tuple] = []
        self._t: list[int] = []
        self._joints: list[tuple[float, ...]] = []
        self._commands: list[tuple[float, ...]] = []
        self._states: list[list[float]] = []
        self._bodies: list[tuple[float, ...]] = []

    def add(self, m, out) -> None:
        """Keep one step: its measurement ``m`` and the controller's output ``out``."""
        if self._shape is None:
            self._shape = (len(m.position), len(m.velocity), len(m.effort))
        self._t.append(m.t_ns)
        self._joints.append(m.position + m.velocity + m.effort)
        self._commands.append(out.command)
        self._states.append(self._state_values(out))
        if self._body is not None:
            odometry, feet = self._body
            orientation, linear = odometry(m.body, m.body_rate)
            self._bodies.append((m.body[0], 0.0, m.body[1], *orientation, *linear, 0.0,
                                 -m.body_rate[2], 0.0, *feet(m), *m.body))

    def _layout(self, topic: str, joints: tuple[int, int, int], commands: int,
                states: int) -> FixedLayout:
        layout = self._layouts.get(topic)
        if layout is not None:
            return layout
        encoder, names = self._encoder, self._names
        a, b, _ = joints
        make = {
            CLOCK: lambda: FixedLayout(lambda t, v: encoder.clock(t), 0),
            JOINT_STATES: lambda: FixedLayout(lambda t, v: encoder.joint_state(
                t, names, v[:a], v[a:a + b], v[a + b:]), sum(joints)),
            COMMANDS: lambda: FixedLayout(lambda t, v: encoder.float64_array(v), commands,
                                          stamped=False),
            CONTROLLER_STATE: lambda: FixedLayout(lambda t, v: encoder.joint_state(
                t, self._fields, v), states),
            BODY_ODOMETRY: lambda: FixedLayout(lambda t, v: encoder.odometry(
                t, v[0:3], v[3:7], v[7:10], v[10:13]), 13),
            FOOT_CONTACTS: lambda: FixedLayout(lambda t, v: encoder.joint_state(
                t, self._foot_fields, v), len(self._foot_fields)),
        }
        layout = self._layouts[topic] = make[topic]()
        return layout

    def write(self) -> None:
        """Encode and write the steps kept since the last :meth:`write`."""
        self._flush_rows()
        if not self._chunks:
            return
        chunks = list(zip(*self._chunks, strict=True))
        t, joints, commands, states = (np.concatenate(c) for c in chunks[:4])
        bodies = np.concatenate(chunks[4]) if self._body is not None else None
        shape = self._shape
        n, rates = shape[0], shape[0] + shape[1]
        self._clear()

        def block(topic: str, values=None):
            layout = self._layout(topic, shape, commands.shape[1], states.shape[1])
            return self._topics[topic], t, layout.encode(t, values)

        blocks = [block(CLOCK)]
        if bodies is not None:
            feet = len(self._foot_fields)
            blocks += [block(BODY_ODOMETRY, bodies[:, :13]),
                       block(FOOT_CONTACTS, bodies[:, 13:13 + feet])]
        blocks.append(block(JOINT_STATES, joints))
        if self._visuals is not None:
            blocks += self._visuals.block(t, joints[:, :n], joints[:, n:rates],
                                          None if bodies is None else bodies[:, -3:])
        blocks += [block(COMMANDS, commands), block(CONTROLLER_STATE, states)]
        self._bag.write_block(blocks)


# ----------------------------------------------------------------- ROS


def _overrides(flat: dict[str, Any]):
    from rclpy.parameter import Parameter

    return [Parameter(name, value=list(value) if isinstance(value, tuple) else value)
            for name, value in flat.items()]


def run_ros(spec: RunSpec, path: Path, context=None,
            progress: Callable[[float], None] = lambda t: None,
            timeout: float = 60.0) -> RunOutcome:
    """Simulate and record one run with the three ROS nodes (see the module docstring).

    Parameters
    ----------
    spec : RunSpec
    path : Path
        Bag directory to create.
    context : rclpy.Context, optional
        An initialized context for the nodes (the default context otherwise).
    timeout : float
        Wall time [s] allowed for the nodes to match and, after that, between two joint states.

    Raises
    ------
    SoftlegError
        If the nodes do not match, the run stalls or the recorder misses messages.
    """
    from rclpy.experimental import EventsExecutor
    from rclpy.parameter import Parameter

    from softleg_control.ros.controller_node import ControllerNode
    from softleg_control.ros.recorder_node import Recorder
    from softleg_sim.ros.simulator_node import COMPLETE, SimulatorNode

    start = time.perf_counter()
    custom = [f'{key}={value}' for key, value in spec.custom_data().items()]
    topics = list(DEFAULT_TOPICS) + (list(QUADRUPED_TOPICS) if spec.simulator.get('robot')
                                     == 'quadruped' else [])
    nodes = [Recorder(context=context, parameter_overrides=[
        Parameter('output', value=str(path)), Parameter('custom_data', value=custom),
        Parameter('use_sim_time', value=True), Parameter('topics', value=topics)])]
    executor = EventsExecutor(context=context)
    recorder = nodes[0]
    try:
        # the watchdog of the controller runs in simulated time: no spurious safe command
        nodes.append(ControllerNode(context=context, parameter_overrides=_overrides(
            dict(spec.controller, use_sim_time=True))))
        _spin_until(executor, nodes, lambda: all(recorder.publisher_count(t) > 0
                                                 for t in (COMMANDS, CONTROLLER_STATE)),
                    timeout, 'the controller and the recorder did not match')
        # it publishes t = 0 once the controller and the recorder subscribe to its states
        # (wait_for_subscribers = 2, set by build_specs with the raised lockstep_timeout)
        simulator = SimulatorNode(context=context, parameter_overrides=_overrides(
            spec.simulator))
        nodes.append(simulator)
        for node in nodes:
            executor.add_node(node)
        rate = float(spec.simulator.get('rate', 1000.0))
        last, last_change = -1, time.monotonic()
        while not simulator.finished.done():
            executor.spin_until_future_complete(simulator.finished, timeout_sec=0.05)
            count = recorder.counts[JOINT_STATES]
            if count != last:
                if count // 1000 != last // 1000:
                    progress(count / rate)
                last, last_change = count, time.monotonic()
            elif time.monotonic() - last_change > timeout:
                raise SoftlegError(f'{spec.name}: no joint state for {timeout} s')
            if STOP.is_set():
                raise Interrupted(spec.name, count / rate)
            if recorder.failed.done():   # the bag cannot be written: the run stops
                raise SoftlegError(f'{spec.name}: {recorder.failed.result()}')
        result = simulator.finished.result()
        status = 'complete' if result == COMPLETE else str(result)

        # a complete run published the states t_0 .. t_N, each with its /clock
        published = simulator.sim.step_index + 1 if status == 'complete' else None

        def answered() -> bool:
            counts = recorder.counts
            if not counts[JOINT_STATES] == counts[COMMANDS] == counts[CONTROLLER_STATE]:
                return False
            return published is None or counts[JOINT_STATES] == counts[CLOCK] == published

        _spin_until(executor, nodes, answered, 10.0,
                    f'{spec.name}: the recorder holds {recorder.counts} of {published} '
                    'published states')
        _spin_quiet(executor, recorder, 0.2)
    except BaseException:
        _destroy(executor, nodes)
        if not any(recorder.counts.values()):
            recorder.bag.remove()   # a failed start leaves no empty bag
        raise
    _destroy(executor, nodes)
    return RunOutcome(recorder.counts[JOINT_STATES], time.perf_counter() - start, status,
                      simulator.timeouts)


def _destroy(executor, nodes) -> None:
    for node in reversed(nodes):
        if node in executor.get_nodes():
            executor.remove_node(node)
        node.destroy_node()  # the recorder closes its bag


def _spin_until(executor, nodes, predicate, timeout: float, what: str) -> None:
    for node in nodes:
        if node not in executor.get_nodes():
            executor.add_node(node)
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise SoftlegError(f'{what} within {timeout} s')
        if STOP.is_set():
            raise Interrupted(what, 0.0)
        executor.spin_once(timeout_sec=0.05)


def _spin_quiet(executor, recorder, quiet: float) -> None:
    """Spin until no message arrived for ``quiet`` [s] (nothing left in flight)."""
    total = sum(recorder.counts.values())
    deadline = time.monotonic() + quiet
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
        now = sum(recorder.counts.values())
        if now != total:
            total, deadline = now, time.monotonic() + quiet


# ----------------------------------------------------------------- command line


SWEEP_ONLY = ('alpha', 'duration', 'profile', 'seed', 'backend', 'realtime', 'set', 'no_figures',
              'robot', 'mode', 'amplitude', 'live', 'excite')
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
    parser.add_argument('--robot', choices=('leg', 'quadruped'), default='leg',
                        help='the robot (default leg; quadruped: one run of --mode at '
                             '--amplitude on MuJoCo)')
    parser.add_argument('--mode', choices=tuple(QUADRUPED_AMPLITUDES), default=None,
                        help="--robot quadruped: the mode excited (default the config's, "
                             'sway)')
    parser.add_argument('--amplitude', type=float, default=None,
                        help='--robot quadruped: amplitude target of the dominant coordinate '
                             '[m, rad for pitch], > 0 (default sway 0.05, heave 0.01, pitch '
                             '0.02)')
    parser.add_argument('--seed', type=int, default=None, help='sensor noise seed')
    parser.add_argument('--backend', choices=('ros', 'headless'), default='ros',
                        help='ROS nodes (default) or one Python loop without DDS')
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
                             '(softleg_control/identification/excite.py), headless, to the bag '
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


@command
def main(argv: Sequence[str] | None = None) -> int:
    """Console script ``softleg-experiment``; 0 when every run completes, 1 otherwise."""
    from softleg_control.tools.analyze_cli import format_table

    parser = _parser()
    args = parser.parse_args(argv)
    given = [name for name, value in vars(args).items() if value != parser.get_default(name)]
    sweep_only = [f'--{name.replace("_", "-")}' for name in given if name in SWEEP_ONLY]
    study_only = [f'--{name.replace("_", "-")}' for name in given if name in STUDY_ONLY]
    if args.study and sweep_only:
        parser.error(f'{", ".join(sweep_only)}: not an option of --study (the studies fix their '
                     'own runs)')
    if not args.study and study_only:
        parser.error(f'{", ".join(study_only)}: only with --study')
    if args.study:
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
    if args.excite is not None:
        from softleg_control.identification.excite import experiment_excite

        return experiment_excite(args, build_specs)
    if args.robot != 'quadruped' and (args.mode is not None or args.amplitude is not None):
        parser.error('--mode and --amplitude: only with --robot quadruped')
    if args.amplitude is not None and not args.amplitude > 0.0:
        parser.error(f'--amplitude must be > 0, got {args.amplitude:g} (the target of the '
                     "mode's dominant coordinate; for an energy band: --set "
                     'controller.amplitude_target=0.0 and the band by --set)')
    if args.realtime and args.backend == 'headless':
        print('softleg-experiment: --realtime needs the ros backend', file=sys.stderr)
        return 2
    if args.live is not None and args.backend != 'headless':
        print('softleg-experiment: --live needs --backend headless (a ROS graph without '
              'tf2_msgs cannot carry /tf)', file=sys.stderr)
        return 2
    try:
        specs = build_specs(args)
    except SoftlegError as err:
        print(f'softleg-experiment: {err}', file=sys.stderr)
        return 2
    try:
        out = output_folder(args.out)
    except SoftlegError as err:
        print(f'softleg-experiment: error: --out {err}', file=sys.stderr)
        return 2
    taken = [out / s.name for s in specs if os.path.lexists(out / s.name)]
    if taken and args.overwrite:
        not_bags = [str(p) for p in taken if bag_files(p) is None]
        if not_bags:
            print(f'softleg-experiment: not bags, left alone: {not_bags}', file=sys.stderr)
            return 2
        try:
            for path in taken:
                remove_bag(path)
        except SoftlegError as err:
            print(f'softleg-experiment: --overwrite: {err}', file=sys.stderr)
            return 2
        taken = []
    if taken:
        print(f'softleg-experiment: bags exist already: {[str(p) for p in taken]}; choose '
              'another --out or --overwrite', file=sys.stderr)
        return 2
    # an earlier sweep's summary and figures stay until this one's replace them (a sweep that
    # fails keeps them: see the end); each bag directory is claimed by the run that creates it
    others = sorted(p.name for p in out.iterdir() if (p / 'metadata.yaml').exists()
                    and p.name not in {s.name for s in specs})
    if others:
        print(f'note: {out} also holds bags of earlier runs, not of this sweep: {others}')
    context = None
    if args.backend == 'ros':
        import rclpy

        os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
        from rclpy.signals import SignalHandlerOptions

        context = rclpy.Context()   # SIGINT and SIGTERM are the sweep's (STOP), not rclpy's
        rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    live = None
    if args.live is not None:
        from softleg_control.bags.live import LiveView

        try:
            live = LiveView(port=args.live)
        except RuntimeError as err:  # the port is taken
            print(f'softleg-experiment: --live {args.live}: {err}', file=sys.stderr)
            return 2
        print(f'live: Foxglove WebSocket at ws://localhost:{live.port} (Foxglove: Open '
              'connection; the layout docs/foxglove/softleg.json)', flush=True)
    if args.backend == 'headless' and any(spec.simulator.get('robot', 'leg') == 'leg'
                                          for spec in specs):
        warm_up()   # numba's set-up and the compiled loop, once per process: not in a run
    outcomes = []
    interrupted = None
    sweep_start = time.perf_counter()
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
    except Interrupted as err:
        interrupted = {'run': specs[len(outcomes)].name, 'time': err.time,
                       'signal': signal.Signals(STOP.signal).name}
        bag = out / interrupted['run']
        interrupted['bag'] = str(bag) if bag.exists() else None
        print(f'\nsoftleg-experiment: {interrupted["signal"]}: {err}; '
              + (f'its partial bag {str(bag)!r} is closed (not analysed)' if bag.exists()
                 else 'nothing of it recorded'), file=sys.stderr)
    except SoftlegError as err:
        print(f'\nsoftleg-experiment: {err}', file=sys.stderr)
        return 1
    finally:
        for number, handler in handlers.items():
            signal.signal(number, handler)
        if live is not None:
            live.close()
        if context is not None:
            import rclpy

            rclpy.try_shutdown(context=context)
    sweep_wall = time.perf_counter() - sweep_start
    try:
        finished = specs[:len(outcomes)]
        runs = [load_run(out / spec.name) for spec in finished]
        metrics = [analyze_bag(out / spec.name, run)
                   for spec, run in zip(finished, runs, strict=True)]
        if metrics:
            print(format_table(metrics))
            if isinstance(metrics[0], QuadrupedMetrics):
                print('\n'.join(target_line(m) for m in metrics))
            else:
                print(band_line(metrics, float(specs[0].controller.get('energy_lower', math.nan))))
        summary = {
            'backend': args.backend, 'mode': specs[0].simulator['mode'],
            'profile': specs[0].simulator.get('profile'), 'duration': specs[0].duration,
            'sweep_wall_time': sweep_wall,
            'runs': [dict(m.to_dict(), bag=str(out / s.name), status=o.status, steps=o.steps,
                          wall_time=o.wall_time, lockstep_timeouts=o.lockstep_timeouts)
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
    except SoftlegError as err:   # a bag that cannot be read, a summary that cannot be written
        print(f'softleg-experiment: {err}', file=sys.stderr)
        return 1
    if interrupted is not None:
        return 128 + STOP.signal
    return 0 if all(o.status == 'complete' for o in outcomes) else 1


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
