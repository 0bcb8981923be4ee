"""Analysis of recorded softleg runs: bags in, metrics and the paper's figures out (no ROS).

Bags are read with rosbags' ``AnyReader`` and the ROS 2 Jazzy typestore, so this runs where no
ROS is installed. A run is the arrays of one bag (:class:`Run`, :func:`load_run`); the metrics
are pure functions of arrays (:func:`zero_crossings`, :func:`half_cycle_peaks`,
:func:`swing_metrics`, ...) that tests drive with synthetic signals; :func:`analyze` applies
them to a run, :func:`replay` runs the controller core again on the recorded joint states.

Definitions (``t`` [s] from the first joint state, steady state = the last third of the run):

- swing amplitude: median over the steady state of the half-cycle peaks ``max |theta|``
  between consecutive zero crossings of ``theta`` [rad];
- period: median time between crossings of ``theta`` through zero in the same direction [s];
- transient time: when the peak envelope (linear between peaks) first reaches 90 % of the
  steady amplitude (110 % if the run starts above it) [s];
- model energy: ``E(X, Xdot)``, the controller model's energy on the manifold at the modal state,
  what the regulator compares with the band ``[E-, E+]`` (the paper's comparison): the
  controller's own value from its state topic, else recomputed from the joint states [J];
- true energy: the simulated robot's mechanical energy (its own rigid body, links and the
  profile's unmodelled extras included, springs at zero motor displacement) of the measured state
  with the simulator's true joint rates, from the run's simulator parameters in the bag; NaN
  where the bag has neither [J];
- manifold tracking error: ``q_k - X_k(x_m, x_m_dot)`` of the first non-modal coordinate (``r``
  for the leg) in the steady state, with ``X`` as the controller computed it (its state topic),
  else from an embedding fitted to the model;
- energy injected by ``tau_E``: ``sum x_m_dot alpha tau_E dt`` over the run [J], the work of the
  energy action on the modal coordinate (from the controller's state topic).

The model is the run's controller's (``robot`` and its parameters): the swing metrics are of its
modal coordinate (``theta`` for the leg), so a new robot needs a model and no change here.

A quadruped run (:func:`analyze_quadruped`, :class:`QuadrupedMetrics`; :func:`analyze_bag`
picks it by the controller's ``robot``) is measured on its ground truth, ``/body/odometry`` and
``/feet/contacts`` (:func:`load_body`), over the same steady state:

- amplitude: median of the positive turning points (:func:`turning_points`) of the mode's
  dominant coordinate about the equilibrium, ``q_m - q*_m`` [m or rad], what the controller's
  ``amplitude_target`` names; period: median time between its upward crossings of ``q*_m``
  (:func:`upward_period`) [s], beside the exact normal mode's at the target;
- model energy as for the leg; true energy: the feet-pinned model's ``E(q, q_dot)`` at the
  ground-truth body state [J];
- distance to the manifold: each other body coordinate's largest ``|q_k - X_k(q_m, q_m_dot)|``
  (:func:`manifold_deviation`); contamination: the other linear modes' share of the
  oscillation energy (:func:`mode_contamination`);
- feet, over the whole run: the smallest normal force [N], the largest horizontal drift of a
  foot centre (slip) [m], the largest ``|F_x| / F_z``.

``report/quadruped_report.py`` applies the same functions over its hold window.
"""

from __future__ import annotations

import contextlib
import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from softleg_control.bags.recording import (
    KNOWN_TOPICS,
    JointStateDecoder,
    decode_float64_array,
    jazzy_typestore,
)
from softleg_control.errors import RecordingError
from softleg_control.models.base import MechanicalModel
from softleg_control.topics import (
    BODY_ODOMETRY,
    COMMANDS,
    CONTROLLER_STATE,
    DIAGNOSTICS,
    FOOT_CONTACTS,
    JOINT_STATES,
)

__all__ = [
    'JOINT_STATES', 'COMMANDS', 'CONTROLLER_STATE', 'CUSTOM_KEYS',
    'Run', 'RunMetrics', 'SwingMetrics', 'StateSeries', 'ReplayResult', 'load_run',
    'run_parameters', 'run_model', 'controller_parameters',
    'run_embedding', 'run_label', 'state_series', 'model_energy_series', 'true_energy_series',
    'true_energy',
    'zero_crossings', 'half_cycle_peaks', 'swing_metrics', 'steady_mask', 'tracking_error',
    'injected_energy', 'analyze', 'replay', 'write_figures', 'load_diagnostics',
    'BodySeries', 'load_body', 'odometry_pose',
    'turning_points', 'upward_period', 'mode_contamination', 'manifold_deviation',
    'is_quadruped', 'QuadrupedMetrics', 'analyze_quadruped', 'analyze_bag',
]


CUSTOM_KEYS = {'leg': 'softleg.leg', 'controller': 'softleg.controller',
               'simulator': 'softleg.simulator', 'run': 'softleg.run'}
"""``custom_data`` keys of a bag's ``metadata.yaml``: JSON objects of the run's parameters
(``leg`` the simulator's leg by field, ``controller`` / ``simulator`` by node parameter,
``run`` for the experiment's own: ``alpha``, ``profile``, ``duration``, ``seed``, ``backend``)."""

STEADY_FRACTION = 1.0 / 3.0
"""Steady state: the last third of the run."""


@dataclass(frozen=True, eq=False)
class Run:
    """The recorded arrays of one run, time-ordered.

    Attributes
    ----------
    name : str
        The bag directory's name.
    t_ns : ndarray, shape (n,)
        Joint state stamps [ns].
    position, velocity : ndarray, shape (n, 2)
        Joint angles ``(x1, x2)`` [rad] and rates [rad/s] (velocity empty if not recorded).
    command_t_ns : ndarray, shape (m,)
        Bag times of the motor commands [ns].
    command : ndarray, shape (m, 2)
        Motor displacements ``(d1, d2)`` [rad].
    state_t_ns : ndarray, shape (s,)
        Stamps of the controller state messages [ns].
    state : dict of str to ndarray
        Controller state quantities by name (``theta``, ``r``, ``X``, ``energy``, ...).
    joint_names : tuple of str
        Names of the joints in the order of ``position`` columns.
    parameters : dict
        The run's parameters from ``custom_data`` (see :data:`CUSTOM_KEYS`), by group.
    """

    name: str
    t_ns: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    command_t_ns: np.ndarray
    command: np.ndarray
    state_t_ns: np.ndarray
    state: dict[str, np.ndarray]
    joint_names: tuple[str, ...]
    parameters: dict[str, dict[str, Any]] = field(default_factory=dict)

    @property
    def t(self) -> np.ndarray:
        """Joint state times [s] from the first one."""
        return (self.t_ns - self.t_ns[0]) * 1e-9


def run_parameters(custom_data: Mapping[str, str] | None) -> dict[str, dict[str, Any]]:
    """The parameter groups of :data:`CUSTOM_KEYS` found in a bag's ``custom_data``.

    Raises
    ------
    RecordingError
        If a softleg entry is not a JSON object.
    """
    groups: dict[str, dict[str, Any]] = {}
    for group, key in CUSTOM_KEYS.items():
        if custom_data and key in custom_data:
            try:
                value = json.loads(custom_data[key])
            except json.JSONDecodeError as err:
                raise RecordingError(f'custom_data {key!r} is not JSON: {err}') from err
            if not isinstance(value, dict):
                raise RecordingError(f'custom_data {key!r} is not a JSON object: {value!r}')
            groups[group] = value
    return groups


METADATA_LIMIT = 16 * 2**20
"""Largest ``metadata.yaml`` read [bytes]: rosbag2's are kilobytes (the run's parameters)."""


@contextlib.contextmanager
def open_bag(path: str | Path, types: Mapping[str, str]):
    """The bag at ``path``, checked, open: ``(reader, connections of types, custom_data)``.

    ``types`` maps the topics wanted to their expected message types; the connections yielded
    are theirs. Every failure of the bag or its reading, in the ``with`` block too (a chunk cut
    short, a message that does not decode), is one :class:`RecordingError` naming the bag.

    Raises
    ------
    RecordingError
        If ``path`` is no bag folder; its ``metadata.yaml`` is missing, larger than
        :data:`METADATA_LIMIT`, not UTF-8, not YAML or not rosbag2's; a wanted topic is not
        CDR-encoded or of another type; the storage cannot be read.
    """
    from rosbags.highlevel import AnyReader

    path = Path(path)
    where = f'bag {str(path)!r}'
    if not path.is_dir():
        raise RecordingError(f'cannot read {where}: ' + (
            'not a folder (a rosbag2 bag is a folder holding metadata.yaml and its .mcap)'
            if path.exists() else 'no such folder'))
    meta = path / 'metadata.yaml'
    try:
        size = meta.stat().st_size
        if size > METADATA_LIMIT:
            raise RecordingError(f'{where}: metadata.yaml is {size} bytes, more than rosbag2 '
                                 f'writes ({METADATA_LIMIT}); not read')
        info = yaml.safe_load(meta.read_bytes().decode('utf8'))
        info = info['rosbag2_bagfile_information']
        custom = info.get('custom_data') or {}
        formats = {entry['topic_metadata']['name']: entry['topic_metadata'].get(
            'serialization_format') for entry in info.get('topics_with_message_count') or ()}
    except OSError as err:
        raise RecordingError(f'cannot read {where}: {err.strerror} ({meta.name})') from err
    except UnicodeDecodeError as err:
        raise RecordingError(f'{where}: metadata.yaml is not text (byte {err.start} is '
                             f'{err.object[err.start:err.start + 1]!r})') from err
    except yaml.YAMLError as err:
        mark = getattr(err, 'problem_mark', None)
        line = f' at line {mark.line + 1}' if mark is not None else ''
        raise RecordingError(f'{where}: metadata.yaml is not YAML{line}') from err
    except (KeyError, TypeError, AttributeError) as err:
        raise RecordingError(f'{where}: metadata.yaml is not a rosbag2 metadata file (no '
                             f'{err})') from err
    if not isinstance(custom, dict):
        raise RecordingError(f'{where}: its custom_data is not a mapping')
    for topic in types:
        if topic in formats and formats[topic] != 'cdr':
            raise RecordingError(f'{where}: {topic} is serialized as {formats[topic]!r}, not '
                                 'CDR')
    opened = False
    try:
        with AnyReader([path], default_typestore=jazzy_typestore()) as reader:
            opened = True
            wanted = [c for c in reader.connections if c.topic in types]
            for connection in wanted:
                if connection.msgtype != types[connection.topic]:
                    raise RecordingError(f'{where}: {connection.topic} is '
                                         f'{connection.msgtype}, not {types[connection.topic]}')
                encoding = getattr(connection.ext, 'serialization_format', 'cdr')
                if encoding != 'cdr':
                    raise RecordingError(f'{where}: {connection.topic} is serialized as '
                                         f'{encoding!r}, not CDR')
            yield reader, wanted, custom
    except RecordingError:
        raise
    except Exception as err:   # rosbags', mcap's and the decoders' errors of a damaged bag
        text = ' '.join(str(err).split()) or type(err).__name__
        hint = '' if opened else ' (a bag cut short? softleg-record --recover BAG NEW_BAG)'
        raise RecordingError(f'cannot read {where}: {text}{hint}') from err


def load_run(path: str | Path, joint_names: Sequence[str] | None = None,
             joint_topic: str = JOINT_STATES, command_topic: str = COMMANDS,
             state_topic: str = CONTROLLER_STATE) -> Run:
    """Read one bag into a :class:`Run`.

    Parameters
    ----------
    path : str or Path
        Bag directory (``metadata.yaml`` and its storage file).
    joint_names : sequence of str, optional
        Joints to pick from the joint states, by name; every joint, in the joint states' order,
        when omitted (the leg's ``(x1, x2)``, the quadruped's eight).

    Raises
    ------
    RecordingError
        If the bag cannot be read, has no joint states or a joint is missing.
    """
    path = Path(path)
    store = jazzy_typestore()
    t_ns, positions, velocities = [], [], []
    command_t, commands = [], []
    state_t, state_rows = [], []
    state_names: list[str] | None = None
    columns: list[int] | None = None
    column_names: tuple[str, ...] = ()
    decode_joints, decode_state = JointStateDecoder(store), JointStateDecoder(store)

    def decode_command(raw) -> tuple[float, ...]:
        return decode_float64_array(raw, store)

    types = {joint_topic: KNOWN_TOPICS[JOINT_STATES], command_topic: KNOWN_TOPICS[COMMANDS],
             state_topic: KNOWN_TOPICS[CONTROLLER_STATE]}
    with open_bag(path, types) as (reader, wanted, custom):
        if wanted:
            for connection, timestamp, raw in reader.messages(connections=wanted):
                if connection.topic == command_topic:
                    command_t.append(timestamp)
                    commands.append(decode_command(raw))
                elif connection.topic == joint_topic:
                    stamp, names, position, velocity, _ = decode_joints(raw)
                    if columns is None or names is not column_names:
                        joint_names = names if joint_names is None else joint_names
                        columns = _columns(list(names), joint_names, path)
                        column_names = names
                    t_ns.append(stamp)
                    positions.append([position[i] for i in columns])
                    if len(velocity) == len(names):
                        velocities.append([velocity[i] for i in columns])
                else:
                    stamp, names, values, _, _ = decode_state(raw)
                    if state_names is None:
                        state_names = list(names)
                    state_t.append(stamp)
                    state_rows.append(values)
    if not t_ns:
        raise RecordingError(f'bag {str(path)!r} has no messages on {joint_topic!r}')
    state_array = np.array(state_rows, dtype=float).reshape(len(state_rows),
                                                            len(state_names or ()))
    return Run(
        name=path.name,
        t_ns=np.array(t_ns, dtype=np.int64),
        position=np.array(positions, dtype=float),
        velocity=(np.array(velocities, dtype=float) if len(velocities) == len(t_ns)
                  else np.empty((0, len(joint_names)))),
        command_t_ns=np.array(command_t, dtype=np.int64),
        command=np.array(commands, dtype=float).reshape(
            len(commands), len(commands[0]) if commands else len(joint_names)),
        state_t_ns=np.array(state_t, dtype=np.int64),
        state={name: state_array[:, i] for i, name in enumerate(state_names or [])},
        joint_names=tuple(joint_names),
        parameters=run_parameters(custom),
    )


def load_diagnostics(path: str | Path, topic: str = DIAGNOSTICS
                     ) -> dict[str, list[tuple[int, dict[str, str]]]]:
    """The statuses on a bag's ``/diagnostics``: ``{name: [(stamp_ns, {key: value}), ...]}``.

    In bag order; the last entry of a node holds its run's totals (the nodes publish every
    second and once more at the end). Empty if the bag has no such topic.

    Raises
    ------
    RecordingError
        If the bag cannot be read.
    """
    store = jazzy_typestore()
    statuses: dict[str, list[tuple[int, dict[str, str]]]] = {}
    with open_bag(path, {topic: KNOWN_TOPICS[DIAGNOSTICS]}) as (reader, wanted, _):
        for connection, timestamp, raw in (reader.messages(connections=wanted) if wanted
                                           else ()):   # no connections: all of them
            message = store.deserialize_cdr(raw, connection.msgtype)
            for status in message.status:
                statuses.setdefault(status.name, []).append(
                    (timestamp, {kv.key: kv.value for kv in status.values}))
    return statuses


@dataclass(frozen=True, eq=False)
class BodySeries:
    """The quadruped's ground truth in a bag: ``/body/odometry`` and ``/feet/contacts``.

    Attributes
    ----------
    t_ns : ndarray, shape (n,)
        Odometry stamps [ns].
    q, q_dot : ndarray, shape (3, n)
        Body pose ``(x [m], z [m], psi [rad])`` and its rates in the world (``odom``) frame,
        from REP 103's ``-psi`` about +y and the twist in ``base_link``.
    feet_t_ns : ndarray, shape (k,)
        Foot contact stamps [ns].
    foot_force : ndarray, shape (k, 4, 2)
        Floor force on each foot ``(F_x, F_z)`` [N], legs in ``LEG_NAMES`` order.
    foot_position : ndarray, shape (k, 4, 2)
        Foot centres ``(x, z)`` [m].
    """

    t_ns: np.ndarray
    q: np.ndarray
    q_dot: np.ndarray
    feet_t_ns: np.ndarray
    foot_force: np.ndarray
    foot_position: np.ndarray

    @property
    def min_normal_force(self) -> float:
        """Smallest normal force of any foot over the run [N] (> 0: no foot left the floor)."""
        return float(np.min(self.foot_force[:, :, 1])) if self.feet_t_ns.size else math.nan

    @property
    def slip(self) -> float:
        """Largest horizontal distance of a foot centre from its first position [m]."""
        if not self.feet_t_ns.size:
            return math.nan
        return float(np.max(np.abs(self.foot_position[:, :, 0] - self.foot_position[0, :, 0])))

    @property
    def friction_ratio(self) -> float:
        """Largest ``|F_x| / F_z`` of any foot over the run.

        Below the friction coefficient: no foot slides.
        """
        if not self.feet_t_ns.size:
            return math.nan
        return float(np.max(np.abs(self.foot_force[:, :, 0]) / self.foot_force[:, :, 1]))

    @property
    def t(self) -> np.ndarray:
        """Odometry times [s] from the first one."""
        return (self.t_ns - self.t_ns[0]) * 1e-9


def odometry_pose(pose) -> tuple[float, float, float]:
    """Body pose ``(x [m], z [m], psi [rad])`` of a ``geometry_msgs/Pose`` on ``/body/odometry``.

    REP 103's ``odom -> base_link``: the position ``(x, 0, z)``, the rotation by ``-psi`` about
    +y, quaternion ``(0, -sin(psi/2), 0, cos(psi/2))``, so ``psi = -2 atan2(q_y, q_w)``.
    """
    return (pose.position.x, pose.position.z,
            -2.0 * math.atan2(pose.orientation.y, pose.orientation.w))


def load_body(path: str | Path, odometry_topic: str = BODY_ODOMETRY,
              feet_topic: str = FOOT_CONTACTS) -> BodySeries:
    """Read the quadruped's ``/body/odometry`` and ``/feet/contacts`` from a bag.

    Raises
    ------
    RecordingError
        If the bag cannot be read or has no odometry.
    """
    from softleg_control.models.quadruped import LEG_NAMES

    store = jazzy_typestore()
    decode_feet = JointStateDecoder(store)
    odometry, feet_t, feet = [], [], []
    types = {odometry_topic: KNOWN_TOPICS[BODY_ODOMETRY], feet_topic: KNOWN_TOPICS[FOOT_CONTACTS]}
    with open_bag(path, types) as (reader, wanted, _):
        for connection, _, raw in (reader.messages(connections=wanted) if wanted else ()):
            if connection.topic == odometry_topic:
                m = store.deserialize_cdr(raw, connection.msgtype)
                stamp, twist = m.header.stamp, m.twist.twist
                x, z, psi = odometry_pose(m.pose.pose)
                cos, sin = math.cos(psi), math.sin(psi)
                vx, vz = twist.linear.x, twist.linear.z   # base_link: rotate back
                odometry.append((stamp.sec * 1_000_000_000 + stamp.nanosec, x, z, psi,
                                 cos * vx - sin * vz, sin * vx + cos * vz,
                                 -twist.angular.y))
            else:
                stamp, names, values, _, _ = decode_feet(raw)
                index = {name: i for i, name in enumerate(names)}
                feet_t.append(stamp)
                feet.append([[values[index[f'{leg}_{what}']] for what in keys]
                             for keys in (('force_x', 'force_z'), ('x', 'z'))
                             for leg in LEG_NAMES])
    if not odometry:
        raise RecordingError(f'bag {str(path)!r} has no messages on {odometry_topic!r}')
    rows = np.array(odometry, dtype=float)
    feet_array = np.array(feet, dtype=float).reshape(len(feet), 2, 4, 2)
    return BodySeries(rows[:, 0].astype(np.int64), rows[:, 1:4].T, rows[:, 4:7].T,
                      np.array(feet_t, dtype=np.int64), feet_array[:, 0], feet_array[:, 1])


def _columns(names: list[str], joint_names: Sequence[str], path: Path) -> list[int]:
    missing = [name for name in joint_names if name not in names]
    if missing:
        raise RecordingError(f'bag {str(path)!r}: joints {missing} not in the joint states '
                             f'{names}')
    return [names.index(name) for name in joint_names]


# ----------------------------------------------------------------- metrics on arrays


def zero_crossings(t: np.ndarray, x: np.ndarray,
                   hysteresis: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Times at which ``x`` crosses zero, and the direction of each crossing.

    A crossing counts only once ``x`` has gone beyond ``hysteresis`` on the other side since the
    previous one (a Schmitt trigger: noise around zero makes no extra crossings). Its time is the
    linear interpolation of the last sign change of ``x`` before that.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Times [s], increasing.
    x : ndarray, shape (n,)
        Signal.
    hysteresis : float
        Half-width of the dead band around zero, >= 0 (units of ``x``).

    Returns
    -------
    times : ndarray
        Crossing times [s].
    directions : ndarray of int
        +1 for an upward crossing, -1 for a downward one.
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    level = np.where(x > hysteresis, 1, np.where(x < -hysteresis, -1, 0))
    beyond = np.flatnonzero(level)
    flips = beyond[1:][level[beyond[1:]] != level[beyond[:-1]]]
    if flips.size == 0:
        return np.empty(0), np.empty(0, dtype=int)
    positive = x >= 0.0
    changes = np.flatnonzero(positive[1:] != positive[:-1])  # sign change between k and k+1
    k = changes[np.searchsorted(changes, flips, side='left') - 1]
    x0, x1 = x[k], x[k + 1]
    times = t[k] + (t[k + 1] - t[k]) * x0 / (x0 - x1)
    return times, level[flips]


def half_cycle_peaks(t: np.ndarray, x: np.ndarray,
                     hysteresis: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Time and value of ``max |x|`` in each half cycle between consecutive zero crossings.

    Parameters are those of :func:`zero_crossings`; the partial half cycles before the first and
    after the last crossing are left out.

    Returns
    -------
    times : ndarray
        Times [s] of the peaks.
    peaks : ndarray
        Peak values of ``|x|``.
    """
    t = np.asarray(t, dtype=float)
    magnitude = np.abs(np.asarray(x, dtype=float))
    crossings, _ = zero_crossings(t, x, hysteresis)
    bounds = np.searchsorted(t, crossings)
    times, peaks = [], []
    for start, stop in zip(bounds[:-1], bounds[1:], strict=True):
        if stop > start:
            k = start + int(np.argmax(magnitude[start:stop]))
            times.append(t[k])
            peaks.append(magnitude[k])
    return np.array(times), np.array(peaks)


def steady_mask(t: np.ndarray, fraction: float = STEADY_FRACTION) -> np.ndarray:
    """Boolean mask of the samples in the last ``fraction`` of the time span of ``t``."""
    t = np.asarray(t, dtype=float)
    if t.size == 0:
        return np.zeros(0, dtype=bool)
    return t >= t[-1] - fraction * (t[-1] - t[0])


@dataclass(frozen=True)
class SwingMetrics:
    """Swing of one run (see the module docstring for the definitions).

    Attributes
    ----------
    amplitude : float
        Steady-state swing amplitude [rad]; the largest ``|theta|`` of the steady state when it
        holds no full half cycle.
    period : float
        Steady-state oscillation period [s] (NaN with fewer than two same-direction crossings).
    transient_time : float
        Time [s] from the start at which the peak envelope reaches 90 % of ``amplitude``
        (110 % when the first half-cycle peak is above ``amplitude``); NaN if it never does.
    half_cycles : int
        Half cycles in the steady state.
    """

    amplitude: float
    period: float
    transient_time: float
    half_cycles: int


def swing_metrics(t: np.ndarray, theta: np.ndarray,
                  fraction: float = STEADY_FRACTION) -> SwingMetrics:
    """Amplitude, period and transient time of the swing ``theta(t)``.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Times [s], increasing.
    theta : ndarray, shape (n,)
        Swing angle [rad].
    fraction : float
        Steady state: the last ``fraction`` of the run.

    Notes
    -----
    Crossings use a dead band of 5 % of the largest ``|theta|``, so that sensor noise near the
    upright makes no extra half cycles.
    """
    t = np.asarray(t, dtype=float)
    theta = np.asarray(theta, dtype=float)
    hysteresis = 0.05 * float(np.max(np.abs(theta))) if theta.size else 0.0
    steady = steady_mask(t, fraction)
    t_steady = t[steady][0] if steady.any() else math.inf
    peak_t, peaks = half_cycle_peaks(t, theta, hysteresis)
    in_steady = peak_t >= t_steady
    if in_steady.any():
        amplitude = float(np.median(peaks[in_steady]))
    else:
        amplitude = float(np.max(np.abs(theta[steady]))) if steady.any() else math.nan
    crossings, directions = zero_crossings(t, theta, hysteresis)
    cycles = [np.diff(crossings[(directions == d) & (crossings >= t_steady)]) for d in (1, -1)]
    cycles = np.concatenate(cycles)
    period = float(np.median(cycles)) if cycles.size else math.nan
    if peaks.size and peaks[0] < amplitude:  # growing: the envelope starts at |theta(0)|
        peak_t = np.concatenate([[t[0]], peak_t])
        peaks = np.concatenate([[abs(theta[0])], peaks])
    transient = _envelope_reaches(peak_t, peaks, amplitude) - t[0]
    return SwingMetrics(amplitude, period, float(transient), int(np.count_nonzero(in_steady)))


def _envelope_reaches(times: np.ndarray, envelope: np.ndarray, final: float) -> float:
    """First time the piecewise-linear ``envelope`` reaches 90 % (or 110 %) of ``final``."""
    if envelope.size == 0 or not math.isfinite(final) or final <= 0.0:
        return math.nan
    rising = envelope[0] < final
    target = (0.9 if rising else 1.1) * final
    reached = envelope >= target if rising else envelope <= target
    k = int(np.argmax(reached))
    if not reached[k]:
        return math.nan
    if k == 0:
        return float(times[0])
    e0, e1 = envelope[k - 1], envelope[k]
    return float(times[k - 1] + (times[k] - times[k - 1]) * (target - e0) / (e1 - e0))


def tracking_error(r: np.ndarray, X: np.ndarray) -> tuple[float, float]:
    """RMS and largest magnitude of ``r - X`` [m] over the samples where both are finite."""
    error = np.asarray(r, dtype=float) - np.asarray(X, dtype=float)
    error = error[np.isfinite(error)]
    if error.size == 0:
        return math.nan, math.nan
    return float(np.sqrt(np.mean(error ** 2))), float(np.max(np.abs(error)))


def injected_energy(t: np.ndarray, theta_dot: np.ndarray, tau_theta: np.ndarray) -> float:
    """Work of the energy action, ``sum_k theta_dot_k tau_theta_k (t_{k+1} - t_k)`` [J].

    The torque of step ``k`` is held until ``t_{k+1}`` (zero-order hold, as the simulator applies
    commands); steps without a torque (NaN: safe command) contribute nothing.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Controller step times [s].
    theta_dot : ndarray, shape (n,)
        Swing rate [rad/s].
    tau_theta : ndarray, shape (n,)
        Swing torque [N m].
    """
    power = np.asarray(theta_dot, dtype=float) * np.asarray(tau_theta, dtype=float)
    power = np.where(np.isfinite(power), power, 0.0)
    return float(np.sum(power[:-1] * np.diff(np.asarray(t, dtype=float))))


def turning_points(t: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Times [s] and values of the positive turning points of ``u(t)`` (a signal about zero).

    The half-cycle peaks (:func:`half_cycle_peaks`, dead band 5 % of the largest ``|u|``) of
    the half cycles where ``u > 0``: for a body coordinate minus its equilibrium value, the
    amplitude the controller's target names (units of ``u``).
    """
    t = np.asarray(t, dtype=float)
    u = np.asarray(u, dtype=float)
    if not u.size:
        return np.empty(0), np.empty(0)
    times, peaks = half_cycle_peaks(t, u, 0.05 * float(np.max(np.abs(u))))
    positive = np.interp(times, t, u) > 0.0
    return times[positive], peaks[positive]


def upward_period(t: np.ndarray, u: np.ndarray, hysteresis: float) -> float:
    """Median time [s] between upward zero crossings of ``u(t)`` (NaN with fewer than two).

    ``hysteresis`` is the dead band of :func:`zero_crossings` (units of ``u``).
    """
    crossings, directions = zero_crossings(t, u, hysteresis)
    cycles = np.diff(crossings[directions == 1])
    return float(np.median(cycles)) if cycles.size else math.nan


def mode_contamination(model: MechanicalModel, q: np.ndarray,
                       q_dot: np.ndarray) -> dict[str, float]:
    """Each linear mode's share of the oscillation energy along ``(q, q_dot)`` (sums to 1).

    With the model's ``M``-orthonormal linear mode shapes ``Phi`` at the equilibrium ``q*``
    (:meth:`~softleg_control.models.base.MechanicalModel.linear_modes`), the modal coordinates
    are ``eta = Phi^T M(q*) (q - q*)``, ``eta_dot = Phi^T M(q*) q_dot``, and mode ``j`` holds
    ``E_j = (eta_dot_j^2 + omega_j^2 eta_j^2) / 2`` [J]; its share is ``sum_t E_j / sum_t
    sum_i E_i`` over the samples. A pure linear mode gives 1 to its own and 0 to the others:
    the other modes' shares are the run's contamination (NaN without samples or motion).

    Parameters
    ----------
    q, q_dot : ndarray, shape (n, k)
        Coordinates and rates (units of the model's coordinates, per second).
    """
    modes = model.linear_modes()
    q0 = model.equilibrium()
    projection = modes.shapes.T @ np.asarray(model.mass_matrix(tuple(q0)), dtype=float)
    eta = projection @ (np.asarray(q, dtype=float) - q0[:, None])
    eta_dot = projection @ np.asarray(q_dot, dtype=float)
    energy = 0.5 * np.sum(eta_dot ** 2 + (modes.frequencies[:, None] * eta) ** 2, axis=1)
    total = float(np.sum(energy))
    return {name or f'mode {j}': (float(energy[j] / total) if total > 0.0 else math.nan)
            for j, name in enumerate(modes.names)}


# ----------------------------------------------------------------- runs


def _config_parameters(node_name: str) -> dict[str, Any]:
    from softleg_control.config import config_file, load_parameters
    from softleg_control.errors import ConfigError

    try:
        return load_parameters(config_file(), node_name)
    except ConfigError:
        return {}


def controller_parameters(run: Run) -> dict[str, Any]:
    """The controller node's flat parameters of a run: ``custom_data``, else the config's.

    Bags of the first release kept the leg only in the ``leg`` group: its ``leg.*`` fill in
    where the controller's own are absent.
    """
    if 'controller' in run.parameters:
        params = dict(run.parameters['controller'])
    else:
        params = _config_parameters('softleg_controller')
    if not any(name.startswith('leg.') for name in params):
        params.update({f'leg.{name}': value
                       for name, value in run.parameters.get('leg', {}).items()})
    return params


def run_model(run: Run) -> MechanicalModel:
    """The model of the run's controller (:func:`controller_parameters`: ``robot`` ...)."""
    from softleg_control.control.controller import model_from_parameters

    return model_from_parameters(controller_parameters(run))


def run_embedding(run: Run):
    """The Eigenmanifold embedding the run's controller used (its file, or fitted again)."""
    return _run_controller(run).embedding


def run_label(run: Run) -> str:
    """The run's energy law as its figures and tables name it; the bag name when unknown.

    ``alpha = 0.5 N m`` for the laws of gain ``alpha``; the adaptive law (which has none) by
    its target: ``sway x 0.05 m (adaptive)``, or ``adaptive, band [21.0, 22.0] J``.
    """
    controller = run.parameters.get('controller', {})
    if controller.get('regulator') == 'adaptive':
        target = float(controller.get('amplitude_target', 0.0))
        if target > 0.0:
            model = run_model(run)
            m = model.modal_index(controller.get('mode'))
            return (f'{model.mode_name(m)} {model.coordinates[m]} {target:g} {model.units[m]} '
                    '(adaptive)')
        return (f'adaptive, band [{controller.get("energy_lower")}, '
                f'{controller.get("energy_upper")}] J')
    alpha = run.parameters.get('run', {}).get('alpha', controller.get('alpha'))
    return f'alpha = {alpha} N m' if alpha is not None else run.name


@dataclass(frozen=True, eq=False)
class StateSeries:
    """The model's state along the measured joint states.

    Attributes
    ----------
    coordinates : tuple of str
        The model's coordinate names; each is also an attribute (``series.theta``), as is its
        rate (``series.theta_dot``).
    q, q_dot : ndarray, shape (n, N)
        Coordinates and rates (rates NaN where the joint states carry none).
    modal : int
        Index of the controller's modal coordinate.
    """

    coordinates: tuple[str, ...]
    q: np.ndarray
    q_dot: np.ndarray
    modal: int

    def __getattr__(self, name: str) -> np.ndarray:
        if name.startswith('_') or name in ('coordinates', 'q', 'q_dot', 'modal'):
            raise AttributeError(name)
        if name in self.coordinates:
            return self.q[self.coordinates.index(name)]
        if name.endswith('_dot') and name[:-4] in self.coordinates:
            return self.q_dot[self.coordinates.index(name[:-4])]
        raise AttributeError(name)


def state_series(run: Run, model: MechanicalModel, modal: int | None = None) -> StateSeries:
    """The run's joint states in the model's coordinates (rates from the recorded joint rates).

    ``modal`` defaults to the run's controller's mode.
    """
    if modal is None:
        modal = model.modal_index(controller_parameters(run).get('mode') or None)
    position = tuple(run.position.T)
    rates = run.velocity.size > 0
    velocity = tuple(run.velocity.T) if rates else tuple(np.zeros_like(run.position.T))
    q, q_dot = model.from_joints(position, velocity)
    q = np.asarray(q, dtype=float).reshape(len(model.coordinates), -1)
    q_dot = np.asarray(q_dot, dtype=float).reshape(q.shape)
    if not rates:
        q_dot = np.full_like(q, np.nan)
    return StateSeries(tuple(model.coordinates), q, q_dot, modal)


@dataclass(frozen=True)
class RunMetrics:
    """Everything :func:`analyze` reports on one run (NaN: not available in the bag).

    Attributes
    ----------
    name, label : str
        Bag name; ``alpha = ...`` label.
    alpha : float
        The run's energy gain [N m] (NaN if unknown).
    samples : int
        Joint states.
    duration : float
        Time from the first to the last joint state [s].
    amplitude, period, transient_time : float
        :class:`SwingMetrics` of the modal coordinate [rad], [s], [s].
    model_energy_mean, model_energy_min, model_energy_max : float
        Model energy ``E(X, Xdot)`` over the steady state [J] (module docstring).
    model_energy_source : str
        ``controller`` (its state topic) or ``joint_states`` (recomputed).
    true_energy_mean, true_energy_min, true_energy_max : float
        The simulated robot's true mechanical energy over the steady state [J].
    tracking_rms, tracking_max : float
        ``q_k - X_k`` of :attr:`tracking_coordinate` over the steady state (its units).
    tracking_coordinate, tracking_unit : str
        The first non-modal coordinate (``r`` for the leg) and its unit (``m``).
    tracking_source : str
        ``controller`` (its X) or ``refit`` (an embedding fitted again to the model).
    energy_injected : float
        Work of the energy action ``alpha tau_E`` on the modal coordinate over the run [J].
    """

    name: str
    label: str
    alpha: float
    samples: int
    duration: float
    amplitude: float
    period: float
    transient_time: float
    model_energy_mean: float
    model_energy_min: float
    model_energy_max: float
    model_energy_source: str
    true_energy_mean: float
    true_energy_min: float
    true_energy_max: float
    tracking_rms: float
    tracking_max: float
    tracking_coordinate: str
    tracking_unit: str
    tracking_source: str
    energy_injected: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (NaN becomes None)."""
        return {key: (None if isinstance(value, float) and not math.isfinite(value) else value)
                for key, value in asdict(self).items()}


def model_energy_series(run: Run, model: MechanicalModel | None = None
                        ) -> tuple[np.ndarray, np.ndarray, str]:
    """Model energy ``E(X, Xdot)`` over time: ``(t [s], E [J], source)`` (module docstring).

    The controller's value (state topic ``energy``) where recorded; else ``E(X, Xdot)`` of the
    run's embedding at the measured modal state (needs the joint rates).
    """
    if 'energy' in run.state:
        return (run.state_t_ns - run.t_ns[0]) * 1e-9, run.state['energy'], 'controller'
    model = model if model is not None else run_model(run)
    if run.velocity.size:
        series = state_series(run, model)
        X, X_dot = run_embedding(run).reference(series.q[series.modal],
                                                series.q_dot[series.modal])
        return run.t, np.asarray(model.energy(X, X_dot)), 'joint_states'
    return run.t, np.full(run.t.shape, np.nan), 'none'


def true_energy_series(run: Run) -> tuple[np.ndarray, np.ndarray]:
    """The simulated robot's true mechanical energy over time: ``(t [s], E [J])``.

    Built from the run's simulator parameters (``custom_data``: leg, profile, effects) and the
    measured joint angles with the simulator's true joint rates; the springs at zero motor
    displacement (the robot's own mechanical energy, comparable with the model energy). NaN
    when the bag lacks the simulator's parameters or the joint rates, and for robots other than
    the leg (the quadruped's contacts and body are not in its joint states; its ground truth is
    :func:`load_body`).
    """
    if 'simulator' not in run.parameters or not run.velocity.size \
            or run.parameters['simulator'].get('robot', 'leg') != 'leg':
        return run.t, np.full(run.t.shape, np.nan)
    (x1, x2), (v1, v2) = run.position.T, run.velocity.T
    return run.t, true_energy(run.parameters['simulator'])(x1, x2, v1, v2)


def true_energy(simulator: Mapping[str, Any]) -> Callable:
    """``energy(x1, x2, x1_dot, x2_dot) -> E`` [J] of the robot the ``simulator`` parameters build.

    The simulated leg's mechanical energy (leg, profile, effects; springs at zero motor
    displacement) of joint angles [rad] and rates [rad/s], numpy-vectorized: the true energy of
    :func:`true_energy_series` and of the bags' ``/softleg/energy``. Built once per parameters
    in a process (:data:`_TRUE_ENERGIES`): building the robot took 6-12 ms of every headless
    run.
    """
    from softleg_sim.simulation import settings_from_parameters

    key = json.dumps(dict(simulator), sort_keys=True, default=repr)
    energy = _TRUE_ENERGIES.get(key)
    if energy is None:
        body = settings_from_parameters(dict(simulator)).simulation().plant.body

        def energy(x1, x2, v1, v2):
            return body.kinetic_energy(x1, x2, v1, v2, xp=np) + body.potential(x1, x2, xp=np)

        if len(_TRUE_ENERGIES) >= 64:
            _TRUE_ENERGIES.pop(next(iter(_TRUE_ENERGIES)))
        _TRUE_ENERGIES[key] = energy
    return energy


_TRUE_ENERGIES: dict[str, Callable] = {}
"""The :func:`true_energy` of the last 64 simulator parameters (as sorted JSON) seen."""


def _steady_stats(t: np.ndarray, values: np.ndarray) -> tuple[float, float, float]:
    """Mean, min and max of the finite ``values`` over the steady state (NaN if none)."""
    values = np.asarray(values, dtype=float)[steady_mask(t)]
    values = values[np.isfinite(values)]
    if not values.size:
        return (math.nan,) * 3
    return float(np.mean(values)), float(np.min(values)), float(np.max(values))


def analyze(run: Run, model: MechanicalModel | None = None, embedding=None) -> RunMetrics:
    """Metrics of one run (definitions in the module docstring).

    Parameters
    ----------
    run : Run
    model : MechanicalModel, optional
        The controller's model; :func:`run_model` by default.
    embedding : Embedding, optional
        For the tracking error when the bag holds no controller state; :func:`run_embedding`
        by default.
    """
    model = model if model is not None else run_model(run)
    series = state_series(run, model)
    modal = series.modal
    names = model.coordinates
    tracked = next(c for i, c in enumerate(names) if i != modal)
    t = run.t
    swing = swing_metrics(t, series.q[modal])
    te, model_energy, model_energy_source = model_energy_series(run, model)
    _, true_energy = true_energy_series(run)
    if f'X_{tracked}' in run.state and tracked in run.state:
        ts = (run.state_t_ns - run.t_ns[0]) * 1e-9
        steady = steady_mask(ts)
        rms, worst = tracking_error(run.state[tracked][steady],
                                    run.state[f'X_{tracked}'][steady])
        tracking_source = 'controller'
    elif run.velocity.size:
        embedding = embedding if embedding is not None else run_embedding(run)
        steady = steady_mask(t)
        X, _ = embedding.reference(series.q[modal][steady], series.q_dot[modal][steady])
        rms, worst = tracking_error(series.q[names.index(tracked)][steady],
                                    X[names.index(tracked)])
        tracking_source = 'refit'
    else:
        rms = worst = math.nan
        tracking_source = 'none'
    rate = f'{names[modal]}_dot'
    if {rate, 'alpha', 'tau_E'} <= run.state.keys():
        injected = injected_energy(run.state_t_ns * 1e-9, run.state[rate],
                                   run.state['alpha'] * run.state['tau_E'])
    else:
        injected = math.nan
    alpha = run.parameters.get('run', {}).get('alpha',
                                              run.parameters.get('controller', {}).get('alpha'))
    model_stats = _steady_stats(te, model_energy)
    true_stats = _steady_stats(t, true_energy)
    return RunMetrics(
        name=run.name, label=run_label(run),
        alpha=float(alpha) if alpha is not None else math.nan,
        samples=int(t.size), duration=float(t[-1]),
        amplitude=swing.amplitude, period=swing.period, transient_time=swing.transient_time,
        model_energy_mean=model_stats[0], model_energy_min=model_stats[1],
        model_energy_max=model_stats[2], model_energy_source=model_energy_source,
        true_energy_mean=true_stats[0], true_energy_min=true_stats[1],
        true_energy_max=true_stats[2], tracking_rms=rms, tracking_max=worst,
        tracking_coordinate=tracked, tracking_unit=model.units[names.index(tracked)],
        tracking_source=tracking_source, energy_injected=injected)


# ----------------------------------------------------------------- quadruped


def is_quadruped(run: Run) -> bool:
    """Whether the run's controller drove the quadruped (its ``robot`` parameter)."""
    return controller_parameters(run).get('robot', 'leg') == 'quadruped'


def manifold_deviation(model: MechanicalModel, embedding, q: np.ndarray, q_dot: np.ndarray,
                       modal: int) -> dict[str, float]:
    """Largest ``|q_k - X_k(q_m, q_m_dot)|`` of each non-modal coordinate ``k`` (its unit).

    The distance of the samples ``(q, q_dot)`` (shape ``(n, s)``) from the Eigenmanifold of the
    ``embedding`` with modal coordinate ``modal``, by coordinate name; NaN without samples.
    """
    names = model.coordinates
    q = np.asarray(q, dtype=float)
    if not q.shape[1]:
        return {name: math.nan for k, name in enumerate(names) if k != modal}
    X, _ = embedding.reference(q[modal], np.asarray(q_dot, dtype=float)[modal])
    return {name: float(np.max(np.abs(q[k] - X[k]))) for k, name in enumerate(names)
            if k != modal}


@dataclass(frozen=True)
class QuadrupedMetrics:
    """What :func:`analyze_quadruped` reports on one quadruped run (NaN: not available).

    On the ground truth (``/body/odometry``, ``/feet/contacts``); "steady state" as for the
    leg, the last third of the run.

    Attributes
    ----------
    name, label : str
        Bag name; ``mode coordinate target unit`` (``heave z 0.01 m``; ``heave energy band``
        for a run without a target).
    mode, coordinate, unit : str
        The controller's mode, its dominant body coordinate and that one's unit (``m`` or
        ``rad``).
    target : float
        The controller's amplitude target (``unit``); 0 when it regulated the energy band.
    samples : int
        Odometry messages.
    duration : float
        Time from the first to the last odometry message [s].
    amplitude : float
        Median of the positive turning points of ``q_m - q*_m`` over the steady state
        (``unit``): the amplitude about the equilibrium, what ``target`` names.
    period : float
        Median time between upward crossings of ``q_m`` through ``q*_m`` over the steady
        state [s].
    exact_period : float
        Period of the exact normal mode of amplitude ``target`` [s]
        (:func:`~softleg_control.manifold.normal_modes.nnm_family`); NaN without a target.
    model_energy_mean, model_energy_min, model_energy_max : float
        The controller's model energy ``E(X, Xdot)`` over the steady state [J].
    true_energy_mean, true_energy_min, true_energy_max : float
        The feet-pinned model's energy ``E(q, q_dot)`` of the ground-truth body state over the
        steady state [J] (the legs' state follows from the pinned feet).
    units : dict of str to str
        Each body coordinate's unit, by name.
    deviations : dict of str to float
        Distance to the mode's manifold: each other body coordinate's largest deviation from the
        run's embedding ``X_k(q_m, q_m_dot)`` over the steady state (its unit).
    contamination : dict of str to float
        The other linear modes' share of the oscillation energy over the steady state
        (:func:`mode_contamination`), by mode name.
    min_normal_force : float
        Smallest normal force of any foot over the run [N].
    slip : float
        Largest horizontal drift of a foot centre over the run [m].
    friction_ratio : float
        Largest ``|F_x| / F_z`` of any foot over the run.
    """

    name: str
    label: str
    mode: str
    coordinate: str
    unit: str
    target: float
    samples: int
    duration: float
    amplitude: float
    period: float
    exact_period: float
    model_energy_mean: float
    model_energy_min: float
    model_energy_max: float
    true_energy_mean: float
    true_energy_min: float
    true_energy_max: float
    units: dict[str, str]
    deviations: dict[str, float]
    contamination: dict[str, float]
    min_normal_force: float
    slip: float
    friction_ratio: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (NaN becomes None), with ``robot: quadruped``."""
        def clean(value):
            if isinstance(value, dict):
                return {key: clean(item) for key, item in value.items()}
            return None if isinstance(value, float) and not math.isfinite(value) else value

        return dict(robot='quadruped', **clean(asdict(self)))


def analyze_quadruped(run: Run, body: BodySeries, model: MechanicalModel | None = None,
                      embedding=None) -> QuadrupedMetrics:
    """Metrics of one quadruped run (:class:`QuadrupedMetrics`) from its bag's arrays.

    Parameters
    ----------
    run : Run
        The bag's joint and controller states (:func:`load_run`).
    body : BodySeries
        Its ground truth (:func:`load_body`).
    model, embedding : optional
        The controller's model and embedding; :func:`run_model`, :func:`run_embedding` by
        default.
    """
    from softleg_control.manifold.normal_modes import nnm_family

    model = model if model is not None else run_model(run)
    params = controller_parameters(run)
    mode = params['mode']
    target = float(params.get('amplitude_target', 0.0))
    m = model.modal_index(mode)
    q0 = model.equilibrium()
    t = body.t
    steady = steady_mask(t)
    u = body.q[m] - q0[m]
    times, peaks = turning_points(t, u)
    steady_peaks = peaks[times >= t[steady][0]]
    amplitude = float(np.median(steady_peaks)) if steady_peaks.size else math.nan
    period = upward_period(t[steady], u[steady], 0.05 * float(np.max(np.abs(u[steady]))))
    exact_period = float(nnm_family(model, [target], mode=mode)[0].period) if target > 0.0 \
        else math.nan
    embedding = embedding if embedding is not None else run_embedding(run)
    q, q_dot = body.q[:, steady], body.q_dot[:, steady]
    te, model_energy, _ = model_energy_series(run, model)
    model_stats = _steady_stats(te, model_energy)
    true_stats = _steady_stats(t, model.energy(body.q, body.q_dot))
    contamination = mode_contamination(model, q, q_dot)
    contamination.pop(mode, None)
    coordinate, unit = model.coordinates[m], model.units[m]
    return QuadrupedMetrics(
        name=run.name, label=(f'{mode} {coordinate} {target:g} {unit}' if target > 0.0
                              else f'{mode} energy band'), mode=mode,
        coordinate=coordinate, unit=unit, target=target, samples=int(t.size),
        duration=float(t[-1]), amplitude=amplitude, period=period,
        exact_period=exact_period, model_energy_mean=model_stats[0],
        model_energy_min=model_stats[1], model_energy_max=model_stats[2],
        true_energy_mean=true_stats[0], true_energy_min=true_stats[1],
        true_energy_max=true_stats[2],
        units=dict(zip(model.coordinates, model.units, strict=True)),
        deviations=manifold_deviation(model, embedding, q, q_dot, m),
        contamination=contamination, min_normal_force=body.min_normal_force, slip=body.slip,
        friction_ratio=body.friction_ratio)


def analyze_bag(path: str | Path, run: Run | None = None) -> RunMetrics | QuadrupedMetrics:
    """The metrics of one bag: :func:`analyze_quadruped` of a quadruped's, else :func:`analyze`.

    ``run`` is the bag's :func:`load_run` if already read.
    """
    run = run if run is not None else load_run(path)
    if is_quadruped(run):
        return analyze_quadruped(run, load_body(path))
    return analyze(run)


# ----------------------------------------------------------------- replay


@dataclass(frozen=True)
class ReplayResult:
    """Outcome of :func:`replay`.

    Attributes
    ----------
    steps : int
        Joint states replayed.
    compared : int
        Commands compared.
    reference : str
        What the replayed commands were compared with: ``commands`` (the command topic, one per
        joint state, in order) or ``state`` (``d1 .. dm`` of the controller state, by stamp).
    max_abs_difference : float
        Largest ``|d_replayed - d_recorded|`` [rad].
    reproduced : bool
        Whether every command was reproduced to ``tolerance``.
    tolerance : float
        [rad].
    """

    steps: int
    compared: int
    reference: str
    max_abs_difference: float
    reproduced: bool
    tolerance: float


def replay(run: Run, controller_factory: Callable[[], Any] | None = None,
           tolerance: float = 1e-12) -> ReplayResult:
    """Run the controller core again on the recorded joint states and compare the commands.

    The replayed controller gets the joint angles and stamps exactly as recorded, so a node that
    ran the same core on every joint state, in order, is reproduced to rounding (here: exactly).

    Parameters
    ----------
    run : Run
    controller_factory : callable, optional
        Returns a fresh :class:`~softleg_control.control.controller.Controller`; by default
        one built
        from the run's leg, controller parameters and embedding.
    tolerance : float
        Largest accepted difference [rad].

    Raises
    ------
    RecordingError
        If the bag has neither one command per joint state nor the controller state.
    """
    if controller_factory is None:
        controller = _run_controller(run)
    else:
        controller = controller_factory()
    m = len(controller.joint_names)
    replayed = np.empty((run.t_ns.size, m))
    for k, (t_ns, position) in enumerate(zip(run.t_ns.tolist(), run.position.tolist(),
                                             strict=True)):
        replayed[k] = controller.step(position, t_ns).command
    displacements = [f'd{i + 1}' for i in range(m)]
    if run.command.shape[0] == run.t_ns.size:
        reference, recorded = 'commands', run.command
    elif set(displacements) <= run.state.keys():
        index = np.searchsorted(run.t_ns, run.state_t_ns)
        if np.any(index >= run.t_ns.size) or np.any(run.t_ns[np.minimum(
                index, run.t_ns.size - 1)] != run.state_t_ns):
            raise RecordingError(f'{run.name}: controller state stamps do not match joint states')
        reference = 'state'
        replayed = replayed[index]
        recorded = np.column_stack([run.state[name] for name in displacements])
    else:
        raise RecordingError(
            f'{run.name}: {run.command.shape[0]} commands for {run.t_ns.size} joint states and '
            'no controller state: nothing to compare the replay with')
    difference = float(np.max(np.abs(replayed - recorded))) if recorded.size else math.nan
    return ReplayResult(int(run.t_ns.size), int(recorded.shape[0]), reference, difference,
                        bool(recorded.size) and difference <= tolerance, tolerance)


def _run_controller(run: Run):
    """The run's controller as its node built it (leg and parameters of the run)."""
    from softleg_control.control.controller import controller_from_parameters

    params = controller_parameters(run)
    params.setdefault('joint_names', list(run.joint_names))
    return controller_from_parameters(params)


# ----------------------------------------------------------------- figures


def write_figures(runs: Sequence[Run], directory: str | Path) -> list[Path]:
    """The paper's figures for ``runs`` as PNG files in ``directory`` (created if missing).

    - ``fig4_<run>.png``: every coordinate over time (``theta`` and ``r`` for the leg), the
      non-modal ones with their manifold reference ``X`` (the paper's Fig. 4), one per run;
    - ``fig5a_cartesian.png``: the body's path in the sagittal plane, every run (Fig. 5a; for
      models with a ``body_position``);
    - ``fig5b_manifold.png``: the steady-state trajectories ``(x_m, x_m_dot, q_k)`` on the
      surface ``q_k = X_k(x_m, x_m_dot)`` of the first non-modal coordinate (Fig. 5b);
    - ``energy.png``: model and true energy over time with the band ``[E-, E+]``.

    Returns
    -------
    list of Path
        The files written.
    """
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    if not runs:
        return []
    written = []
    model = run_model(runs[0])
    embedding = run_embedding(runs[0])
    series = [state_series(run, model) for run in runs]
    modal = series[0].modal
    names, units = model.coordinates, model.units
    modal_name, modal_unit = names[modal], units[modal]
    others = [i for i in range(len(names)) if i != modal]
    rate_label = f'{modal_name}_dot [{modal_unit}/s]'

    for run, state in zip(runs, series, strict=True):
        fig, axes = plt.subplots(len(names), 1, sharex=True, figsize=(10, 2.5 * len(names)))
        axes[0].plot(run.t, state.q[modal], lw=0.8)
        axes[0].set_ylabel(f'{modal_name} [{modal_unit}]')
        X, _ = (embedding.reference(state.q[modal], state.q_dot[modal]) if run.velocity.size
                else (None, None))
        for ax, i in zip(axes[1:], others, strict=True):
            ax.plot(run.t, state.q[i], lw=0.8, label=names[i])
            if f'X_{names[i]}' in run.state:
                ax.plot((run.state_t_ns - run.t_ns[0]) * 1e-9, run.state[f'X_{names[i]}'], '--',
                        lw=0.8, label=f'X({modal_name}, {modal_name}_dot)')
            elif X is not None:
                ax.plot(run.t, X[i], '--', lw=0.8, label=f'X({modal_name}, {modal_name}_dot), '
                        'refit')
            ax.set_ylabel(f'{names[i]} [{units[i]}]')
            ax.legend(loc='upper left', bbox_to_anchor=(1.01, 1.0), fontsize='small')  # off X
        axes[-1].set_xlabel('t [s]')
        axes[0].set_title(f'{run_label(run)}: the mode and its manifold')
        written.append(_save(fig, directory / f'fig4_{run.name}.png'))

    if hasattr(model, 'body_position'):
        # one row per run on shared axes: the arcs nest (same circle, other amplitudes), and
        # the body moves far less up than sideways, so an equal aspect would flatten them
        fig, axes = plt.subplots(len(runs), 1, sharex=True, sharey=True, squeeze=False,
                                 figsize=(7, 1.2 + 1.3 * len(runs)))
        for ax, run, state, color in zip(axes[:, 0], runs, series, _colors(len(runs)),
                                         strict=True):
            steady = steady_mask(run.t)
            px, py = model.body_position(*(q[steady] for q in state.q))
            ax.plot(px, py, lw=1.0, color=color)
            ax.set_ylabel('y [m]')
            ax.text(0.01, 0.9, run_label(run), transform=ax.transAxes, va='top',
                    fontsize='small')
        axes[-1, 0].set_xlabel('x [m]')
        axes[0, 0].set_title('body path (steady state), one run per row')
        written.append(_save(fig, directory / 'fig5a_cartesian.png'))

    fig = plt.figure(figsize=(9, 6.5))
    # drawn in call order, the trajectories over the surface (mplot3d would sort them under it)
    ax = fig.add_subplot(projection='3d', computed_zorder=False)
    first = others[0]
    # the surface over the fit domain, cut to 1.3x the runs' steady swing: the orbits fill it
    swing = max(np.nanmax(np.abs(state.q[modal][steady_mask(run.t)]
                                 - embedding.modal_equilibrium))
                for run, state in zip(runs, series, strict=True))
    amplitude = min(embedding.amplitude, 1.3 * swing) if swing > 0 else embedding.amplitude
    radius, angle = np.meshgrid(np.linspace(0.0, 1.0, 41), np.linspace(0.0, 2 * np.pi, 121))
    grid_u = embedding.modal_equilibrium + amplitude * radius * np.cos(angle)
    grid_rate = embedding.frequency * amplitude * radius * np.sin(angle)
    ax.plot_surface(grid_u, grid_rate, embedding.reference(grid_u, grid_rate)[0][first],
                    cmap='Greys', alpha=0.3, linewidth=0, antialiased=True, rcount=41,
                    ccount=121, zorder=1)
    for run, state, color in zip(runs, series, _colors(len(runs)), strict=True):
        steady = steady_mask(run.t)
        rate = (state.q_dot[modal] if run.velocity.size
                else _state_on(run, f'{modal_name}_dot'))
        ax.plot(state.q[modal][steady], rate[steady], state.q[first][steady], lw=1.4,
                color=color, label=run_label(run), zorder=3)
    ax.set_xlabel(f'{modal_name} [{modal_unit}]')
    ax.set_ylabel(rate_label)
    ax.set_zlabel(f'{names[first]} [{units[first]}]')
    ax.set_title('steady trajectories on the Eigenmanifold (grey)')
    ax.legend(loc='upper left', bbox_to_anchor=(1.08, 1.0), fontsize='small')
    written.append(_save(fig, directory / 'fig5b_manifold.png'))

    fig, ax = plt.subplots(figsize=(10, 4))
    drawn = ['model energy E(X, Xdot)']
    for run in runs:
        te, energy, _ = model_energy_series(run, model)
        line, = ax.plot(te, energy, lw=0.8, label=f'{run_label(run)}: E(X, Xdot)')
        t_true, true_energy = true_energy_series(run)
        if np.any(np.isfinite(true_energy)):
            ax.plot(t_true, true_energy, lw=0.6, ls='--', color=line.get_color(),
                    label=f'{run_label(run)}: true')
            drawn[1:] = ['true energy (dashed)']
    params = controller_parameters(runs[0])
    band = [key for key in ('energy_lower', 'energy_upper') if key in params]
    for key in band:
        ax.axhline(float(params[key]), color='k', ls=':', lw=1.0)
    if band:
        drawn.append('the band [E-, E+] (dotted)')
    ax.set_xlabel('t [s]')
    ax.set_ylabel('energy [J]')
    ax.set_title(', '.join(drawn[:-1]) + ' and ' + drawn[-1] if len(drawn) > 1 else drawn[0])
    ax.legend(loc='upper left', bbox_to_anchor=(1.01, 1.0), fontsize='x-small')  # off the data
    written.append(_save(fig, directory / 'energy.png'))
    return written


def _state_on(run: Run, name: str) -> np.ndarray:
    """Controller state ``name`` at the joint state stamps (NaN where there is none)."""
    out = np.full(run.t_ns.shape, np.nan)
    if name in run.state:
        index = np.searchsorted(run.t_ns, run.state_t_ns)
        ok = index < run.t_ns.size
        out[index[ok]] = run.state[name][ok]
    return out


def _colors(n: int) -> list:
    """``n`` distinct colours in run order (viridis, its too-light end left out)."""
    import matplotlib

    return [matplotlib.colormaps['viridis'](x) for x in np.linspace(0.0, 0.85, max(n, 1))][:n]


def _save(fig, path: Path) -> Path:
    import matplotlib.pyplot as plt

    from softleg_control.tools.output import replacing

    fig.tight_layout()
    try:
        with replacing(path) as partial:
            fig.savefig(partial, dpi=110)
    finally:
        plt.close(fig)
    return path
