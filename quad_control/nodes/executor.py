"""A single-threaded executor with a fast path for subscriptions (what every node spins).

rclpy's :class:`~rclpy.executors.SingleThreadedExecutor` rebuilds its wait set in Python on
every wake-up (it filters and enters every subscription, timer, service and QoS-event handler
of the node) and wraps each callback in a task; profiled in the lockstep pipeline, that was
34-56 % of every node's busy time, paid once per delivered message (README, Benchmarks).
And the rcl wait itself costs in proportion to the rmw entities in it: measured here, about
100 us of CPU per wait for a node's usual set (a subscription, the 7 parameter and
type-description services, 6 QoS event handlers) against about 30 us for the subscription
alone.

:class:`LeanExecutor` keeps the same semantics for what our nodes use and does less per wake:

- the node's entities are collected once, and again only when the node's entity lists change;
- the **fast wait** holds the subscriptions, timers, clients and guard conditions only; ready
  subscriptions are taken and their callbacks called directly, in the node's creation order
  (single-threaded: no callback groups, no tasks);
- if a timer, a client, a node's guard condition or ``create_task()`` work is ready, the stock
  executor's wait (timeout 0, every entity) handles it: those entities are level-triggered
  (a timer stays ready until called, a response until taken), so the stock wait finds them
  again;
- **services and QoS events** (parameter requests, incompatible-QoS and matched events) are
  not in the fast wait: every :data:`SLOW_POLL_S` the stock wait handles whatever of them is
  ready, so a parameter request is answered within that time;
- a shut-down context (SIGINT, SIGTERM) raises :class:`~rclpy.executors.ExternalShutdownException`
  as the stock executor does.

Coroutine callbacks are not supported on the fast path (none of our nodes has one).
"""

from __future__ import annotations

import time

from rclpy.exceptions import InvalidHandle
from rclpy.executors import (
    ConditionReachedException,
    ExternalShutdownException,
    ShutdownException,
    SingleThreadedExecutor,
    TimeoutException,
)
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.subscription import Subscription

#: Wall time [s] between two polls of the services and QoS events (the latency it adds to a
#: parameter request).
SLOW_POLL_S = 0.05
#: At most this many ready services / events are handled per poll.
SLOW_POLL_MAX = 8


class LeanExecutor(SingleThreadedExecutor):
    """Drop-in for ``SingleThreadedExecutor`` in :func:`quad_control.nodes.common.run_node`."""

    def __init__(self, *, context=None) -> None:
        super().__init__(context=context)
        self._sig: tuple | None = None
        self._subs: list[Subscription] = []
        self._fast: tuple = ()
        self._ws = None
        self._next_slow = 0.0

    def _entities(self) -> tuple:
        nodes = self.get_nodes()
        return tuple((tuple(n.subscriptions), tuple(n.timers), tuple(n.clients),
                      tuple(n.guards), tuple(n.services), tuple(n.waitables)) for n in nodes)

    def _refresh(self) -> None:
        sig = self._entities()
        if sig == self._sig:
            return
        self._sig = sig
        subs, timers, clients, guards = [], [], [], []
        for s, t, c, g, _services, _waitables in sig:
            subs += s
            timers += t
            clients += c
            guards += g
        guards += [self._guard, self._sigint_gc]
        self._subs = subs
        self._fast = (timers, clients, guards)
        with self._context.handle:
            self._ws = _rclpy.WaitSet(len(subs), len(guards), len(timers), len(clients), 0, 0,
                                      self._context.handle)

    def _stock_once(self) -> bool:
        """One round of the stock executor with timeout 0; True if it handled something."""
        try:
            handler, _entity, _node = self.wait_for_ready_callbacks(0)
        except (ShutdownException, TimeoutException, ConditionReachedException):
            return False
        finally:
            self._cb_iter = None  # a fresh stock wait next time, not its stale generator
        handler()
        if handler.exception() is not None:
            raise handler.exception()
        handler.result()
        return True

    def spin_once(self, timeout_sec: float | None = None) -> None:
        if not self._context.ok():
            raise ExternalShutdownException()
        self._refresh()
        now = time.monotonic()
        if now >= self._next_slow:  # services and QoS events
            self._next_slow = now + SLOW_POLL_S
            handled = 0
            while handled < SLOW_POLL_MAX and self._stock_once():
                handled += 1
            if not self._context.ok():
                raise ExternalShutdownException()
            if handled:  # (it may have taken the message the fast wait would have waited for)
                return
        wait_s = max(0.0, self._next_slow - time.monotonic())
        if timeout_sec is not None and timeout_sec >= 0:
            wait_s = min(wait_s, timeout_sec)
        ws = self._ws
        timers, clients, guards = self._fast
        # Every handle is held (entered) while rcl waits on it and while its message is taken,
        # as the stock executor does: an entity destroyed meanwhile from another thread (the
        # test harness closing) is then destroyed only afterwards, not under the wait.
        entered = []
        other = False
        try:
            ws.clear_entities()
            subs = []
            for s in self._subs:
                h = s.handle
                try:
                    h.__enter__()
                except InvalidHandle:  # destroyed already
                    continue
                entered.append(h)
                subs.append(s)
                ws.add_subscription(h)
            for items, add in ((timers, ws.add_timer), (clients, ws.add_client),
                               (guards, ws.add_guard_condition)):
                for e in items:
                    h = e.handle
                    try:
                        h.__enter__()
                    except InvalidHandle:
                        continue
                    entered.append(h)
                    add(h)
            ch = self._context.handle
            ch.__enter__()
            entered.append(ch)
            ws.wait(int(wait_s * 1e9))
            if not self._context.ok():
                raise ExternalShutdownException()
            ready = ws.get_ready_entities("subscription")
            if timers or clients or len(guards) > 2 or self._tasks:
                ready_gc = ws.get_ready_entities("guard_condition")
                other = bool(ws.get_ready_entities("timer") or ws.get_ready_entities("client")
                             or any(g.handle.pointer in ready_gc for g in guards[:-2])
                             or self._tasks)  # create_task() work: the stock path runs it
            for s in subs if ready else ():
                if s.handle.pointer in ready:
                    info = s.handle.take_message(s.msg_type, s.raw)
                    if info is None:
                        continue
                    if s._callback_type is Subscription.CallbackType.MessageOnly:
                        s.callback(info[0])
                    else:
                        s.callback(*info)
        finally:
            for h in reversed(entered):
                h.__exit__(None, None, None)
        if other:
            self._stock_once()
