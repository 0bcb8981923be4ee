"""Which publisher each message of a topic comes from, by its sequence number (no ROS).

A DDS writer (a ROS publisher) numbers the messages it sends 1, 2, 3, ... with a counter of
its own, and the receiver sees the number (rclpy's message info
``publication_sequence_number``). rclpy of Jazzy gives a callback no more of the sender: the
publisher's GID in the message info came after Jazzy (ros2/rclpy#1465). So the messages of one
topic are split into *sources* by their numbers: a message continues the live source whose last
number is the largest below its own; if no live source is below it, it revives the silent one
whose last number is the largest below its own (a publisher that paused: its counter went on);
a number no source is below starts a new one (a new publisher, or a restarted one: its counter
starts at 1 again). A source is live while its last message is less than ``timeout`` old.
Two publishers that send at the same rate keep apart (the younger one's counter stays below
the elder's); one much faster than the other can catch up with it, and from then on their
messages may be attributed to each other (the count of sources stays right). Lost messages
(a subscription keeping the last 1) only leave gaps in a source's numbers.

A node acts on the messages of one source: the first to arrive; when it falls silent for
``timeout`` (a publisher restarted: its new counter starts at 1) the next source to send
takes over. Messages of another source while the one followed is live are *foreign*: counted,
and ignored unless the node allows several sources.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ['Source', 'SourceTracker']


@dataclass
class Source:
    """One publisher's stream of messages on a topic.

    Attributes
    ----------
    index : int
        1 for the topic's first source, 2 for the next that appeared, ...
    last_number : int
        Sequence number of its newest message.
    last_ns : int
        Arrival time of its newest message [ns, the caller's clock].
    messages : int
        Messages attributed to it.
    first_ns : int
        Arrival time of its first message [ns].
    """

    index: int
    last_number: int
    last_ns: int
    messages: int
    first_ns: int


class SourceTracker:
    """The sources of one topic's messages (see the module docstring).

    Parameters
    ----------
    timeout_ns : int
        How long [ns] a silent source stays live (> 0).
    """

    def __init__(self, timeout_ns: int) -> None:
        if timeout_ns <= 0:
            raise ValueError(f'timeout_ns must be > 0, got {timeout_ns}')
        self.timeout_ns = int(timeout_ns)
        self.live: list[Source] = []
        """The live sources, oldest first."""
        self.silent: list[Source] = []
        """The sources silent for longer than the timeout."""
        self.count = 0
        """Sources seen so far (live or not)."""
        self.followed: Source | None = None
        """The source whose messages the node acts on (None before the first message)."""
        self.foreign = 0
        """Messages of another source while the followed one was live."""
        self.last_foreign_ns: int | None = None
        """Arrival [ns] of the newest foreign message (None: none yet)."""
        self.concurrent = 0
        """Most sources live at once so far."""

    def source(self, number: int, now_ns: int) -> Source:
        """The source of the message numbered ``number`` arriving at ``now_ns`` [ns].

        Sources silent for longer than the timeout are set aside first; a message no live
        source precedes revives a silent one it follows, or else starts a new one.
        """
        if len(self.live) == 1:   # the common case, in a few hundred nanoseconds
            only = self.live[0]
            if only.last_number < number and now_ns - only.last_ns <= self.timeout_ns:
                only.last_number, only.last_ns = number, now_ns
                only.messages += 1
                return only
        live = [s for s in self.live if now_ns - s.last_ns <= self.timeout_ns]
        if len(live) < len(self.live):
            self.silent.extend(s for s in self.live if s not in live)
            self.live = live
        below = [s for s in self.live if s.last_number < number]
        revived = [s for s in self.silent if s.last_number < number] if not below else []
        if below:
            source = max(below, key=lambda s: s.last_number)
        elif revived:
            source = max(revived, key=lambda s: s.last_number)
            self.silent.remove(source)
            self.live.append(source)
        else:
            self.count += 1
            source = Source(self.count, number, now_ns, 0, now_ns)
            self.live.append(source)
            self.concurrent = max(self.concurrent, len(self.live))
        source.last_number, source.last_ns = number, now_ns
        source.messages += 1
        return source

    def accept(self, number: int, now_ns: int) -> bool:
        """Whether the message numbered ``number`` at ``now_ns`` [ns] is the followed source's.

        The first source followed, the next to send once it is silent for the timeout.
        A foreign message is counted (:attr:`foreign`).
        """
        source = self.source(number, now_ns)
        if self.followed is None or self.followed not in self.live:
            self.followed = source
        if source is self.followed:
            return True
        self.foreign += 1
        self.last_foreign_ns = now_ns
        return False
