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

**Who wrote a message** (:func:`take_with_writer`): rclpy's ``take_message`` gives a callback
with message info only ``source_timestamp``, ``received_timestamp``,
``publication_sequence_number`` and ``reception_sequence_number``, not the publisher GID that
rmw's message info holds (rclpy 7.1.6). A subscription marked with :func:`attribute_writers`
is taken with ``rcl_take_serialized_message`` through ``ctypes`` instead (the same
``librcl.so`` rclpy loaded), and deserialized with :func:`rclpy.serialization.
deserialize_message`: its info then also holds ``publisher_gid`` (the 16 bytes of the
writer's GID, equal to the ``endpoint_gid`` of the graph's ``TopicEndpointInfo``). The
:class:`LeanExecutor` (on its fast path and in the stock ``spin_once`` it falls back on),
:class:`StockExecutor` (``QUAD_EXECUTOR=stock``) and :func:`drain` all take this way.

**Polled subscriptions** (:class:`PolledGroup`, :func:`drain`): a subscription in a
``PolledGroup`` is in no executor's wait set (the stock executor's ``can_execute`` is False
for it too): a message arriving on it wakes nobody; the node takes what has queued up from a
timer (:func:`drain`, every message in order). The recorder uses it: its ~10 deliveries per
control tick then cost no executor wake-up each, only one drain per period.
"""

from __future__ import annotations

import ctypes

from rclpy.callback_groups import CallbackGroup
from rclpy.exceptions import InvalidHandle
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor, await_or_execute
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.serialization import deserialize_message
from rclpy.subscription import Subscription


# ------------------------------------------------------------------ takes with the writer's GID
class _Allocator(ctypes.Structure):  # rcutils_allocator_t
    _fields_ = [("allocate", ctypes.c_void_p), ("deallocate", ctypes.c_void_p),
                ("reallocate", ctypes.c_void_p), ("zero_allocate", ctypes.c_void_p),
                ("state", ctypes.c_void_p)]


class _Uint8Array(ctypes.Structure):  # rcutils_uint8_array_t = rmw_serialized_message_t
    _fields_ = [("buffer", ctypes.POINTER(ctypes.c_uint8)), ("buffer_length", ctypes.c_size_t),
                ("buffer_capacity", ctypes.c_size_t), ("allocator", _Allocator)]


#: RMW_GID_STORAGE_SIZE of Jazzy's rmw
GID_SIZE = 16


class _Gid(ctypes.Structure):  # rmw_gid_t
    _fields_ = [("implementation_identifier", ctypes.c_char_p),
                ("data", ctypes.c_uint8 * GID_SIZE)]


class _MessageInfo(ctypes.Structure):  # rmw_message_info_t
    _fields_ = [("source_timestamp", ctypes.c_int64), ("received_timestamp", ctypes.c_int64),
                ("publication_sequence_number", ctypes.c_uint64),
                ("reception_sequence_number", ctypes.c_uint64), ("publisher_gid", _Gid),
                ("from_intra_process", ctypes.c_bool)]


_RCL_RET_OK = 0
_RCL_RET_SUBSCRIPTION_TAKE_FAILED = 401
_SEQ_UNSUPPORTED = 2**64 - 1
_libs: dict[str, ctypes.CDLL] = {}


def _loaded(name: str) -> ctypes.CDLL:
    """The copy of ``lib<name>.so`` this process has loaded already (rclpy's), by its path."""
    if name not in _libs:
        path = None
        with open("/proc/self/maps") as f:
            for line in f:
                if line.rstrip().endswith(f"/lib{name}.so"):
                    path = line.split()[-1]
                    break
        lib = ctypes.CDLL(path or f"lib{name}.so")
        if name == "rcl":
            lib.rcl_take_serialized_message.argtypes = [
                ctypes.c_void_p, ctypes.POINTER(_Uint8Array), ctypes.POINTER(_MessageInfo),
                ctypes.c_void_p]
            lib.rcl_take_serialized_message.restype = ctypes.c_int
            lib.rcl_publisher_get_rmw_handle.argtypes = [ctypes.c_void_p]
            lib.rcl_publisher_get_rmw_handle.restype = ctypes.c_void_p
            # the rmw implementation rcl is linked with (found through rcl's dependencies)
            lib.rmw_get_gid_for_publisher.argtypes = [ctypes.c_void_p, ctypes.POINTER(_Gid)]
        elif name == "rcutils":
            lib.rcutils_get_default_allocator.restype = _Allocator
            lib.rcutils_uint8_array_init.argtypes = [ctypes.POINTER(_Uint8Array),
                                                     ctypes.c_size_t,
                                                     ctypes.POINTER(_Allocator)]
        _libs[name] = lib
    return _libs[name]


class WriterTake:
    """``take()`` of one subscription: ``(message, info)`` with ``info["publisher_gid"]``
    (bytes), or None when nothing is queued (see the module docstring)."""

    def __init__(self, sub: Subscription) -> None:
        self._rcl = _loaded("rcl")
        rcutils = _loaded("rcutils")
        self.sub = sub
        self._buf = _Uint8Array()
        alloc = rcutils.rcutils_get_default_allocator()
        if rcutils.rcutils_uint8_array_init(ctypes.byref(self._buf), 256, ctypes.byref(alloc)):
            raise MemoryError("rcutils_uint8_array_init failed")
        self._info = _MessageInfo()

    def __call__(self):
        s = self.sub
        rc = self._rcl.rcl_take_serialized_message(s.handle.pointer, ctypes.byref(self._buf),
                                                   ctypes.byref(self._info), None)
        if rc == _RCL_RET_SUBSCRIPTION_TAKE_FAILED:
            return None
        if rc != _RCL_RET_OK:
            raise RuntimeError(f"rcl_take_serialized_message on {s.topic_name} returned {rc}")
        data = ctypes.string_at(self._buf.buffer, self._buf.buffer_length)
        i = self._info
        rseq = i.reception_sequence_number
        info = {"source_timestamp": i.source_timestamp,
                "received_timestamp": i.received_timestamp,
                "publication_sequence_number": i.publication_sequence_number,
                "reception_sequence_number": None if rseq == _SEQ_UNSUPPORTED else rseq,
                "publisher_gid": bytes(i.publisher_gid.data)}
        return (data if s.raw else deserialize_message(data, s.msg_type)), info


def attribute_writers(sub: Subscription) -> Subscription:
    """Take ``sub``'s messages with their writer's GID from now on (see the module
    docstring); returns ``sub``."""
    sub.writer_take = WriterTake(sub)
    return sub


def take_with_writer(sub: Subscription):
    """One message of ``sub`` as ``(message, info)`` (None if none is queued): with
    ``info["publisher_gid"]`` if :func:`attribute_writers` marked it."""
    take = getattr(sub, "writer_take", None)
    if take is not None:
        return take()
    return sub.handle.take_message(sub.msg_type, sub.raw)


def publisher_gid(pub) -> bytes:
    """The 16 bytes of an rclpy publisher's GID (what the graph shows as its
    ``endpoint_gid`` and a subscriber's message info as ``publisher_gid``)."""
    rcl = rmw = _loaded("rcl")
    gid = _Gid()
    with pub.handle:
        handle = rcl.rcl_publisher_get_rmw_handle(pub.handle.pointer)
        if not handle or rmw.rmw_get_gid_for_publisher(handle, ctypes.byref(gid)):
            raise RuntimeError(f"no GID for the publisher of {pub.topic_name}")
    return bytes(gid.data)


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
                    info = take_with_writer(s)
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


class StockExecutor(SingleThreadedExecutor):
    """rclpy's ``SingleThreadedExecutor``, taking messages with :func:`take_with_writer`."""

    def _take_subscription(self, sub):
        try:
            with sub.handle:
                msg_info = take_with_writer(sub)
                if msg_info is None:
                    return None
                if sub._callback_type is Subscription.CallbackType.MessageOnly:
                    msg_tuple = (msg_info[0],)
                else:
                    msg_tuple = msg_info

                async def _execute():
                    await await_or_execute(sub.callback, *msg_tuple)

                return _execute
        except InvalidHandle:  # destroyed meanwhile: nothing to do (as rclpy's)
            pass
        return None


class LeanExecutor(StockExecutor):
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
                        info = take_with_writer(s)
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
