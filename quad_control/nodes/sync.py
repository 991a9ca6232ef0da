"""FIFO pairing of input streams (pure Python): the lockstep rule of every controller node.

Each node consumes exactly one message per control tick from each of its tick inputs; a
reliable, ordered topic keeps each stream in order, so pairing the n-th message of every
stream is deterministic whatever the relative arrival order across topics.

**Backlog.** In lockstep every queue holds at most one tick's message when it is popped (the
simulator publishes tick k + 1 only after the command of tick k). If *every* queue holds two or
more, the node is behind a free-running producer (``dynamics_sim`` in ``realtime`` mode, or a
late start into transient-local history): then only the newest message of each stream is
used and the older ones are dropped (counted in :attr:`TickSync.dropped`), so the node never
commands the vehicle from stale samples. Credits are forgiven on a drop.

**Latest policy** (``sync: latest``, for ``dynamics_sim`` in ``realtime`` mode): the node runs
once per message of its ``trigger`` stream with the newest message of every other stream held
(sample and hold, as on a real vehicle), and a trigger message that a newer one overtakes before
it was used is dropped. Nothing waits for a message that a slow chain will never send, so the
node always works on the newest sample; credits do not apply. Not deterministic.
"""

from __future__ import annotations

from collections import deque


class StampPair:
    """Latest policy for two streams that must carry the same stamp (``/sim/odom`` and
    ``/sim/imu``): :meth:`push` returns the pair once the newest message of each has the same
    stamp, later than the last pair's; a message whose partner was overtaken is skipped."""

    def __init__(self, streams: tuple[str, str]) -> None:
        self.streams = streams
        self._newest: dict[str, tuple[int, object]] = {}
        self._last: int | None = None

    def push(self, stream: str, stamp: int, item) -> dict | None:
        """``stamp`` is any ordered key (integer ns). Returns ``{stream: item}`` or None."""
        self._newest[stream] = (stamp, item)
        if len(self._newest) < 2:
            return None
        (sa, a), (sb, b) = (self._newest[s] for s in self.streams)
        if sa != sb or (self._last is not None and sa <= self._last):
            return None  # its partner is still on its way (or was overtaken)
        self._last = sa
        self._newest.clear()
        return {self.streams[0]: a, self.streams[1]: b}


class TickSync:
    """Named FIFO queues; :meth:`pop` returns one item of each when all are non-empty.

    ``credit`` streams (e.g. q_X for the anti-windup) are not consumed per tick but must have
    delivered at least as many messages as ticks already processed.
    """

    def __init__(self, streams: list[str], credit: list[str] | None = None,
                 latest_on: str | None = None) -> None:
        if latest_on is not None and latest_on not in streams:
            raise ValueError(f"latest_on: {latest_on!r} is not one of the streams {streams}")
        self.latest_on = latest_on
        self.queues: dict[str, deque] = {
            s: deque(maxlen=1 if latest_on is not None else None) for s in streams}
        self.credit: dict[str, int] = dict.fromkeys(credit or [], 0) if latest_on is None else {}
        self.ticks = 0
        self.dropped = 0

    def push(self, stream: str, item) -> None:
        q = self.queues[stream]
        if stream == self.latest_on and q:
            self.dropped += 1  # overtaken before it was used
        q.append(item)

    def add_credit(self, stream: str) -> None:
        if stream in self.credit:
            self.credit[stream] += 1

    def ready(self) -> bool:
        return all(self.queues.values()) and all(c >= self.ticks for c in self.credit.values())

    def pop(self) -> dict | None:
        """One item per stream (the oldest; the newest when every queue has a backlog). Latest
        policy: the trigger's item is consumed, the others are held for the next tick."""
        if self.latest_on is not None:
            if not self.ready():
                return None
            self.ticks += 1
            return {s: (q.popleft() if s == self.latest_on else q[0])
                    for s, q in self.queues.items()}
        if self.queues and all(len(q) >= 2 for q in self.queues.values()):
            n = min(len(q) for q in self.queues.values()) - 1
            for q in self.queues.values():
                for _ in range(n):
                    q.popleft()
            self.dropped += n
            for c in self.credit:
                self.credit[c] = max(self.credit[c], self.ticks)
        if not self.ready():
            return None
        self.ticks += 1
        return {s: q.popleft() for s, q in self.queues.items()}

    def waiting_for(self) -> list[str]:
        """Names of the streams that block the next tick."""
        out = [s for s, q in self.queues.items() if not q]
        out += [s for s, c in self.credit.items() if c < self.ticks]
        return out
