"""A single-threaded executor with a fast path for subscriptions (what every node spins).

rclpy's :class:`~rclpy.executors.SingleThreadedExecutor` rebuilds its wait set in Python on
every wake-up (it filters and enters every subscription, timer, service and QoS-event handler
of the node) and wraps each callback in a task; profiled in the lockstep pipeline, that was
34-56 % of every node's busy time, paid once per delivered message (README, Benchmarks).

:class:`LeanExecutor` keeps the same semantics for what our nodes use and does less per wake:

- the node's entities are collected once, and again only when the node's entity lists change;
- one rcl wait on all of them; ready **subscriptions** are taken and their callbacks called
  directly, in the node's creation order (single-threaded: no callback groups, no tasks);
- if anything else is ready (a timer, a parameter service, a QoS event, a guard condition of
  the node), the stock executor's ``spin_once(0)`` handles it: those entities are
  level-triggered (a timer stays ready until called, a request until taken), so the stock
  wait finds them again;
- a shut-down context (SIGINT, SIGTERM) raises :class:`~rclpy.executors.ExternalShutdownException`
  as the stock executor does.

Coroutine callbacks are not supported on the fast path (none of our nodes has one).

**Polled subscriptions** (:class:`PolledGroup`, :func:`drain`): a subscription in a
``PolledGroup`` is in no executor's wait set (the stock executor's ``can_execute`` is False
for it too): a message arriving on it wakes nobody; the node takes what has queued up from a
timer (:func:`drain`, every message in order). The recorder uses it: its ~10 deliveries per
control tick then cost no executor wake-up each, only one drain per period.
"""

from __future__ import annotations

from rclpy.callback_groups import CallbackGroup
from rclpy.exceptions import InvalidHandle
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.subscription import Subscription


class PolledGroup(CallbackGroup):
    """Callback group of subscriptions no executor waits on (see :func:`drain`)."""

    def can_execute(self, entity) -> bool:
        return False

    def beginning_execution(self, entity) -> bool:
        return False


def drain(subscriptions, limit: int = 100_000) -> int:
    """Take every queued message of each subscription (in order, per subscription) and call
    its callback; at most ``limit`` per subscription per call. Returns the messages taken."""
    n = 0
    for s in subscriptions:
        try:
            with s.handle:
                for _ in range(limit):
                    info = s.handle.take_message(s.msg_type, s.raw)
                    if info is None:
                        break
                    n += 1
                    if s._callback_type is Subscription.CallbackType.MessageOnly:
                        s.callback(info[0])
                    else:
                        s.callback(*info)
        except InvalidHandle:  # destroyed meanwhile
            continue
    return n


class LeanExecutor(SingleThreadedExecutor):
    """Drop-in for ``SingleThreadedExecutor`` in :func:`quad_control.nodes.common.run_node`."""

    def __init__(self, *, context=None) -> None:
        super().__init__(context=context)
        self._sig: tuple | None = None
        self._subs: list[Subscription] = []
        self._others: tuple = ()
        self._waitables: list = []
        self._ws = None

    def _entities(self) -> tuple:
        nodes = self.get_nodes()
        return tuple((tuple(n.subscriptions), tuple(n.timers), tuple(n.services),
                      tuple(n.clients), tuple(n.guards), tuple(n.waitables)) for n in nodes)

    def _refresh(self) -> None:
        sig = self._entities()
        if sig == self._sig:
            return
        self._sig = sig
        subs, timers, services, clients, guards, waitables = ([], [], [], [], [], [])
        for s, t, sv, c, g, w in sig:
            subs += s
            timers += t
            services += sv
            clients += c
            guards += g
            waitables += w
        guards += [self._guard, self._sigint_gc]
        self._subs = [s for s in subs if not isinstance(s.callback_group, PolledGroup)]
        self._others = (timers, services, clients, guards)
        self._waitables = waitables
        n_events = 0
        n = [len(subs), len(guards), len(timers), len(clients), len(services)]
        for w in waitables:
            e = w.get_num_entities()
            n[0] += e.num_subscriptions
            n[1] += e.num_guard_conditions
            n[2] += e.num_timers
            n[3] += e.num_clients
            n[4] += e.num_services
            n_events += e.num_events
        with self._context.handle:
            self._ws = _rclpy.WaitSet(*n, n_events, self._context.handle)

    def spin_once(self, timeout_sec: float | None = None) -> None:
        if not self._context.ok():
            raise ExternalShutdownException()
        self._refresh()
        ws = self._ws
        timers, services, clients, guards = self._others
        # Every handle is held (entered) while rcl waits on it, as the stock executor does: an
        # entity destroyed meanwhile from another thread (the test harness closing) is then
        # destroyed only after the wait, not under it. (Plain loops, no ExitStack or closures:
        # this runs once per delivered message.)
        held: list = []
        try:
            ws.clear_entities()
            subs = []
            for s in self._subs:
                h = s.handle
                try:
                    h.__enter__()
                except InvalidHandle:  # destroyed already
                    continue
                held.append(h)
                subs.append(s)
                ws.add_subscription(h)
            for items, add in ((timers, ws.add_timer), (services, ws.add_service),
                               (clients, ws.add_client), (guards, ws.add_guard_condition)):
                for e in items:
                    h = e.handle
                    try:
                        h.__enter__()
                    except InvalidHandle:
                        continue
                    held.append(h)
                    add(h)
            waitables = []
            for w in self._waitables:
                try:
                    w.__enter__()
                except InvalidHandle:
                    continue
                held.append(w)
                waitables.append(w)
                w.add_to_wait_set(ws)
            ctx = self._context.handle
            ctx.__enter__()
            held.append(ctx)
            timeout_ns = (-1 if timeout_sec is None or timeout_sec < 0
                          else int(timeout_sec * 1e9))
            ws.wait(timeout_ns)
            if not self._context.ok():
                raise ExternalShutdownException()
            ready = ws.get_ready_entities("subscription")
            other = (ws.get_ready_entities("timer") or ws.get_ready_entities("service")
                     or ws.get_ready_entities("client") or bool(self._tasks))
            if not other:  # create_task() work above: the stock executor runs it
                ready_gc = ws.get_ready_entities("guard_condition")
                other = ((ready_gc and any(g.handle.pointer in ready_gc for g in guards[:-2]))
                         or any(w.is_ready(ws) for w in waitables))
            if ready:
                message_only = Subscription.CallbackType.MessageOnly
                for s in subs:
                    if s.handle.pointer in ready:
                        info = s.handle.take_message(s.msg_type, s.raw)
                        if info is None:
                            continue
                        if s._callback_type is message_only:
                            s.callback(info[0])
                        else:
                            s.callback(*info)
        finally:
            for h in reversed(held):
                h.__exit__(None, None, None)
        if other:
            super().spin_once(timeout_sec=0)
            self._cb_iter = None  # a fresh stock wait next time, not its stale generator
