"""The headless run's topics, recorded a block of steps at a time.

:class:`BlockRecorder` keeps each step's measurement and controller output, encodes a block of
them at once (:class:`~softleg_control.bags.blocks.FixedLayout`) and writes it
(:meth:`~softleg_control.bags.recording.BagWriter.write_block`): the bag's bytes equal those of
writing each message as it comes (``test/test_experiment.py``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from softleg_control.bags.blocks import FixedLayout
from softleg_control.bags.codec import MessageEncoder
from softleg_control.bags.recording import KNOWN_TOPICS, BagWriter
from softleg_control.bags.visuals import run_visuals
from softleg_control.topics import (
    BODY_ODOMETRY,
    CLOCK,
    COMMANDS,
    CONTROLLER_STATE,
    FOOT_CONTACTS,
    JOINT_STATES,
)
from softleg_sim.experiment.runs import RunSpec

__all__ = ['BlockRecorder']

class BlockRecorder:
    """The headless run's topics: each step's values into lists, encoded and written per block.

    :meth:`add` keeps a step's measurement and controller output; :meth:`write` encodes the
    steps kept (:class:`~softleg_control.bags.blocks.FixedLayout`, the visual topics by
    :meth:`~softleg_control.bags.visuals.BagVisuals.block`) and writes them
    (:meth:`~softleg_control.bags.recording.BagWriter.write_block`) in the order the lockstep
    nodes publish them at each step: ``/clock``, a free body's ``/body/odometry`` and
    ``/feet/contacts`` (``feet``: their value names; None without a free body; the
    measurements' ``odometry``, ``feet`` and ``body``), ``/joint_states``, the visual topics,
    the command, the controller state.
    """

    def __init__(self, bag: BagWriter, spec: RunSpec, names: list[str], controller,
                 feet: Sequence[str] | None) -> None:
        self._bag = bag
        self._controller = controller
        self._names = names
        self._encoder = MessageEncoder(bag.typestore)
        self._fields = controller.state_fields
        self._state_values = controller.state_values
        self._topics = {name: bag.add_topic(name, KNOWN_TOPICS[name]) for name in
                        (CLOCK, JOINT_STATES, COMMANDS, CONTROLLER_STATE)}
        self._visuals = run_visuals(bag, spec.simulator, spec.controller, with_body=True)
        self._body = feet is not None
        self._foot_fields = tuple(feet or ())
        if self._body:
            self._topics.update({name: bag.add_topic(name, KNOWN_TOPICS[name])
                                 for name in (BODY_ODOMETRY, FOOT_CONTACTS)})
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
                                 np.array(self._bodies) if self._body else None))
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
        if self._body:
            self._bodies.append((*m.odometry, *m.feet, *m.body))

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
        bodies = np.concatenate(chunks[4]) if self._body else None
        shape = self._shape
        n, rates = shape[0], shape[0] + shape[1]
        self._clear()

        def block(topic: str, values=None):
            layout = self._layout(topic, shape, commands.shape[1], states.shape[1])
            return self._topics[topic], t, layout.encode(t, values)

        blocks = [block(CLOCK)]
        feet = 13 + len(self._foot_fields)
        if bodies is not None:
            blocks += [block(BODY_ODOMETRY, bodies[:, :13]),
                       block(FOOT_CONTACTS, bodies[:, 13:feet])]
        blocks.append(block(JOINT_STATES, joints))
        if self._visuals is not None:
            blocks += self._visuals.block(t, joints[:, :n], joints[:, n:rates],
                                          None if bodies is None else bodies[:, feet:])
        blocks += [block(COMMANDS, commands), block(CONTROLLER_STATE, states)]
        self._bag.write_block(blocks)
