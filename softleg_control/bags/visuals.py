"""What a viewer needs to show the robot: ``/robot_description``, ``/tf`` and an energy overlay.

Foxglove's 3D panel (and RViz) draw a robot from its URDF on ``/robot_description``
(``std_msgs/msg/String``; a bag has no parameters) moved by the transforms on ``/tf``
(``tf2_msgs/msg/TFMessage``); joint states alone do not move it portably. :class:`BagVisuals`
writes both into a bag next to the run's own topics, computed from the joint states, never
guessed:

``/robot_description``
    The leg's URDF (:func:`softleg_control.description.urdf.leg_urdf`; the quadruped's,
    :mod:`softleg_control.description.quadruped`, in a quadruped run's bags, whose ``/tf``
    then runs ``odom -> base_link -> legs -> feet`` from the joint states and the body pose:
    the experiment's ``(x, z, psi)``, the recorder's ``/body/odometry`` of the joint state's
    stamp; a robot description's own text, its ``/tf`` every link in its parent's frame
    (:mod:`softleg_control.description.frames`)), once, at the first joint state's stamp,
    with a transient-local offered QoS (``ros2 bag play`` then latches it, as
    ``robot_state_publisher`` does).
``/tf``
    ``foot -> lower_link -> upper_link -> body``
    (:func:`softleg_control.description.urdf.transforms`) of the recorded joint angles ``x1, x2``,
    stamped as the joint state, at most every :data:`TF_PERIOD_NS` (100 Hz: a viewer draws at
    60 Hz and Foxglove interpolates between transforms; the state rate, 1 kHz, would make
    ``/tf`` the largest topic of the bag for nothing a viewer shows).
``/softleg/energy`` (optional, :class:`EnergyOverlay`)
    A ``sensor_msgs/msg/JointState`` whose ``name`` is :data:`ENERGY_FIELDS` and ``position``
    their values [J]: the simulated robot's true mechanical energy of the joint state
    (:func:`softleg_control.bags.leg_metrics.true_energy`, the analysis's definition) and the
    controller's energy band ``[E-, E+]``, at the ``/tf`` stamps; so a Foxglove plot shows
    both energies against the band (Foxglove's plot has no reference lines).

Messages are CDR bytes from the rosbags typestore (``tf2_msgs`` is not among the PyPI ROS wheels,
but the typestore knows it), the same bytes a ROS publisher would send. A live ROS graph without
``tf2_msgs`` installed cannot carry ``/tf`` (no node can create the publisher); it can carry
``/robot_description`` (``std_msgs`` is installed). So the recorder computes ``/tf`` from
``/joint_states`` into the bag (:mod:`softleg_control.ros.recorder_node`), and the live view
without ROS is the foxglove-sdk stream (:mod:`softleg_control.bags.live`).

No ROS imports.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np
from rosbags.interfaces import QosDurability
from rosbags.typesys.store import Typestore

from softleg_control.bags.blocks import FixedLayout
from softleg_control.bags.codec import MessageEncoder
from softleg_control.bags.recording import BagWriter, leading_stamp, recording_qos
from softleg_control.description.urdf import Transform, leg_urdf, transform_values, transforms
from softleg_control.errors import RecordingError
from softleg_control.models.leg import LegParameters
from softleg_control.topics import ENERGY, ROBOT_DESCRIPTION, TF

__all__ = [
    'ROBOT_DESCRIPTION',
    'TF',
    'ENERGY',
    'VISUAL_TOPICS',
    'ENERGY_FIELDS',
    'TF_PERIOD_NS',
    'PAIRING_LIMIT',
    'EnergyOverlay',
    'VisualEncoder',
    'BagVisuals',
    'run_visuals',
    'leg_visuals',
    'quadruped_visuals',
    'description_visuals',
    'description_qos',
]

VISUAL_TOPICS: Mapping[str, str] = MappingProxyType({
    ROBOT_DESCRIPTION: 'std_msgs/msg/String',
    TF: 'tf2_msgs/msg/TFMessage',
    ENERGY: 'sensor_msgs/msg/JointState',
})
"""Types of the topics :class:`BagVisuals` writes (computed, never subscribed)."""

ENERGY_FIELDS = ('true_energy', 'energy_lower', 'energy_upper')
"""``name`` of the ``/softleg/energy`` messages, their ``position`` in this order [J]."""

TF_PERIOD_NS = 10_000_000
"""Shortest interval between two ``/tf`` (and ``/softleg/energy``) messages [ns] (100 Hz)."""

PAIRING_LIMIT = 2000
"""Most joint states (and body poses) :class:`BagVisuals` keeps waiting for their partner: two
subscription queues' worth at the recorder's default ``qos_depth`` (1000)."""

JOINT_NAMES = ('joint1', 'joint2')
"""Joint state names of the leg's absolute link angles ``x1``, ``x2``."""


def description_qos() -> list:
    """Offered QoS of ``/robot_description``: reliable, transient local, keep last 1."""
    return [recording_qos(1)._replace(durability=QosDurability.TRANSIENT_LOCAL)]


@dataclass(frozen=True)
class EnergyOverlay:
    """The content of ``/softleg/energy`` besides the stamps.

    Attributes
    ----------
    energy : callable
        ``energy(position, velocity) -> E`` of joint states [rad, rad/s] (n, joints) -> (n,)
        [J]: the robot's true mechanical energy.
    band : tuple of float
        The controller's energy band ``(E-, E+)`` [J].
    """

    energy: Callable[[np.ndarray, np.ndarray], np.ndarray]
    band: tuple[float, float]


class VisualEncoder:
    """CDR bytes of ``std_msgs/String`` and ``tf2_msgs/TFMessage`` (rosbags typestore).

    Parameters
    ----------
    leg : LegParameters, optional
        The leg whose transforms :meth:`tf` encodes (:meth:`tf_of` takes any).
    typestore : Typestore, optional
        ROS 2 Jazzy's by default.
    """

    def __init__(self, leg: LegParameters | None = None,
                 typestore: Typestore | None = None) -> None:
        self.leg = leg
        self._messages = MessageEncoder(typestore)
        self.typestore = self._messages.typestore
        types = self.typestore.types
        self._string = types['std_msgs/msg/String']
        self._tf = types['tf2_msgs/msg/TFMessage']
        self._stamped = types['geometry_msgs/msg/TransformStamped']
        self._transform = types['geometry_msgs/msg/Transform']
        self._vector = types['geometry_msgs/msg/Vector3']
        self._quaternion = types['geometry_msgs/msg/Quaternion']
        self._header = types['std_msgs/msg/Header']
        self._time = types['builtin_interfaces/msg/Time']

    def string(self, text: str) -> bytes:
        """``std_msgs/msg/String`` holding ``text``."""
        return bytes(self.typestore.serialize_cdr(self._string(data=text),
                                                  'std_msgs/msg/String'))

    def tf(self, t_ns: int, x1: float, x2: float) -> bytes:
        """``tf2_msgs/msg/TFMessage`` of the leg at link angles ``x1, x2`` [rad], stamp [ns]."""
        return self.tf_of(t_ns, transforms(self.leg, x1, x2))

    def tf_of(self, t_ns: int, chain: Sequence[Transform]) -> bytes:
        """``tf2_msgs/msg/TFMessage`` of the transforms ``chain``, stamped ``t_ns`` [ns]."""
        sec, nanosec = divmod(int(t_ns), 1_000_000_000)
        stamp = self._time(sec=sec, nanosec=nanosec)
        msg = self._tf(transforms=[
            self._stamped(header=self._header(stamp=stamp, frame_id=tr.parent),
                          child_frame_id=tr.child,
                          transform=self._transform(
                              translation=self._vector(*tr.translation),
                              rotation=self._quaternion(*tr.rotation)))
            for tr in chain])
        return bytes(self.typestore.serialize_cdr(msg, 'tf2_msgs/msg/TFMessage'))

    def energy(self, t_ns: int, values: Sequence[float]) -> bytes:
        """``/softleg/energy`` message of :data:`ENERGY_FIELDS` ``values`` [J], stamp [ns]."""
        return self._messages.joint_state(t_ns, ENERGY_FIELDS, values)


class BagVisuals:
    """Writes the visual topics of one robot into a bag (module docstring).

    Parameters
    ----------
    bag : BagWriter
        An open bag; the topics of :data:`VISUAL_TOPICS` are added to it (``/softleg/energy``
        only with ``energy``).
    urdf : str
        The robot description.
    chain : callable
        ``chain(position, body) -> transforms`` of a joint state's positions [rad] and, for a
        robot with a free body, its pose ``(x, z, psi)`` [m, m, rad] (None for the leg).
    energy : EnergyOverlay, optional
        Writes ``/softleg/energy`` when given (of the positions and rates of
        ``joint_names``).
    tf_period_ns : int
        Shortest interval between two ``/tf`` messages [ns], >= 0 (0: every joint state).
    joint_names : sequence of str
        Names of the positions :meth:`joint_state_cdr` takes, in ``chain``'s order.
    body : bool
        Whether ``chain`` needs the body pose: :meth:`joint_state_cdr` then pairs each joint
        state with the pose of its stamp (:meth:`odometry_cdr`).
    chain_values : callable, optional
        ``chain_values(position, body) -> values`` of many joint states at once, positions
        (n, joints) and poses (n, 3) or None: row ``i`` the translations and rotations of
        ``chain(position[i], body[i])`` in its order, (n, 7 * frames)
        (:func:`~softleg_control.description.urdf.transform_values`); ``chain`` row by row
        when not given.
    """

    def __init__(self, bag: BagWriter, urdf: str,
                 chain: Callable[[Sequence[float], Sequence[float] | None], list[Transform]], *,
                 energy: EnergyOverlay | None = None, tf_period_ns: int = TF_PERIOD_NS,
                 joint_names: Sequence[str] = JOINT_NAMES, body: bool = False,
                 chain_values: Callable[[np.ndarray, np.ndarray | None], np.ndarray] | None = None
                 ) -> None:
        if isinstance(tf_period_ns, bool) or not isinstance(tf_period_ns, int) \
                or tf_period_ns < 0:
            raise RecordingError(f'tf_period_ns must be an integer >= 0, got {tf_period_ns!r}')
        self.encoder = VisualEncoder(typestore=bag.typestore)
        self.urdf = urdf
        self._chain = chain
        self._chain_values = chain_values
        self._description = bag.add_topic(ROBOT_DESCRIPTION, VISUAL_TOPICS[ROBOT_DESCRIPTION],
                                          description_qos())
        self._tf = bag.add_topic(TF, VISUAL_TOPICS[TF])
        self._energy_topic = bag.add_topic(ENERGY, VISUAL_TOPICS[ENERGY]) if energy else None
        self._overlay = energy
        self._period = tf_period_ns
        self._next_ns: int | None = None
        self.body = body
        self._waiting: tuple[dict[int, tuple], dict[int, tuple]] = ({}, {})
        """Joint states ``{stamp: (position, rates)}`` and body poses ``{stamp: (x, z, psi)}``
        due for ``/tf`` whose partner of the same stamp has not arrived yet (``body``)."""
        self._joint_names = tuple(joint_names)
        self._columns: tuple[tuple[str, ...], tuple[int, ...]] | None = None
        self._decode = None
        self._tf_layout: FixedLayout | None = None
        self._energy_layout: FixedLayout | None = None

    def joint_state(self, t_ns: int, position: Sequence[float],
                    velocity: Sequence[float] = (), body: Sequence[float] | None = None) -> None:
        """Take one joint state: positions [rad], rates [rad/s], stamp ``t_ns`` [ns], body pose.

        The first one writes ``/robot_description``; ``/tf`` (and ``/softleg/energy``) follow
        at most every ``tf_period_ns``.
        """
        if self._next_ns is None:
            self._description.write_at(self.encoder.string(self.urdf), t_ns)
            self._next_ns = t_ns
        if t_ns < self._next_ns:
            return
        self._next_ns = t_ns + self._period
        [tf] = self._tf_messages(np.array([t_ns]), np.array([position], dtype=float),
                                 None if body is None else np.array([body], dtype=float))
        self._tf.write_at(tf.tobytes(), t_ns)
        if self._energy_topic is not None:
            lower, upper = self._overlay.band
            true = (float(self._overlay.energy(np.array([position], dtype=float),
                                               np.array([velocity], dtype=float))[0])
                    if len(velocity) == len(position) else float('nan'))
            self._energy_topic.write_at(self.encoder.energy(t_ns, (true, lower, upper)), t_ns)

    def block(self, t_ns: np.ndarray, position: np.ndarray, velocity: np.ndarray,
              body: np.ndarray | None = None) -> list[tuple[Any, np.ndarray, np.ndarray]]:
        """:meth:`joint_state` of a block of joint states, as :meth:`BagWriter.write_block` blocks.

        ``t_ns`` [ns] (n,), ``position`` [rad] and ``velocity`` [rad/s] (n, joints), ``body``
        (n, 3) or None: the messages :meth:`joint_state` would write for each row in turn,
        byte for byte, as ``(writer, timestamps, data)`` in its order (description, ``/tf``,
        ``/softleg/energy``); nothing is written here.
        """
        picked = []
        due = self._next_ns
        blocks = []
        if due is None and len(t_ns):
            due = int(t_ns[0])
            text = np.frombuffer(self.encoder.string(self.urdf), dtype=np.uint8)
            blocks.append((self._description, t_ns[:1], text[None, :]))
        for i, t in enumerate(t_ns.tolist()):
            if t >= due:
                picked.append(i)
                due = t + self._period
        self._next_ns = due
        if not picked:
            return blocks
        stamps = t_ns[picked]
        position = position[picked]
        blocks.append((self._tf, stamps, self._tf_messages(
            stamps, position, None if body is None else body[picked])))
        if self._energy_topic is not None:
            if self._energy_layout is None:
                self._energy_layout = FixedLayout(self.encoder.energy, len(ENERGY_FIELDS))
            rows = np.empty((len(picked), len(ENERGY_FIELDS)))
            rows[:, 1:] = self._overlay.band
            if velocity.shape[1] == position.shape[1]:
                rows[:, 0] = self._overlay.energy(position, velocity[picked])
            else:
                rows[:, 0] = math.nan
            blocks.append((self._energy_topic, stamps, self._energy_layout.encode(stamps, rows)))
        return blocks

    def _tf_messages(self, stamps: np.ndarray, position: np.ndarray,
                     body: np.ndarray | None) -> np.ndarray:
        """The ``/tf`` messages stamped ``stamps`` [ns] (n,): (n, size) CDR bytes.

        Of joint ``position`` [rad] (n, joints) and ``body`` poses (n, 3) or None. Every
        chain has the frames of the first one seen (the robot's); the layout is
        :meth:`VisualEncoder.tf_of`'s, built once (the typestore's serializer per message is
        far slower, ``BENCHMARKS.md``).
        """
        bodies = [None] * len(position) if body is None else body.tolist()
        if self._tf_layout is None:
            shape = self._chain(position[0].tolist(), bodies[0])

            def tf(t: int, values) -> bytes:
                return self.encoder.tf_of(t, [
                    Transform(s.parent, s.child, tuple(values[7 * j:7 * j + 3]),
                              tuple(values[7 * j + 3:7 * j + 7]))
                    for j, s in enumerate(shape)])

            self._tf_layout = FixedLayout(tf, 7 * len(shape))
        if self._chain_values is not None:
            values = self._chain_values(position, body)
        else:
            values = np.array([[x for tr in self._chain(p, b)
                                for x in (*tr.translation, *tr.rotation)]
                               for p, b in zip(position.tolist(), bodies, strict=True)])
        return self._tf_layout.encode(stamps, values)

    def joint_state_cdr(self, data: bytes | memoryview) -> None:
        """Take one serialized ``sensor_msgs/JointState`` (the recorder's ``/joint_states``).

        A message stamped before the next ``/tf`` is not decoded. With ``body`` the joint state
        waits for the body pose of its stamp (:meth:`odometry_cdr`), or the pose for it.

        Raises
        ------
        RecordingError
            If the message lacks a joint of ``joint_names``.
        """
        if self._not_due(leading_stamp(data)):
            return
        if self._decode is None:
            from softleg_control.bags.codec import JointStateDecoder

            self._decode = JointStateDecoder(self.encoder.typestore)
        stamp, names, position, velocity, _ = self._decode(data)
        if self._columns is None or self._columns[0] is not names:
            missing = [n for n in self._joint_names if n not in names]
            if missing:
                raise RecordingError(f'joint state without {missing}: names {list(names)}')
            self._columns = (names, tuple(names.index(n) for n in self._joint_names))
        columns = self._columns[1]
        rates = [velocity[i] for i in columns] if len(velocity) == len(names) else ()
        joint = ([position[i] for i in columns], rates)
        if self.body:
            self._pair(stamp, joint=joint)
        else:
            self.joint_state(stamp, *joint)

    def odometry_cdr(self, data: bytes | memoryview) -> None:
        """Take one serialized ``nav_msgs/Odometry`` (``/body/odometry``): a body pose (``body``).

        The pose (:func:`~softleg_control.bags.reading.odometry_pose`) goes with the joint
        state of its stamp (:meth:`joint_state_cdr`); one stamped before the next ``/tf`` is not
        decoded.
        """
        if self._not_due(leading_stamp(data)):
            return
        from softleg_control.bags.reading import odometry_pose

        msg = self.encoder.typestore.deserialize_cdr(bytes(data), 'nav_msgs/msg/Odometry')
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        self._pair(stamp, body=odometry_pose(msg.pose.pose))

    def _not_due(self, stamp: int | None) -> bool:
        """Whether a message of ``stamp`` [ns] (None: unknown) comes before the next ``/tf``."""
        return stamp is not None and self._next_ns is not None and stamp < self._next_ns

    def _pair(self, stamp: int, joint: tuple | None = None,
              body: tuple[float, float, float] | None = None) -> None:
        """Take the joint state ``(position, rates)`` or the body pose of ``stamp`` [ns].

        The first of the two waits (at most :data:`PAIRING_LIMIT` of each, the oldest dropped
        beyond); the second writes them (:meth:`joint_state`). Each topic arrives in order, so
        then whatever waits stamped before the next ``/tf`` will never be written: dropped.
        """
        joints, bodies = self._waiting
        if joint is None:
            joint = joints.pop(stamp, None)
        else:
            body = bodies.pop(stamp, None)
        if joint is None or body is None:
            waiting, value = (bodies, body) if joint is None else (joints, joint)
            waiting[stamp] = value
            if len(waiting) > PAIRING_LIMIT:
                del waiting[next(iter(waiting))]
            return
        self.joint_state(stamp, *joint, body)
        for waiting in self._waiting:
            for t in [t for t in waiting if t < self._next_ns]:
                del waiting[t]


def run_visuals(bag: BagWriter, simulator: Mapping[str, Any],
                controller: Mapping[str, Any] | None = None, *,
                with_body: bool = False, **kwargs) -> BagVisuals | None:
    """:class:`BagVisuals` of a run from its node parameters (as in the bag's ``custom_data``).

    The robot's own ``visuals`` (:func:`softleg_control.models.companion` of
    :func:`~softleg_control.models.robot_class`: :func:`leg_visuals`,
    :func:`quadruped_visuals`, :func:`description_visuals`, a plug-in's), or None for a robot
    without. ``with_body``: the caller passes the body pose (``body`` of
    :meth:`BagVisuals.joint_state`, or :meth:`BagVisuals.odometry_cdr` next to
    :meth:`BagVisuals.joint_state_cdr`), which a robot with a free body needs for its ``/tf``.
    ``kwargs`` go to :class:`BagVisuals`.
    """
    from softleg_control.models import companion, robot_class

    visuals = companion(robot_class(simulator), 'visuals')
    if visuals is None:
        return None
    return visuals(bag, simulator, controller, with_body=with_body, **kwargs)


def leg_visuals(bag: BagWriter, simulator: Mapping[str, Any],
                controller: Mapping[str, Any] | None, *, with_body: bool,
                **kwargs) -> BagVisuals:
    """The leg's visuals (:func:`run_visuals`).

    Its URDF of ``simulator``'s ``leg.*`` and :func:`transforms`; with ``controller`` also
    ``/softleg/energy`` (the simulated robot's true energy, the controller's band).
    """
    from softleg_control.bags.leg_metrics import true_energy
    from softleg_control.config import leg_parameters
    from softleg_control.control.controller import ControllerGains

    leg = leg_parameters(dict(simulator))
    overlay = None
    if controller is not None:
        gains = ControllerGains.from_parameters(dict(controller))
        true = true_energy(simulator)
        overlay = EnergyOverlay(lambda x, v: true(x[:, 0], x[:, 1], v[:, 0], v[:, 1]),
                                (gains.energy_lower, gains.energy_upper))
    return BagVisuals(bag, leg_urdf(leg), lambda x, _: transforms(leg, x[0], x[1]),
                      energy=overlay,
                      chain_values=lambda x, _: transform_values(leg, x[:, 0], x[:, 1]), **kwargs)


def quadruped_visuals(bag: BagWriter, simulator: Mapping[str, Any],
                      controller: Mapping[str, Any] | None, *, with_body: bool,
                      **kwargs) -> BagVisuals | None:
    """The quadruped's visuals (:func:`run_visuals`), or None without ``with_body``.

    Its URDF of ``quadruped.*`` and
    :func:`~softleg_control.description.quadruped.quadruped_transforms`, which need the body
    pose next to the joint states.
    """
    if not with_body:
        return None
    from softleg_control.description.quadruped import JOINT_NAMES as QUADRUPED_JOINTS
    from softleg_control.description.quadruped import quadruped_transforms, quadruped_urdf
    from softleg_control.models.quadruped import quadruped_parameters

    body = quadruped_parameters(dict(simulator))
    return BagVisuals(bag, quadruped_urdf(body), lambda y, q: quadruped_transforms(body, q, y),
                      joint_names=QUADRUPED_JOINTS, body=True, **kwargs)


def description_visuals(bag: BagWriter, simulator: Mapping[str, Any],
                        controller: Mapping[str, Any] | None, *, with_body: bool,
                        **kwargs) -> BagVisuals:
    """A robot description's visuals (:func:`run_visuals`).

    The description itself (``robot_description``, text or path, and ``springs_file``) and
    :func:`~softleg_control.description.frames.description_transforms` of the spring angles;
    with ``controller`` also ``/softleg/energy`` (the model's energy at zero motor
    displacement: the simulated robot's).
    """
    from softleg_control.control.controller import ControllerGains
    from softleg_control.description.frames import description_transforms
    from softleg_control.models import model_from_parameters

    model = model_from_parameters(simulator)
    overlay = None
    if controller is not None:
        gains = ControllerGains.from_parameters(dict(controller))

        def energy(y: np.ndarray, y_dot: np.ndarray) -> np.ndarray:
            q, q_dot = model.from_joints(y.T, y_dot.T)
            return np.asarray(model.energy(q, q_dot), dtype=float)

        rest = model.equilibrium_energy() if gains.energy_reference == 'equilibrium' else 0.0
        overlay = EnergyOverlay(energy, (rest + gains.energy_lower, rest + gains.energy_upper))
    return BagVisuals(bag, model.params.description,
                      lambda y, _: description_transforms(model, y), energy=overlay,
                      joint_names=model.joints, **kwargs)
