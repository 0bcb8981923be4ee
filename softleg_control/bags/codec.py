"""CDR bytes of softleg's messages without a middleware: the encoder and decoders the nodes use.

The nodes publish and take serialized messages (no rclpy message built per state), the
headless experiment writes the same bytes into its bags. Each message shape gets a ``struct``
layout built from the CDR rules and checked once against a reference serializer, a
*typestore*: any object with ``types`` (type name -> message class, built with keywords),
``serialize_cdr(msg, typename)`` and ``deserialize_cdr(data, typename)``. That is rosbags'
(:func:`jazzy_typestore`, ``pip install softleg[analysis]``) for bags, or rclpy's own
serializer behind the same interface (:class:`softleg_control.ros.typestore.RclpyTypestore`)
in the nodes, which then need neither rosbags nor mcap. The layouts write zero padding: the
bytes equal rosbags' ``serialize_cdr``, and what rclpy puts on the wire up to padding bytes
(rclpy leaves them uninitialized), so a layout is checked by decoding its bytes with the
reference, not by comparing bytes.
"""

from __future__ import annotations

import functools
import struct
import weakref
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from softleg_control.extras import require

if TYPE_CHECKING:
    from rosbags.typesys.store import Typestore

__all__ = ['MessageEncoder', 'JointStateDecoder', 'decode_float64_array', 'jazzy_typestore',
           'leading_stamp']

_TIME = 'builtin_interfaces/msg/Time'
_HEADER = 'std_msgs/msg/Header'
_JOINT_STATE = 'sensor_msgs/msg/JointState'
_ARRAY = 'std_msgs/msg/Float64MultiArray'
_STAMP = struct.Struct('<iI')
_STAMP_BE = struct.Struct('>iI')


@functools.cache
def jazzy_typestore() -> Typestore:
    """The rosbags typestore of ROS 2 Jazzy's standard messages, one shared by the process.

    The typestore compiles a type's serializer at its first use (about 30 ms for a run's types)
    and keeps it: shared, a process compiles each type once, not once per bag. Types are not
    registered into it (a caller with types of its own makes its own ``get_typestore``).
    """
    typesys = require('rosbags.typesys', 'a rosbags typestore (bags)')
    return typesys.get_typestore(typesys.Stores.ROS2_JAZZY)


_CDR_LE = b'\x00\x01\x00\x00'  # encapsulation header: plain CDR, little-endian


def _pad(pos: int, size: int) -> int:
    """Padding bytes that align payload offset ``pos`` to ``size``."""
    return -pos % size


def _pad_format(pos: int, size: int) -> str:
    """``struct`` pad bytes that align payload offset ``pos`` to ``size``."""
    pad = _pad(pos, size)
    return f'{pad}x' if pad else ''


_ENCODER_LAYOUTS: weakref.WeakKeyDictionary[
    Typestore, tuple[dict[tuple, tuple[struct.Struct, bytes] | None],
                     dict[int, struct.Struct | None]]] = weakref.WeakKeyDictionary()
"""Per typestore, :class:`MessageEncoder`'s checked layouts of joint states and arrays by shape
(None: the typestore serializes that shape), shared by its encoders."""


class MessageEncoder:
    """CDR bytes of softleg's messages (no ROS), equal to rosbags' ``serialize_cdr``.

    What the nodes publish, and what writers that do not go through DDS write (the headless
    experiment, tests). Each message shape (names, array lengths) gets a ``struct`` layout,
    built once and checked before use: the typestore must decode its bytes of a sample to that
    sample; a shape whose layout fails is serialized by the typestore (:data:`_ENCODER_LAYOUTS`:
    once per typestore). ``typestore``: rosbags' :func:`jazzy_typestore` when omitted (module
    docstring).
    """

    def __init__(self, typestore: Typestore | None = None) -> None:
        self.typestore = typestore if typestore is not None else jazzy_typestore()
        types = self.typestore.types
        self._time = types[_TIME]
        self._header = types[_HEADER]
        self._joint_state = types[_JOINT_STATE]
        self._clock = types['rosgraph_msgs/msg/Clock']
        self._array = types[_ARRAY]
        self._layout = types['std_msgs/msg/MultiArrayLayout'](dim=[], data_offset=0)
        self._joint_layouts, self._array_layouts = _ENCODER_LAYOUTS.setdefault(self.typestore,
                                                                             ({}, {}))
        self._clock_struct = struct.Struct('<iI')

    def _stamp(self, t_ns: int):
        sec, nanosec = divmod(int(t_ns), 1_000_000_000)
        return self._time(sec=sec, nanosec=nanosec)

    def _typestore_joint_state(self, t_ns, names, position, velocity, effort, frame_id):
        msg = self._joint_state(
            header=self._header(stamp=self._stamp(t_ns), frame_id=frame_id), name=list(names),
            position=np.asarray(position, dtype=np.float64),
            velocity=np.asarray(velocity, dtype=np.float64),
            effort=np.asarray(effort, dtype=np.float64))
        return bytes(self.typestore.serialize_cdr(msg, _JOINT_STATE))

    def _joint_layout(self, key: tuple) -> tuple[struct.Struct, bytes] | None:
        frame_id, names, lengths = key
        middle = bytearray()
        pos = 8  # payload offset after the stamp
        encoded = frame_id.encode() + b'\x00'
        middle += struct.pack('<I', len(encoded)) + encoded
        pos += 4 + len(encoded)
        middle += bytes(_pad(pos, 4))
        pos += _pad(pos, 4)
        middle += struct.pack('<I', len(names))
        pos += 4
        for name in names:
            encoded = name.encode() + b'\x00'
            middle += struct.pack('<I', len(encoded)) + encoded
            pos += 4 + len(encoded)
            middle += bytes(_pad(pos, 4))
            pos += _pad(pos, 4)
        fmt = f'<iI{len(middle)}s'
        for count in lengths:
            fmt += _pad_format(pos, 4) + 'I'
            pos += _pad(pos, 4) + 4
            if count:
                fmt += _pad_format(pos, 8) + f'{count}d'
                pos += _pad(pos, 8) + 8 * count
        layout = struct.Struct(fmt)
        sample = [[0.5 + i + 10 * j for i in range(n)] for j, n in enumerate(lengths)]
        fast = _CDR_LE + layout.pack(1, 2, bytes(middle), *_flat_arrays(sample))
        msg = self.typestore.deserialize_cdr(fast, _JOINT_STATE)
        decoded = ((msg.header.stamp.sec, msg.header.stamp.nanosec), msg.header.frame_id,
                   tuple(msg.name), [list(msg.position), list(msg.velocity), list(msg.effort)])
        if decoded != ((1, 2), frame_id, tuple(names), sample):
            return None
        return layout, bytes(middle)

    def joint_state(self, t_ns: int, names: Sequence[str], position: Sequence[float],
                    velocity: Sequence[float] = (), effort: Sequence[float] = (),
                    frame_id: str = '') -> bytes:
        """``sensor_msgs/msg/JointState`` stamped ``t_ns`` [ns] (rad, rad/s, N m)."""
        key = (frame_id, tuple(names), (len(position), len(velocity), len(effort)))
        try:
            entry = self._joint_layouts[key]
        except KeyError:
            entry = self._joint_layouts[key] = self._joint_layout(key)
        if entry is None:
            return self._typestore_joint_state(t_ns, names, position, velocity, effort,
                                               frame_id)
        layout, middle = entry
        sec, nanosec = divmod(int(t_ns), 1_000_000_000)
        return _CDR_LE + layout.pack(sec, nanosec, middle, len(position), *position,
                                     len(velocity), *velocity, len(effort), *effort)

    def odometry(self, t_ns: int, position: Sequence[float], orientation: Sequence[float],
                 linear: Sequence[float], angular: Sequence[float], frame_id: str = 'odom',
                 child_frame_id: str = 'base_link') -> bytes:
        """``nav_msgs/msg/Odometry`` stamped ``t_ns`` [ns] (zero covariances), by the typestore.

        ``position`` [m] and ``orientation`` (quaternion ``x, y, z, w``) in ``frame_id``;
        ``linear`` [m/s] and ``angular`` [rad/s] velocities in ``child_frame_id``.
        """
        types = self.typestore.types
        vector, point = types['geometry_msgs/msg/Vector3'], types['geometry_msgs/msg/Point']
        pose = types['geometry_msgs/msg/Pose'](
            position=point(*map(float, position)),
            orientation=types['geometry_msgs/msg/Quaternion'](*map(float, orientation)))
        twist = types['geometry_msgs/msg/Twist'](linear=vector(*map(float, linear)),
                                                 angular=vector(*map(float, angular)))
        covariance = np.zeros(36)
        msg = types['nav_msgs/msg/Odometry'](
            header=self._header(stamp=self._stamp(t_ns), frame_id=frame_id),
            child_frame_id=child_frame_id,
            pose=types['geometry_msgs/msg/PoseWithCovariance'](pose=pose, covariance=covariance),
            twist=types['geometry_msgs/msg/TwistWithCovariance'](twist=twist,
                                                                  covariance=covariance))
        return bytes(self.typestore.serialize_cdr(msg, 'nav_msgs/msg/Odometry'))

    def clock(self, t_ns: int) -> bytes:
        """``rosgraph_msgs/msg/Clock`` at ``t_ns`` [ns]."""
        sec, nanosec = divmod(int(t_ns), 1_000_000_000)
        return _CDR_LE + self._clock_struct.pack(sec, nanosec)

    def _typestore_array(self, data) -> bytes:
        msg = self._array(layout=self._layout, data=np.asarray(data, dtype=np.float64))
        return bytes(self.typestore.serialize_cdr(msg, _ARRAY))

    def _array_layout(self, count: int) -> struct.Struct | None:
        # dim sequence (empty), data_offset, data count at payload offset 8, doubles at 16
        layout = struct.Struct(f'<III4x{count}d' if count else '<III')
        sample = [0.25 + i for i in range(count)]
        msg = self.typestore.deserialize_cdr(_CDR_LE + layout.pack(0, 0, count, *sample), _ARRAY)
        if (list(msg.layout.dim), msg.layout.data_offset, list(msg.data)) != ([], 0, sample):
            return None
        return layout

    def float64_array(self, data: Sequence[float]) -> bytes:
        """``std_msgs/msg/Float64MultiArray`` with an empty layout (a forward command)."""
        count = len(data)
        try:
            layout = self._array_layouts[count]
        except KeyError:
            layout = self._array_layouts[count] = self._array_layout(count)
        if layout is None:
            return self._typestore_array(data)
        return _CDR_LE + layout.pack(0, 0, count, *data)


class JointStateDecoder:
    """Fast decoder of little-endian CDR ``sensor_msgs/JointState`` (and the controller state).

    The bag analysis reads tens of thousands of these per run; rosbags' generic deserializer
    spends most of its time on the ``name`` strings, which are the same in every message of a
    topic. This decoder reads the stamp and the three float arrays with ``struct`` and decodes
    the name block only when its bytes differ from the previous message's. Anything else
    (big-endian data) goes to the typestore's deserializer. The test suite checks both agree.
    """

    def __init__(self, typestore) -> None:
        self._typestore = typestore
        self._block = b''
        self._names: tuple[str, ...] = ()

    def __call__(self, raw) -> tuple[int, tuple[str, ...], tuple, tuple, tuple]:
        """``(stamp [ns], names, position, velocity, effort)`` of one serialized message."""
        if raw[0] != 0 or raw[1] != 1:
            msg = self._typestore.deserialize_cdr(bytes(raw), _JOINT_STATE)
            stamp = msg.header.stamp
            return (stamp.sec * 1_000_000_000 + stamp.nanosec, tuple(msg.name),
                    tuple(msg.position), tuple(msg.velocity), tuple(msg.effort))
        sec, nanosec, frame = _UNPACK_STAMP_FRAME(raw, 4)
        pos = _align(16 + frame, 4)
        (count,) = _UNPACK_U32(raw, pos)
        start = pos
        pos += 4
        for _ in range(count):
            (length,) = _UNPACK_U32(raw, pos)
            pos = _align(pos + 4 + length, 4)
        block = raw[start:pos]
        if block != self._block:   # names first: a block that fails to decode is not kept
            self._names = _decode_names(raw, start, count)
            self._block = bytes(block)
        arrays = []
        for _ in range(3):
            pos = _align(pos, 4)
            (count,) = _UNPACK_U32(raw, pos)
            pos = _align(pos + 4, 8) if count else pos + 4
            arrays.append(struct.unpack_from(f'<{count}d', raw, pos))
            pos += 8 * count
        return sec * 1_000_000_000 + nanosec, self._names, arrays[0], arrays[1], arrays[2]


_UNPACK_STAMP_FRAME = struct.Struct('<iII').unpack_from
_UNPACK_U32 = struct.Struct('<I').unpack_from


def _align(pos: int, size: int) -> int:
    """``pos`` rounded up to a multiple of ``size`` counted from the CDR payload (offset 4)."""
    return 4 + -(-(pos - 4) // size) * size


def decode_float64_array(raw, typestore) -> tuple[float, ...]:
    """``data`` of a serialized ``std_msgs/Float64MultiArray``.

    Little-endian CDR is read with ``struct``, anything else by the typestore.
    """
    if raw[0] != 0 or raw[1] != 1:
        msg = typestore.deserialize_cdr(bytes(raw), _ARRAY)
        return tuple(msg.data)
    (dims,) = _UNPACK_U32(raw, 4)
    pos = 8
    for _ in range(dims):  # label string, size, stride
        (length,) = _UNPACK_U32(raw, pos)
        pos = _align(pos + 4 + length, 4) + 8
    pos += 4  # data_offset
    (count,) = _UNPACK_U32(raw, pos)
    pos = _align(pos + 4, 8) if count else pos + 4
    return struct.unpack_from(f'<{count}d', raw, pos)


def _decode_names(raw, pos: int, count: int) -> tuple[str, ...]:
    names = []
    pos += 4
    for _ in range(count):
        (length,) = _UNPACK_U32(raw, pos)
        names.append(bytes(raw[pos + 4:pos + 3 + length]).decode())
        pos = _align(pos + 4 + length, 4)
    return tuple(names)


def _flat_arrays(arrays) -> list:
    flat = []
    for values in arrays:
        flat.append(len(values))
        flat.extend(values)
    return flat


def leading_stamp(data: bytes | memoryview) -> int | None:
    """The time stamp [ns] at the start of a serialized stamped message, or None.

    ``data`` is a CDR message (4-byte encapsulation header, then ``int32 sec, uint32 nanosec``)
    of a type for which :func:`softleg_control.bags.recording.starts_with_stamp` holds. None
    for an encapsulation other than plain CDR (little- or big-endian) or a message too short to
    hold a stamp.
    """
    if len(data) < 12 or data[0] != 0:
        return None
    if data[1] == 1:
        sec, nanosec = _STAMP.unpack_from(data, 4)
    elif data[1] == 0:
        sec, nanosec = _STAMP_BE.unpack_from(data, 4)
    else:
        return None
    return sec * 1_000_000_000 + nanosec
