"""Many messages of one fixed shape encoded at once: numpy arrays in, CDR bytes out (no ROS).

A run's topics keep one shape from message to message (the same names, array lengths and
strings), so their CDR bytes differ only in the stamp and in the doubles. A
:class:`FixedLayout` takes that shape from the per-message encoder itself
(:class:`~softleg_control.bags.codec.MessageEncoder`,
:class:`~softleg_control.bags.visuals.VisualEncoder`): it encodes one probe message whose stamp
and doubles are distinct marker values, finds where each marker landed, and checks the result
on a second message against the encoder. :meth:`FixedLayout.encode` then fills a block of
messages into copies of the template with numpy, the bytes of the per-message encoder
(``test/test_recording.py``); :meth:`~softleg_control.bags.recording.BagWriter.write_block`
writes them. The headless experiment records this way, a block of steps at a time
(``BENCHMARKS.md``, "Headless speed").
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from softleg_control.errors import RecordingError

__all__ = ['FixedLayout']

_PROBE_NS = 1_234_567_891 * 1_000_000_000 + 987_654_321
"""Stamp [ns] of the probe message: its ``sec`` and ``nanosec`` bytes occur nowhere else."""

_CHECK_NS = 17 * 1_000_000_000 + 4_321
"""Stamp [ns] of the message that checks the layout."""


def _probe_values(count: int) -> list[float]:
    """``count`` distinct doubles whose 8 bytes do not occur by chance in a message."""
    return [1.0 + (i + 1) * 2.0**-20 + 2.0**-45 for i in range(count)]


def _places(data: bytes, marker: bytes) -> list[int]:
    """Offsets of every occurrence of ``marker`` in ``data``."""
    places = []
    at = data.find(marker)
    while at >= 0:
        places.append(at)
        at = data.find(marker, at + 1)
    return places


def _only(data: bytes, marker: bytes, what: str) -> int:
    places = _places(data, marker)
    if len(places) != 1:
        raise RecordingError(f'fixed layout: the {what} is not at one place of the message')
    return places[0]


class FixedLayout:
    """The CDR bytes of every message of one shape: a template, the stamp's and doubles' offsets.

    Parameters
    ----------
    encode : callable
        ``encode(t_ns, values) -> bytes``: the per-message encoder of the shape, ``values`` a
        sequence of ``count`` floats.
    count : int
        Doubles per message (>= 0).
    stamped : bool
        Whether the message carries the stamp (``encode`` uses ``t_ns``); else only
        ``values`` vary.

    Raises
    ------
    RecordingError
        If a double's marker is not at exactly one place, the stamp's nowhere, or the layout
        does not reproduce ``encode`` on a check message.
    """

    def __init__(self, encode: Callable[[int, Sequence[float]], bytes], count: int,
                 stamped: bool = True) -> None:
        self.count = count
        self.stamped = stamped
        probe = _probe_values(count)
        data = bytes(encode(_PROBE_NS, probe))
        self.size = len(data)
        self._template = np.frombuffer(data, dtype=np.uint8)
        self._stamps: list[int] = []
        """Offsets of the stamp's 8 bytes (``sec``, ``nanosec``) in the message."""
        if stamped:   # a header per transform: a TFMessage holds the stamp more than once
            sec, nanosec = divmod(_PROBE_NS, 1_000_000_000)
            places = _places(data, np.array([sec, nanosec], '<u4').tobytes())
            if not places:
                raise RecordingError('fixed layout: the stamp is not in the message')
            self._stamps = places
        offsets = [_only(data, np.array(v, '<f8').tobytes(), f'double {i}')
                   for i, v in enumerate(probe)]
        self._runs: list[tuple[int, int, int]] = []
        """Doubles stored one after the other (an array field): ``(byte offset, first double,
        doubles)``, each filled by one slice."""
        for i, offset in enumerate(offsets):
            if self._runs and offset == self._runs[-1][0] + 8 * self._runs[-1][2]:
                at, first, length = self._runs[-1]
                self._runs[-1] = (at, first, length + 1)
            else:
                self._runs.append((offset, i, 1))
        check = np.array([(-1.0) ** i * math.pi * (i + 1) ** 0.5 for i in range(count)])
        if self.encode(np.array([_CHECK_NS]), check[None, :])[0].tobytes() \
                != bytes(encode(_CHECK_NS, check.tolist())):
            raise RecordingError('fixed layout: the template does not reproduce the encoder')

    def encode(self, t_ns: np.ndarray, values: np.ndarray | None = None) -> np.ndarray:
        """The messages of stamps ``t_ns`` [ns] (n,) and ``values`` (n, count): (n, size) bytes.

        Row ``i`` holds the bytes ``encode(t_ns[i], values[i])`` of the per-message encoder.
        """
        n = len(t_ns)
        out = np.empty((n, self.size), dtype=np.uint8)
        out[:] = self._template
        if self._stamps:
            sec, nanosec = np.divmod(np.asarray(t_ns, dtype=np.int64), 1_000_000_000)
            stamp = np.empty((n, 2), dtype='<u4')
            stamp[:, 0] = sec
            stamp[:, 1] = nanosec
            stamp = stamp.view(np.uint8)
            for at in self._stamps:
                out[:, at:at + 8] = stamp
        if self.count:
            doubles = np.ascontiguousarray(values, dtype='<f8').reshape(n, self.count)
            columns = doubles.view(np.uint8)
            for at, first, count in self._runs:
                out[:, at:at + 8 * count] = columns[:, 8 * first:8 * (first + count)]
        return out
