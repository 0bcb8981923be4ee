"""Writing softleg runs to rosbag2 bags (MCAP storage) with rosbags, without ROS.

A bag is a directory holding ``metadata.yaml`` and one storage file (``<name>.mcap``), the
layout ``ros2 bag record`` writes: ``ros2 bag info`` / ``ros2 bag play`` and Foxglove open it.
Every connection carries the full message definition (``ros2msg``, from the rosbags Jazzy
typestore), its RIHS01 type hash and the offered QoS profile; ``metadata.yaml`` carries the
message counts.

Messages are written as the serialized CDR bytes they arrived in (no decode, no re-encode).
On MCAP storage :class:`BagWriter` collects them and writes them into rosbags' pending chunk in
batches of :data:`WRITE_BATCH` (:meth:`BagWriter.write_raw`), or a block of many topics at once
(:meth:`BagWriter.write_block`), and closes the chunks itself: the same records, chunks and
index as rosbags' per-message ``write``, byte for byte (``test/test_recording.py``), at about
a sixth of its cost per message (``BENCHMARKS.md``). The connections and ``metadata.yaml`` are
rosbags' too, written by :class:`BagWriter` (the YAML text by
:func:`softleg_control.bags.metadata.dump_yaml`, message definitions once per type): about
1 ms of fixed cost per bag instead of rosbags' 30-60 ms.

Time stamps
-----------
The log time of a message in the bag is

- the time stamp at the start of the message when its type starts with one
  (``std_msgs/Header`` first, as in ``sensor_msgs/JointState``, or a ``builtin_interfaces/Time``
  first, as in ``rosgraph_msgs/Clock``): the simulated time of the sample in simulation;
- otherwise the receive time the caller passes (the recorder node passes the simulated time of
  the newest ``/clock`` published before the message).

So bag time is simulated time throughout a simulated run: the analysis and Foxglove's timeline
agree with the simulator's clock.

Chunks
------
A chunk is closed after the message that takes it past 1 MiB, as rosbags' MCAP writer does;
:meth:`BagWriter.flush` closes the pending chunk early and flushes the file, so that a killed
run leaves an MCAP file whose every message up to the last flush can be read back with a
streaming reader (``mcap.reader.NonSeekingReader``) and :func:`recover` can turn it into a
complete bag. The recorder node flushes on a wall-clock timer (``flush_period``).

Safety
------
A bag directory is created by :meth:`BagWriter.open` with one ``os.mkdir`` (rosbags'): the
run that made it owns it, and a name taken by anyone else is refused. On MCAP storage the
bag's ``custom_data`` (the run's parameters) is written at open, as an MCAP Metadata record
named :data:`START_METADATA` right after the header, so a killed run's file still carries them
and :func:`recover` puts them back. A write that fails (full disk, vanished folder) raises one
:class:`~softleg_control.errors.RecordingError` naming the path and the free space; the file is
closed with every chunk that reached the disk readable by :func:`recover`, and a bag that
holds nothing is removed. :func:`remove_bag` removes a bag only if it holds nothing but the
files a bag writer writes.
"""

from __future__ import annotations

import contextlib
import functools
import os
import struct
import weakref
from collections import defaultdict
from collections.abc import Mapping, Sequence
from io import BytesIO
from pathlib import Path
from types import MappingProxyType

import numpy as np
from rosbags.interfaces import (
    Connection,
    ConnectionExtRosbag2,
    MessageDefinition,
    MessageDefinitionFormat,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.errors import WriterError
from rosbags.rosbag2.metadata import dump_qos_v9
from rosbags.rosbag2.storage_mcap import PendingChunk
from rosbags.typesys.store import Typestore

from softleg_control.bags.codec import _HEADER, _TIME, jazzy_typestore, leading_stamp
from softleg_control.bags.metadata import dump_yaml
from softleg_control.errors import RecordingError
from softleg_control.tools.output import write_failure as _write_failure
from softleg_control.topics import (
    BODY_ODOMETRY,
    CLOCK,
    COMMANDS,
    CONTROLLER_STATE,
    DIAGNOSTICS,
    FOOT_CONTACTS,
    JOINT_STATES,
)

__all__ = [
    'BAG_VERSION',
    'KNOWN_TOPICS',
    'DEFAULT_TOPICS',
    'QUADRUPED_TOPICS',
    'STORAGES',
    'BagWriter',
    'TopicWriter',
    'recording_qos',
    'starts_with_stamp',
    'leading_stamp',
    'recover',
    'bag_files',
    'remove_bag',
    'START_METADATA',
]

BAG_VERSION = 9
"""rosbag2 metadata version written (the one ROS 2 Jazzy writes)."""

KNOWN_TOPICS: Mapping[str, str] = MappingProxyType({
    CLOCK: 'rosgraph_msgs/msg/Clock',
    JOINT_STATES: 'sensor_msgs/msg/JointState',
    COMMANDS: 'std_msgs/msg/Float64MultiArray',
    CONTROLLER_STATE: 'sensor_msgs/msg/JointState',
    DIAGNOSTICS: 'diagnostic_msgs/msg/DiagnosticArray',
    BODY_ODOMETRY: 'nav_msgs/msg/Odometry',
    FOOT_CONTACTS: 'sensor_msgs/msg/JointState',
})
"""Types of softleg's default topics: these are subscribed at once, before any publisher."""

QUADRUPED_TOPICS: tuple[str, ...] = (BODY_ODOMETRY, FOOT_CONTACTS)
"""The quadruped simulator's own topics (recorded when named: ``config/quadruped.yaml``)."""

DEFAULT_TOPICS: tuple[str, ...] = tuple(t for t in KNOWN_TOPICS if t not in QUADRUPED_TOPICS)
"""Topics recorded by default: every softleg topic but the quadruped's."""

STORAGES: Mapping[str, StoragePlugin] = MappingProxyType({
    'mcap': StoragePlugin.MCAP,
    'sqlite3': StoragePlugin.SQLITE3,
})
"""Storage plugins by their rosbag2 name."""

START_METADATA = 'softleg_custom_data'
"""Name of the MCAP Metadata record holding a bag's ``custom_data`` from its start."""

WRITE_BATCH = 4096
"""Messages :class:`BagWriter` collects before it writes them into the MCAP chunk."""

_CHUNK_SIZE = 2**20
"""Size [bytes] past which rosbags' MCAP writer closes a chunk (after the message crossing it)."""

_MESSAGE_RECORD = struct.Struct('<BQHIQQ')
"""MCAP Message record up to its data: opcode 0x05, record length, channel id, sequence (0),
log time and publish time [ns] (both the bag time), as rosbags writes it."""

_RECORD_HEADER = np.dtype([('op', 'u1'), ('length', '<u8'), ('channel', '<u2'),
                           ('sequence', '<u4'), ('log', '<u8'), ('publish', '<u8')])
""":data:`_MESSAGE_RECORD` as a numpy record (31 bytes, packed): :meth:`BagWriter.write_block`."""

_RECORD_START = struct.Struct('<BQ')
"""MCAP record opcode and length [bytes]."""

_CHUNK_HEAD = struct.Struct('<QQQIIQ')
"""Chunk record up to its data: message start and end time [ns], uncompressed size, CRC (0),
compression (the empty string's length) and compressed size [bytes]."""

_MESSAGE_INDEX = struct.Struct('<HI')
"""Message Index record up to its entries: channel id, entries' length [bytes]."""

_INDEX_OFFSET = struct.Struct('<HQ')
"""A channel's Message Index offset in a Chunk Index record: channel id, file offset."""

_CHUNK_INDEX = struct.Struct('<QQQQI')
"""Chunk Index record up to its offsets: message start and end time [ns], chunk start offset
and length, offsets' length [bytes]."""

_CHUNK_INDEX_END = struct.Struct('<QIQQ')
"""Chunk Index record after its offsets: message index length, compression (the empty
string's length), compressed and uncompressed size [bytes]."""

_UNSPECIFIED = QosTime(0, 0)  # the RMW's "default" duration: no deadline, lifespan, lease


_DEFINITIONS: weakref.WeakKeyDictionary[Typestore, dict[str, tuple[MessageDefinition, str]]] = \
    weakref.WeakKeyDictionary()
"""Per typestore, each type's full message definition and RIHS01 hash (as rosbags makes them)."""


@functools.lru_cache(maxsize=64)
def _qos_text(profiles: tuple[Qos, ...]) -> str:
    """The offered QoS profiles as a connection stores them (rosbags' YAML text)."""
    return dump_yaml(dump_qos_v9(list(profiles))).strip()


def _definition(typestore: Typestore, msgtype: str) -> tuple[MessageDefinition, str]:
    """The message definition and RIHS01 hash of ``msgtype`` rosbags stores in a connection."""
    known = _DEFINITIONS.setdefault(typestore, {})
    entry = known.get(msgtype)
    if entry is None:
        text, _ = typestore.generate_msgdef(msgtype, ros_version=2)
        idl = text.startswith('=' * 80 + '\nIDL: ')
        entry = known[msgtype] = (
            MessageDefinition(MessageDefinitionFormat.IDL if idl else MessageDefinitionFormat.MSG,
                              text), typestore.hash_rihs01(msgtype))
    return entry


def recording_qos(depth: int = 1000) -> Qos:
    """The QoS the recorder subscribes with and stores as every topic's offered profile.

    Reliable, volatile, keep last ``depth``: a reliable publisher resends what was lost, and
    ``depth`` queued messages absorb bursts while a bag chunk is written. ``ros2 bag play``
    offers it again on playback, which every subscriber (reliable or best-effort, volatile)
    accepts. A best-effort publisher needs a best-effort subscription (a reliable one does not
    match it): the recorder node takes such a topic so
    (:mod:`softleg_control.ros.recorder_node`), the profile stored stays this one.

    Parameters
    ----------
    depth : int
        History depth [messages], >= 1.
    """
    if isinstance(depth, bool) or not isinstance(depth, int) or depth < 1:
        raise RecordingError(f'QoS depth must be an integer >= 1, got {depth!r}')
    return Qos(
        history=QosHistory.KEEP_LAST,
        depth=depth,
        reliability=QosReliability.RELIABLE,
        durability=QosDurability.VOLATILE,
        deadline=_UNSPECIFIED,
        lifespan=_UNSPECIFIED,
        liveliness=QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=_UNSPECIFIED,
        avoid_ros_namespace_conventions=False,
    )


def starts_with_stamp(typestore: Typestore, msgtype: str) -> bool:
    """Whether the CDR encoding of ``msgtype`` starts with a ``builtin_interfaces/Time``.

    True for a Time itself, for types whose first field is a ``std_msgs/Header`` (whose first
    field is its stamp) and, recursively, for types whose first field starts with a stamp.
    """
    while msgtype != _TIME:
        if msgtype == _HEADER:
            return True
        try:
            _, fields = typestore.fielddefs[msgtype]
        except KeyError:
            raise RecordingError(f'message type {msgtype!r} is not in the typestore') from None
        if not fields:
            return False
        _, (nodetype, desc) = fields[0]
        if nodetype.name != 'NAME':
            return False
        msgtype = desc
    return True


class TopicWriter:
    """Writes the serialized messages of one topic into its bag (see :meth:`BagWriter.add_topic`).

    Attributes
    ----------
    topic : str
    msgtype : str
    stamped : bool
        Whether the bag time is taken from the message's leading time stamp.
    count : int
        Messages written so far.
    """

    __slots__ = ('_bag', '_connection', 'topic', 'msgtype', 'stamped', 'count')

    def __init__(self, bag: BagWriter, connection: Connection, stamped: bool) -> None:
        self._bag = bag
        self._connection = connection
        self.topic = connection.topic
        self.msgtype = connection.msgtype
        self.stamped = stamped
        self.count = 0

    def write(self, data: bytes | memoryview, receive_ns: int) -> int:
        """Write one serialized message; returns the bag time [ns] it was written with.

        Parameters
        ----------
        data : bytes
            The CDR bytes of the message.
        receive_ns : int
            Receive time [ns], used when the message has no leading stamp.
        """
        stamp = leading_stamp(data) if self.stamped else None
        if stamp is None:
            stamp = receive_ns
        self.write_at(data, stamp)
        return stamp

    def write_at(self, data: bytes | memoryview, timestamp: int) -> None:
        """Write one serialized message at bag time ``timestamp`` [ns]."""
        self._bag.write_raw(self._connection, timestamp, data)
        self.count += 1


class BagWriter:
    """A rosbag2 bag being written: open, add topics, write raw messages, close.

    Usable as a context manager (closes the bag on exit, also after an exception).

    Parameters
    ----------
    path : str or Path
        Bag directory to create; it must not exist (a bag is never overwritten).
    storage : str
        ``'mcap'`` (default) or ``'sqlite3'``.
    typestore : Typestore, optional
        Source of message definitions and hashes; ROS 2 Jazzy's by default.
    custom_data : mapping of str to str, optional
        Stored as ``custom_data`` in ``metadata.yaml`` (run parameters, for the analysis).
    tap : object, optional
        Also gets every topic and message: ``tap.add_topic(topic, msgtype, typestore)`` as a
        topic is added, ``tap.write(topic, timestamp_ns, data)`` as a message is written (the
        live view, :class:`softleg_control.bags.live.LiveView`).

    Raises
    ------
    RecordingError
        If ``path`` exists, ``storage`` is unknown or a ``custom_data`` value is not a string.
    """

    def __init__(self, path: str | Path, *, storage: str = 'mcap',
                 typestore: Typestore | None = None,
                 custom_data: Mapping[str, str] | None = None, tap=None) -> None:
        self.path = Path(path)
        self._tap = tap
        if storage not in STORAGES:
            raise RecordingError(f'unknown storage {storage!r}; known: {sorted(STORAGES)}')
        if self.path.exists():
            raise RecordingError(f'bag {str(self.path)!r} exists already; not overwriting it '
                                 f'(choose another output or remove it)')
        self.storage = storage
        self.typestore = typestore if typestore is not None else jazzy_typestore()
        self._writer = Writer(self.path, version=BAG_VERSION, storage_plugin=STORAGES[storage])
        for key, value in (custom_data or {}).items():
            if not isinstance(value, str):
                raise RecordingError(f'custom_data[{key!r}] must be a string, got {value!r}')
            self._writer.set_custom_data(key, value)
        self._topics: dict[str, TopicWriter] = {}
        self._open = False
        self._start_size = 0
        """Bytes of the storage file before the first message (header, start metadata)."""
        self._pending: list[tuple[int, int, bytes | memoryview]] | None = \
            [] if storage == 'mcap' else None
        """Messages ``(channel id, bag time, data)`` not yet in the MCAP chunk (None: SQLite)."""

    def open(self) -> BagWriter:
        """Create the bag directory (``os.mkdir``: ours) and its storage file; returns self.

        On MCAP storage the ``custom_data`` goes into the file at once (:data:`START_METADATA`).

        Raises
        ------
        RecordingError
            If the directory exists (made by anyone, even between the check and the open) or
            the bag cannot be created.
        """
        try:
            self._writer.open()
        except WriterError as err:
            raise RecordingError(f'bag {str(self.path)!r} exists already; not overwriting it '
                                 '(choose another output or remove it)') from err
        except OSError as err:
            raise RecordingError(_write_failure(self.path, err)) from err
        self._open = True
        if self.storage == 'mcap':
            bio = self._writer.storage.bio
            with self._writing():
                if self._writer.custom_data:
                    write_start_metadata(bio, self._writer.custom_data)
                bio.flush()   # a kill from now on leaves the header and the parameters
                self._start_size = bio.tell()
        return self

    @contextlib.contextmanager
    def _writing(self):
        """Turn an ``OSError`` of the storage into one :class:`RecordingError` (see Safety).

        The bag is then closed: the storage file as it reached the disk, no ``metadata.yaml``
        (:func:`recover` rebuilds the bag), the directory removed if no message reached it.
        """
        try:
            yield
        except OSError as err:
            self._abandon()
            raise RecordingError(_write_failure(self.path, err)) from err

    def _abandon(self) -> None:
        """Close the storage file after a failed write (see :meth:`_writing`)."""
        self._open = False
        self._pending = [] if self._pending is not None else None
        storage = self._writer.storage
        handle = getattr(storage, 'bio', None) or getattr(storage, 'conn', None)
        with contextlib.suppress(Exception):
            handle.close()
        with contextlib.suppress(OSError):
            self._writer.metapath.with_suffix('.yaml.tmp').unlink(missing_ok=True)
        storage_file = getattr(storage, 'path', None)
        with contextlib.suppress(OSError):
            if storage_file is not None and storage_file.stat().st_size <= self._start_size:
                self.remove()   # no message reached the disk: nothing to recover

    def remove(self) -> None:
        """Remove this bag (closed first): the directory :meth:`open` made, and what is in it.

        Only :func:`remove_bag`'s files; a bag holding others is left as it is.
        """
        if self._open:
            self._open = False
            with contextlib.suppress(Exception):
                self._writer.storage.bio.close()
        with contextlib.suppress(RecordingError, OSError):
            remove_bag(self.path)

    def __enter__(self) -> BagWriter:
        return self if self._open else self.open()

    def __exit__(self, *exc_info) -> None:
        self.close()

    @property
    def is_open(self) -> bool:
        """Whether the bag is open for writing."""
        return self._open

    @property
    def topics(self) -> Mapping[str, TopicWriter]:
        """The topic writers added so far, by topic name."""
        return MappingProxyType(self._topics)

    @property
    def counts(self) -> dict[str, int]:
        """Messages written per topic."""
        return {topic: writer.count for topic, writer in self._topics.items()}

    def add_topic(self, topic: str, msgtype: str,
                  qos: Sequence[Qos] | None = None) -> TopicWriter:
        """Add a connection for ``topic`` of type ``msgtype``; returns its writer.

        Parameters
        ----------
        topic : str
            Topic name, absolute (``/joint_states``).
        msgtype : str
            ROS 2 type name (``'sensor_msgs/msg/JointState'``); it must be in the typestore.
        qos : sequence of Qos, optional
            Offered QoS profiles stored with the topic; :func:`recording_qos` by default.

        Raises
        ------
        RecordingError
            If the bag is not open, the topic was added already or the type is unknown.
        """
        if not self._open:
            raise RecordingError(f'bag {str(self.path)!r} is not open')
        if topic in self._topics:
            raise RecordingError(f'topic {topic!r} added twice to bag {str(self.path)!r}')
        stamped = starts_with_stamp(self.typestore, msgtype)
        profiles = list(qos) if qos is not None else [recording_qos()]
        self._drain()  # the schema and channel records go into the chunk too
        connection = self._add_connection(topic, msgtype, profiles)
        writer = TopicWriter(self, connection, stamped)
        self._topics[topic] = writer
        if self._tap is not None:
            self._tap.add_topic(topic, msgtype, self.typestore)
        return writer

    def _add_connection(self, topic: str, msgtype: str, profiles: list[Qos]) -> Connection:
        """The connection, schema and channel records of rosbags' ``Writer.add_connection``.

        The message definition comes from :func:`_definition` (once per type and typestore),
        the QoS text from :func:`~softleg_control.bags.metadata.dump_yaml`.
        """
        writer = self._writer
        msgdef, digest = _definition(self.typestore, msgtype)
        connection = Connection(
            id=len(writer.connections) + 1, topic=topic, msgtype=msgtype, msgdef=msgdef,
            digest=digest, msgcount=0,
            ext=ConnectionExtRosbag2(serialization_format='cdr', offered_qos_profiles=profiles),
            owner=writer)
        if msgtype not in writer.added_types:
            writer.storage.add_msgtype(connection)
            writer.added_types.add(msgtype)
        writer.storage.add_connection(connection, _qos_text(tuple(profiles)))
        writer.connections.append(connection)
        writer.counts[connection.id] = 0
        return connection

    def write_raw(self, connection: Connection, timestamp: int,
                  data: bytes | memoryview) -> None:
        """Write serialized ``data`` at bag time ``timestamp`` [ns] (see :class:`TopicWriter`).

        On MCAP storage the message goes into the file with the next :data:`WRITE_BATCH`
        (or :meth:`flush`, :meth:`close`).
        """
        if not self._open:
            raise RecordingError(f'bag {str(self.path)!r} is not open')
        pending = self._pending
        if pending is None:
            with self._writing():
                self._writer.write(connection, timestamp, data)
        else:
            pending.append((connection.id, timestamp, data))
            if len(pending) >= WRITE_BATCH:
                with self._writing():
                    self._drain()
        if self._tap is not None:
            self._tap.write(connection.topic, timestamp, data)

    def _drain(self) -> None:
        """Put the pending messages into rosbags' MCAP chunk, as its ``write`` would one by one.

        The same Message records (:data:`_MESSAGE_RECORD`, then the data), message index
        entries, chunk, file and bag time bounds, counts, and a chunk closed after the message
        that takes it past :data:`_CHUNK_SIZE`; only joined into one ``write`` per chunk.
        """
        pending = self._pending
        if not pending:
            return
        self._pending = []
        writer = self._writer
        storage = writer.storage
        counts, stats = writer.counts, storage.channel_stats
        pack = _MESSAGE_RECORD.pack
        start = 0
        while start < len(pending):
            pos = storage.chunk.bio.tell()
            parts = []
            positions = []
            end = start
            for cid, timestamp, data in pending[start:]:
                positions.append(pos)
                size = len(data)
                parts.append(pack(5, 22 + size, cid, 0, timestamp, timestamp))
                parts.append(data)
                pos += 31 + size
                end += 1
                if pos > _CHUNK_SIZE:
                    break
            batch = pending[start:end]
            self._write_chunk(b''.join(parts), np.array([cid for cid, _, _ in batch]),
                              np.array([timestamp for _, timestamp, _ in batch], np.int64),
                              np.array(positions, np.int64))
            start = end
            if pos > _CHUNK_SIZE:
                self._close_chunk()
        for cid, _, _ in pending:
            stats[cid] += 1
            counts[cid] += 1

    def write_block(self, blocks: Sequence[tuple[TopicWriter, np.ndarray, np.ndarray]]) -> None:
        """Write the messages of several topics at once, in bag time order.

        ``blocks`` holds ``(writer, timestamps, data)``: a topic's bag times [ns] (n,) in
        order and its messages as rows of one size, (n, size) bytes
        (:meth:`softleg_control.bags.blocks.FixedLayout.encode`). The messages go into the bag
        ordered by bag time, equal times in the order of ``blocks``: the same file, byte for
        byte, as :meth:`TopicWriter.write_at` of each message in that order.
        """
        if not self._open:
            raise RecordingError(f'bag {str(self.path)!r} is not open')
        with self._writing():
            self._write_block(blocks)

    def _write_block(self, blocks) -> None:
        """:meth:`write_block` of an open bag."""
        blocks = [(w, np.asarray(t, dtype=np.int64), d) for w, t, d in blocks if len(t)]
        if not blocks:
            return
        times = np.concatenate([t for _, t, _ in blocks])
        rank = np.concatenate([np.full(len(t), i) for i, (_, t, _) in enumerate(blocks)])
        order = np.lexsort((rank, times))
        if self._pending is None or self._tap is not None:   # SQLite, the live view
            rows = np.concatenate([np.arange(len(t)) for _, t, _ in blocks])
            for i in order.tolist():
                writer, t, data = blocks[rank[i]]
                writer.write_at(data[rows[i]].tobytes(), int(t[rows[i]]))
            return
        self._drain()
        records = b''.join(self._records(writer, t, data) for writer, t, data in blocks)
        widths = np.array([31 + d.shape[1] for _, _, d in blocks])
        firsts = np.cumsum([0] + [len(t) * (31 + d.shape[1]) for _, t, d in blocks])
        ranks = rank[order]
        sizes = widths[ranks]
        # each message's record in ``records``: its block's first byte + its row's offset
        sources = firsts[ranks] + (order - np.cumsum([0] + [len(t) for _, t, _ in blocks])[
            ranks]) * sizes
        channels = np.array([w._connection.id for w, _, _ in blocks])[ranks]
        start = 0
        while start < len(order):
            storage = self._writer.storage
            ends = storage.chunk.bio.tell() + np.cumsum(sizes[start:])
            over = np.flatnonzero(ends > _CHUNK_SIZE)
            stop = start + (int(over[0]) + 1 if over.size else len(ends))
            part = slice(start, stop)
            self._write_chunk(
                b''.join([records[a:b] for a, b in zip(
                    sources[part].tolist(), (sources[part] + sizes[part]).tolist(),
                    strict=True)]),
                channels[part], times[order[part]], ends[:stop - start] - sizes[part])
            start = stop
            if over.size:
                self._close_chunk()
        counts, stats = self._writer.counts, self._writer.storage.channel_stats
        for writer, t, _ in blocks:
            cid = writer._connection.id
            counts[cid] += len(t)
            stats[cid] += len(t)
            writer.count += len(t)

    @staticmethod
    def _records(writer: TopicWriter, t: np.ndarray, data: np.ndarray) -> bytes:
        """The Message records (:data:`_MESSAGE_RECORD`, then the data) of one topic's block."""
        record = np.empty(len(t), dtype=_RECORD_HEADER)
        record['op'] = 5
        record['length'] = 22 + data.shape[1]
        record['channel'] = writer._connection.id
        record['sequence'] = 0
        record['log'] = t
        record['publish'] = t
        return np.concatenate([record.view(np.uint8).reshape(len(t), 31), data],
                              axis=1).tobytes()

    def _write_chunk(self, records: bytes, channels: np.ndarray, times: np.ndarray,
                     positions: np.ndarray) -> None:
        """Message ``records`` into the pending chunk: their index entries and time bounds.

        ``channels``, bag ``times`` [ns] and chunk ``positions`` of the records, in order; the
        index entries as :meth:`_drain` keeps them.
        """
        writer = self._writer
        chunk = writer.storage.chunk
        chunk.bio.write(records)
        pairs = np.column_stack((times, positions))
        for cid in dict.fromkeys(channels.tolist()):   # channels in order of appearance
            chunk.msgs[cid].append(pairs[channels == cid])
        low, high = int(times.min()), int(times.max())
        chunk.message_start_time = min(low, chunk.message_start_time)
        chunk.message_end_time = max(high, chunk.message_end_time)
        storage = writer.storage
        storage.message_start_time = min(low, storage.message_start_time)
        storage.message_end_time = max(high, storage.message_end_time)
        writer.min_timestamp = min(low, writer.min_timestamp)
        writer.max_timestamp = max(high, writer.max_timestamp)

    def _close_chunk(self) -> None:
        """Write the pending MCAP chunk and its message index: rosbags' ``close_chunk``.

        The same Chunk record (uncompressed), Message Index records (per channel in order of
        its first message in the chunk: ``(log time, offset)`` pairs) and Chunk Index entry;
        the index entries are the numpy pairs :meth:`_drain` and :meth:`_write_chunk` keep.
        """
        storage = self._writer.storage
        chunk = storage.chunk
        data = chunk.bio.getbuffer()
        head = _CHUNK_HEAD.pack(chunk.message_start_time, chunk.message_end_time, len(data), 0,
                                0, len(data))
        bio = storage.bio
        chunk_start = bio.tell()
        bio.write(_RECORD_START.pack(0x06, len(head) + len(data)))
        bio.write(head)
        bio.write(data)
        chunk_end = bio.tell()
        offsets = []
        for cid, pairs in chunk.msgs.items():
            entries = np.concatenate(pairs).astype('<u8').tobytes()
            offsets.append(_INDEX_OFFSET.pack(cid, bio.tell()))
            bio.write(_RECORD_START.pack(0x07, 6 + len(entries)) + _MESSAGE_INDEX.pack(
                cid, len(entries)) + entries)
        entry = BytesIO()
        entry.write(_CHUNK_INDEX.pack(chunk.message_start_time, chunk.message_end_time,
                                      chunk_start, chunk_end - chunk_start, 10 * len(offsets)))
        entry.write(b''.join(offsets))
        entry.write(_CHUNK_INDEX_END.pack(bio.tell() - chunk_end, 0, len(data), len(data)))
        del data
        storage.chunks.append(entry)
        storage.chunk = PendingChunk(2**63 - 1, 0, BytesIO(), defaultdict(list))

    def flush(self) -> None:
        """End the pending chunk (MCAP) or transaction (SQLite) and flush it to the file.

        After a flush every message written so far survives a kill of the process.
        """
        if not self._open:
            return
        with self._writing():
            self._drain()
            storage = self._writer.storage
            if self.storage == 'mcap':
                if storage.chunk.msgs:
                    self._close_chunk()
                elif storage.chunk.bio.tell():   # topics added, no message since: see below
                    self._write_topics()
                storage.bio.flush()
            else:
                storage.conn.commit()

    def _write_topics(self) -> None:
        """The Schema and Channel records of a chunk without messages, into the file itself.

        rosbags puts them into the pending chunk, which :meth:`flush` writes only once a
        message is in it; MCAP allows them outside chunks too (the summary repeats them), so a
        flushed file names its topics before their first message and :func:`recover` keeps
        them. Bytes before any message count as the file's start (:meth:`_abandon`).
        """
        storage = self._writer.storage
        storage.bio.write(storage.chunk.bio.getvalue())
        storage.chunk = PendingChunk(2**63 - 1, 0, BytesIO(), defaultdict(list))
        if not any(self._writer.counts.values()):
            self._start_size = storage.bio.tell()

    def close(self) -> None:
        """Write the summary and ``metadata.yaml``; a closed bag stays closed."""
        if self._open:
            with self._writing():
                self._drain()
                self._close_writer()
            self._open = False

    def _close_writer(self) -> None:
        """The summary and metadata of rosbags' ``Writer.close`` of an uncompressed bag.

        The metadata (``metadata.yaml``, and in the storage file without its outer key) as
        rosbags builds it, its text by :func:`~softleg_control.bags.metadata.dump_yaml`.
        """
        writer = self._writer
        storage = writer.storage
        duration = max(0, writer.max_timestamp - writer.min_timestamp)
        start, count, name = writer.min_timestamp, sum(writer.counts.values()), storage.path.name
        information = {
            'version': writer.version,
            'storage_identifier': writer.storage_plugin.name.lower(),
            'relative_file_paths': [name],
            'duration': {'nanoseconds': duration},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': count,
            'topics_with_message_count': [
                {'topic_metadata': {
                    'name': c.topic, 'type': c.msgtype,
                    'serialization_format': c.ext.serialization_format,
                    'offered_qos_profiles': dump_qos_v9(c.ext.offered_qos_profiles),
                    'type_description_hash': c.digest},
                 'message_count': writer.counts[c.id]}
                for c in writer.connections],
            'compression_format': '',
            'compression_mode': '',
            'files': [{'path': name, 'starting_time': {'nanoseconds_since_epoch': start},
                       'duration': {'nanoseconds': duration}, 'message_count': count}],
            'custom_data': writer.custom_data or None,
            'ros_distro': 'rosbags',
        }
        text = dump_yaml({'rosbag2_bagfile_information': information})
        if self.storage == 'mcap' and storage.chunk.bio.tell():
            self._close_chunk()
        storage.close(writer.version, dump_yaml(information).strip())
        writer.storage = None
        partial = writer.metapath.with_suffix('.yaml.tmp')
        with partial.open('w', encoding='utf8') as stream:
            stream.write(text)
            stream.flush()
            os.fsync(stream.fileno())
        partial.replace(writer.metapath)


def write_start_metadata(stream, custom_data: Mapping[str, str]) -> None:
    """An MCAP Metadata record :data:`START_METADATA` of ``custom_data`` into ``stream``.

    Opcode 0x0C, then the name and the ``string -> string`` map (byte length, then each key and
    value as length-prefixed UTF-8), as the MCAP specification lays them out.
    """
    def text(value: str) -> bytes:
        data = value.encode()
        return struct.pack('<I', len(data)) + data

    pairs = b''.join(text(key) + text(value) for key, value in custom_data.items())
    body = text(START_METADATA) + struct.pack('<I', len(pairs)) + pairs
    stream.write(_RECORD_START.pack(0x0C, len(body)) + body)


BAG_FILES = ('metadata.yaml', 'metadata.yaml.tmp')
"""The files of a bag directory besides its storage file ``<name>.mcap`` / ``<name>.db3``."""


def bag_files(path: str | Path) -> list[Path] | None:
    """The files of the bag directory ``path``, or None if it is not one a bag writer made.

    A bag directory holds a storage file named after it (``<name>.mcap``, ``<name>.db3``) and
    :data:`BAG_FILES`, nothing else.
    """
    path = Path(path)
    if path.is_symlink() or not path.is_dir():
        return None
    own = {*BAG_FILES, f'{path.name}.mcap', f'{path.name}.db3', f'{path.name}.db3-journal'}
    entries = list(path.iterdir())
    if not entries or any(p.name not in own or p.is_symlink() or not p.is_file()
                          for p in entries):
        return None
    if not any(p.name.startswith(path.name) for p in entries):
        return None
    return entries


def remove_bag(path: str | Path) -> None:
    """Remove the bag directory ``path``: its own files (:func:`bag_files`), then the folder.

    Raises
    ------
    RecordingError
        If ``path`` holds anything else (left as it is, nothing removed).
    """
    path = Path(path)
    files = bag_files(path)
    if files is None:
        kept = sorted(p.name for p in path.iterdir()) if path.is_dir() else []
        raise RecordingError(f'{str(path)!r} is not a bag a softleg run wrote (holds {kept}); '
                             'left alone')
    for file in files:
        file.unlink(missing_ok=True)
    try:
        path.rmdir()
    except OSError as err:   # a file appeared meanwhile: someone else's, kept
        raise RecordingError(f'{str(path)!r}: {err.strerror}; left alone') from err


MCAP_MAGIC = b'\x89MCAP0\r\n'
"""The first 8 bytes of every MCAP file."""


def recover(source: str | Path, output: str | Path) -> dict[str, int]:
    """Turn the MCAP file of a killed recording into a complete bag at ``output``.

    A killed recorder leaves ``<bag>/<bag>.mcap`` without summary and ``metadata.yaml``. This
    reads it with the ``mcap`` streaming reader up to the last complete chunk and writes every
    topic (its schema and channel QoS; one without messages too) and every message (its log
    time) into a new bag, with the run's
    ``custom_data`` written at the start of the file (:data:`START_METADATA`).

    Parameters
    ----------
    source : str or Path
        The ``.mcap`` file, or the bag directory holding it.
    output : str or Path
        Bag directory to create.

    Returns
    -------
    dict
        Messages recovered per topic.

    Raises
    ------
    RecordingError
        If ``source`` holds no MCAP file (bytes that do not start with the MCAP magic
        included) or ``output`` exists.
    """
    from mcap.exceptions import McapError
    from mcap.records import Channel, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader
    from rosbags.rosbag2.metadata import parse_qos

    source = Path(source)
    if source.is_dir():
        source = next(iter(sorted(source.glob('*.mcap'))), source)
    if not source.is_file():
        raise RecordingError(f'no .mcap file at {str(source)!r}')
    try:
        with source.open('rb') as stream:
            head = stream.read(len(MCAP_MAGIC))
    except OSError as err:
        raise RecordingError(f'cannot read {str(source)!r}: {err.strerror}') from err
    if head != MCAP_MAGIC:
        raise RecordingError(f'{str(source)!r} is not an MCAP file (it starts with {head!r})')
    bag: BagWriter | None = None
    schemas: dict[int, Schema] = {}
    writers: dict[int, TopicWriter] = {}
    custom: dict[str, str] = {}
    try:
        with source.open('rb') as stream:
            try:   # the file ends inside a record: everything before it is recovered
                for record in StreamReader(stream, skip_magic=False).records:
                    if isinstance(record, Metadata):
                        if record.name == START_METADATA and bag is None:
                            custom = dict(record.metadata)
                        continue
                    if not isinstance(record, (Schema, Channel, Message)):
                        continue   # header, chunk indexes, summary
                    if bag is None:   # the start metadata comes first: the bag opens after it
                        bag = BagWriter(output, custom_data=custom).open()
                    if isinstance(record, Schema):
                        schemas[record.id] = record
                    elif isinstance(record, Channel):   # its topic, messages or not
                        schema = schemas.get(record.schema_id)
                        if schema is not None and record.id not in writers:
                            qos = parse_qos(record.metadata.get('offered_qos_profiles', ''))
                            writers[record.id] = bag.add_topic(record.topic, schema.name, qos)
                    elif isinstance(record, Message):
                        writer = writers.get(record.channel_id)
                        if writer is None:
                            continue   # a message without its channel: not ours to keep
                        writer.write_at(record.data, record.log_time)
            except (McapError, EOFError, struct.error, ValueError, UnicodeDecodeError):
                pass
        if bag is None:
            bag = BagWriter(output, custom_data=custom).open()
    finally:
        if bag is not None:
            bag.close()
    return bag.counts
