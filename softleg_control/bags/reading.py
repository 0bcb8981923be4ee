"""Reading softleg bags without ROS: a bag's arrays in, one checked way.

Bags are read with rosbags' ``AnyReader`` and the ROS 2 Jazzy typestore, so this runs where no
ROS is installed. :func:`open_bag` is the one door: it checks the folder, its ``metadata.yaml``
and the wanted topics' types, and turns every failure of the bag into one
:class:`~softleg_control.errors.RecordingError`. Through it :func:`load_run` reads a run's joint
states, commands and controller state (:class:`Run`), :func:`load_body` the quadruped's ground
truth (:class:`BodySeries`) and :func:`load_diagnostics` the nodes' statuses.
"""

from __future__ import annotations

import contextlib
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from softleg_control.bags.codec import JointStateDecoder, decode_float64_array, jazzy_typestore
from softleg_control.bags.recording import KNOWN_TOPICS
from softleg_control.errors import RecordingError
from softleg_control.topics import (
    BODY_ODOMETRY,
    COMMANDS,
    CONTROLLER_STATE,
    DIAGNOSTICS,
    FOOT_CONTACTS,
    JOINT_STATES,
)

__all__ = [
    'CUSTOM_KEYS',
    'METADATA_LIMIT',
    'Run',
    'BodySeries',
    'run_parameters',
    'open_bag',
    'load_run',
    'load_diagnostics',
    'load_body',
    'odometry_pose',
]


CUSTOM_KEYS = {'leg': 'softleg.leg', 'controller': 'softleg.controller',
               'simulator': 'softleg.simulator', 'run': 'softleg.run'}
"""``custom_data`` keys of a bag's ``metadata.yaml``: JSON objects of the run's parameters
(``leg`` the simulator's leg by field, ``controller`` / ``simulator`` by node parameter,
``run`` for the experiment's own: ``alpha``, ``profile``, ``duration``, ``seed``, ``backend``)."""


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
