"""Messages that reached the graph but not a subscription, from publication sequence numbers.

rmw gives every taken message its writer's publication sequence number (``MessageInfo``;
Fast DDS numbers each writer's messages 1, 2, ...), and a take with the writer's GID
(:func:`~quad_control.nodes.executor.attribute_writers`) also says which writer it was. A
number skipped between two messages of one writer is a message lost on the way: overwritten
in a keep-last writer's history before the reader acknowledged it, or dropped by best effort.

This is exact where the DDS ``message_lost`` event is not: measured with 10 000 setpoints from
a keep-last 1000 writer on a loaded two-core machine, the event counted 759 of the 4 407 lost
(the rest reached the reader as GAPs, which Fast DDS does not count as lost). Pure.
"""

from __future__ import annotations

from typing import Any


class SequenceCheck:
    """Lost messages of one topic, per writer.

    :meth:`add` takes each message's sequence number and, when known, its writer's GID.
    ``lost``: numbers skipped between two messages of the same writer. ``missed_before_first``:
    per writer, its first taken number minus one (published before the subscription existed,
    or dropped: not told apart). ``unchecked``: why the topic is no longer checked ('' while it
    is): no sequence numbers, several publishers without GIDs to tell them apart, or numbers
    going back.
    """

    def __init__(self) -> None:
        self.last: dict[bytes | None, int] = {}
        self.lost = 0
        self.missed_before_first = 0
        self.unchecked = ""
        self._several = False  # the graph showed more than one publisher

    def add(self, seq: Any, writer: bytes | None = None) -> int:
        """Account for one taken message of sequence number ``seq`` from ``writer`` (its GID;
        None: unknown, all messages are taken as one writer's); the number of messages lost
        just before it."""
        if self.unchecked:
            return 0
        if isinstance(seq, bool) or not isinstance(seq, int) or seq <= 0:
            self.unchecked = "the middleware gives no publication sequence numbers"
            return 0
        if writer is None and self._several:
            self.publishers(2)
            return 0
        last = self.last.get(writer)
        self.last[writer] = seq
        if last is None:
            self.missed_before_first += seq - 1
            return 0
        if seq <= last:
            self.unchecked = (f"publication sequence number {seq} after {last}: "
                              + ("several publishers, or one restarted" if writer is None
                                 else "the same writer numbered back"))
            return 0
        self.lost += seq - last - 1
        return seq - last - 1

    def publishers(self, n: int) -> None:
        """The graph shows ``n`` publishers of the topic: without writer GIDs more than one
        ends the check (their numbers cannot be told apart)."""
        self._several = self._several or n > 1
        if n > 1 and not self.unchecked and (None in self.last or not self.last):
            self.unchecked = (f"{n} publishers (messages taken without the writer's GID "
                              "cannot tell their sequence numbers apart)")
