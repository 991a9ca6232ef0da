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

**Sparse streams** (``every={stream: n}``): a stream that carries one message per n ticks
(the cascade's setpoints when the rate loop runs n times faster) is consumed on ticks 0, n,
2n, ... and its message held on the ticks between, as the in-process loop holds the cascade's
output. A sync with sparse streams never drops a backlog (it works through it in order).
Under the latest policy every non-trigger stream is held anyway, so ``every`` changes nothing.

**Latest policy** (``sync: latest``, for ``dynamics_sim`` in ``realtime`` mode): the node runs
once per message of its ``trigger`` stream with the newest message of every other stream held
(sample and hold, as on a real vehicle), and a trigger message that a newer one overtakes before
it was used is dropped. Nothing waits for a message that a slow chain will never send, so the
node always works on the newest sample; credits do not apply. Not deterministic.
"""

from __future__ import annotations

from collections import deque


class TickSync:
    """Named FIFO queues; :meth:`pop` returns one item of each when all are non-empty.

    ``credit`` streams (e.g. q_X for the anti-windup) are not consumed per tick but must have
    delivered at least as many messages as ticks already processed.
    """

    def __init__(self, streams: list[str], credit: list[str] | None = None,
                 latest_on: str | None = None, every: dict[str, int] | None = None) -> None:
        if latest_on is not None and latest_on not in streams:
            raise ValueError(f"latest_on: {latest_on!r} is not one of the streams {streams}")
        every = {} if latest_on is not None else (every or {})
        self.every = {s: int(n) for s, n in every.items() if int(n) != 1}
        for s, n in self.every.items():
            if s not in streams or n < 1:
                raise ValueError(f"every: {s!r}: {n} (a stream of {streams}, >= 1)")
        self._held: dict = {}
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

    def _due(self, stream: str) -> bool:
        """Whether the next tick consumes a new message of ``stream`` (else it is held)."""
        return self.ticks % self.every.get(stream, 1) == 0

    def ready(self) -> bool:
        return (all(q or not self._due(s) for s, q in self.queues.items())
                and all(c >= self.ticks for c in self.credit.values()))

    def pop(self) -> dict | None:
        """One item per stream (the oldest; the newest when every queue has a backlog). Latest
        policy: the trigger's item is consumed, the others are held for the next tick."""
        if self.latest_on is not None:
            if not self.ready():
                return None
            self.ticks += 1
            return {s: (q.popleft() if s == self.latest_on else q[0])
                    for s, q in self.queues.items()}
        if (self.queues and not self.every
                and all(len(q) >= 2 for q in self.queues.values())):
            n = min(len(q) for q in self.queues.values()) - 1
            for q in self.queues.values():
                for _ in range(n):
                    q.popleft()
            self.dropped += n
            for c in self.credit:
                self.credit[c] = max(self.credit[c], self.ticks)
        if not self.ready():
            return None
        for s, q in self.queues.items():
            if self._due(s):
                self._held[s] = q.popleft()
        self.ticks += 1
        return dict(self._held)

    def waiting_for(self) -> list[str]:
        """Names of the streams that block the next tick."""
        out = [s for s, q in self.queues.items() if not q and self._due(s)]
        out += [s for s, c in self.credit.items() if c < self.ticks]
        return out
