"""Write rosbag2 bags (metadata version 9, MCAP or sqlite3) from serialized CDR, no rclpy.

:class:`BagWriter` drives ``rosbags.rosbag2.Writer`` with the ROS 2 Jazzy type store: rosbags
provides the rosbag2 layer (message definitions, type hashes, the QoS text, ``metadata.yaml``)
and the sqlite3 storage; the MCAP file itself is written by ``mcap.writer.Writer``
(:class:`_McapStorage`, plugged into rosbags' writer), which stores chunk CRCs, message
indexes, statistics and the summary CRC. Messages are written exactly as received (no
deserialize/serialize round trip). Each topic stores the offered QoS profile(s) of its
publishers the way rosbag2 Jazzy does (``offered_qos_profiles`` as a list with
``keep_last``/``reliable``/... names in ``metadata.yaml``, the YAML text of that list in the
MCAP channel metadata or the sqlite3 ``topics`` table).

Robustness against SIGKILL: the writer *flushes* (closes the MCAP chunk and flushes the file
to the OS, or commits sqlite3) whenever mcap closes a chunk of ``chunk_size`` bytes or
``flush_interval`` seconds have passed since the last flush (checked on every
:meth:`BagWriter.write`), and on :meth:`BagWriter.flush`. After a SIGKILL everything up to the
last flush survives; ``metadata.yaml`` and the MCAP summary/footer are missing, which
:func:`quad_control.bag.reader.open_bag` handles (it streams and recovers the file).
"""

from __future__ import annotations

import io
import math
import os
import time
from collections.abc import Mapping, Sequence
from functools import partial
from pathlib import Path
from types import TracebackType
from typing import Any, cast

from mcap.writer import LIBRARY_IDENTIFIER, CompressionType, IndexType
from mcap.writer import Writer as McapWriter
from rosbags.interfaces import (
    Connection,
    ConnectionExtRosbag2,
    MessageDefinitionFormat,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import StoragePlugin, Writer, WriterError
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Typestore

from quad_sim.validation import InputError

#: The MCAP header's library field (rosbag2 writes ``libmcap <version>`` there).
LIBRARY = f"{LIBRARY_IDENTIFIER} (quad_control.bag)"

#: ``rmw_time_t`` RMW_DURATION_INFINITE, what the ROS graph reports for "no deadline" etc.
DURATION_INFINITE = QosTime(9223372036, 854775807)

_INF_NS = 9223372036854775807


def _preset(history: QosHistory, depth: int, reliability: QosReliability,
            durability: QosDurability) -> Qos:
    return Qos(history, depth, reliability, durability, DURATION_INFINITE, DURATION_INFINITE,
               QosLiveliness.AUTOMATIC, DURATION_INFINITE, False)


#: Offered profiles as a Jazzy publisher reports them (``ros2 topic info -v``).
QOS_PRESETS: dict[str, Qos] = {
    "default": _preset(QosHistory.KEEP_LAST, 10, QosReliability.RELIABLE,
                       QosDurability.VOLATILE),
    "sensor_data": _preset(QosHistory.KEEP_LAST, 5, QosReliability.BEST_EFFORT,
                           QosDurability.VOLATILE),
    "transient_local": _preset(QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE,
                               QosDurability.TRANSIENT_LOCAL),
}

_ENUMS: dict[str, Any] = {
    "history": QosHistory,
    "reliability": QosReliability,
    "durability": QosDurability,
    "liveliness": QosLiveliness,
}
_TIMES = ("deadline", "lifespan", "liveliness_lease_duration")


def _policy(name: str, value: Any) -> Any:
    """Enum policy from a rosbags enum, an int, an rclpy enum or a (rmw/rosbag2) name."""
    enum = _ENUMS[name]
    if isinstance(value, enum):
        return value
    raw = getattr(value, "value", value)
    try:
        if isinstance(raw, bool):
            raise ValueError
        if isinstance(raw, int):
            return enum(raw)
        key = str(raw).upper().removeprefix(f"RMW_QOS_POLICY_{name.upper()}_")
        return enum[key]
    except (KeyError, ValueError):
        allowed = ", ".join(m.name.lower() for m in enum)
        raise InputError(f"offered_qos.{name}: {value!r} is not one of {allowed}") from None


def _time(name: str, value: Any) -> QosTime:
    """Duration from QosTime, ``{'sec','nsec'}``, ``(sec, nsec)``, ns int, ``.nanoseconds``."""
    try:
        if isinstance(value, QosTime):
            return value
        if isinstance(value, Mapping):
            return QosTime(int(value["sec"]), int(value["nsec"]))
        if isinstance(value, Sequence) and not isinstance(value, str) and len(value) == 2:
            return QosTime(int(value[0]), int(value[1]))
        ns = getattr(value, "nanoseconds", value)
        if isinstance(ns, float) and math.isinf(ns):
            return DURATION_INFINITE
        ns = int(ns)
        if ns < 0:
            raise ValueError
        if ns >= _INF_NS:
            return DURATION_INFINITE
        return QosTime(*divmod(ns, 1_000_000_000))
    except (KeyError, TypeError, ValueError):
        raise InputError(
            f"offered_qos.{name}: {value!r} is not a duration (sec/nsec or nanoseconds >= 0)"
        ) from None


def to_qos(profile: Any) -> Qos:
    """Convert one offered QoS profile into the rosbags ``Qos`` stored in the bag.

    Accepts a rosbags ``Qos``, a preset name (see :data:`QOS_PRESETS`), a mapping with the
    rosbag2 keys (``history``, ``depth``, ``reliability``, ``durability``, ``deadline``,
    ``lifespan``, ``liveliness``, ``liveliness_lease_duration``,
    ``avoid_ros_namespace_conventions``; missing keys default to the ``default`` preset), or
    any object with those attributes, e.g. an ``rclpy.qos.QoSProfile`` taken from
    ``node.get_publishers_info_by_topic(...)[i].qos_profile`` (duck-typed, rclpy is not
    imported here).
    """
    if isinstance(profile, Qos):
        return profile
    if isinstance(profile, str):
        if profile not in QOS_PRESETS:
            raise InputError(
                f"offered_qos: unknown preset {profile!r}; allowed: {sorted(QOS_PRESETS)}"
            )
        return QOS_PRESETS[profile]
    base = QOS_PRESETS["default"]._asdict()
    if isinstance(profile, Mapping):
        if unknown := sorted(set(profile) - set(base)):
            raise InputError(f"offered_qos: unknown key(s) {unknown}; allowed: {sorted(base)}")
        values = {**base, **profile}
    elif all(hasattr(profile, k) for k in ("history", "depth", "reliability", "durability")):
        values = {k: getattr(profile, k, base[k]) for k in base}
    else:
        raise InputError(
            f"offered_qos: {profile!r} is not a QoS profile (Qos, preset name, mapping or "
            "QoSProfile-like object)"
        )
    depth = values["depth"]
    if isinstance(depth, bool) or not isinstance(depth, int) or depth < 0:
        raise InputError(f"offered_qos.depth: {depth!r} is not an integer >= 0")
    return Qos(
        _policy("history", values["history"]),
        depth,
        _policy("reliability", values["reliability"]),
        _policy("durability", values["durability"]),
        _time("deadline", values["deadline"]),
        _time("lifespan", values["lifespan"]),
        _policy("liveliness", values["liveliness"]),
        _time("liveliness_lease_duration", values["liveliness_lease_duration"]),
        bool(values["avoid_ros_namespace_conventions"]),
    )


def _qos_list(offered_qos: Any) -> list[Qos]:
    """``None`` → ``[]``; one profile → ``[Qos]``; a list/tuple of profiles → list of Qos."""
    if offered_qos is None:
        return []
    if isinstance(offered_qos, list | tuple) and not isinstance(offered_qos, Qos):
        return [to_qos(p) for p in offered_qos]
    return [to_qos(offered_qos)]


class _WatchedFile(io.BufferedWriter):
    """A file that notes when it is written to: mcap writes to it only when it closes a chunk
    (or on start, metadata and finish), so a write means a chunk has been closed."""

    written = False

    def write(self, data: Any) -> int:
        """Write and note it."""
        self.written = True
        return super().write(data)


class _McapStorage:
    """The MCAP file of a bag, written by ``mcap.writer.Writer``: the MCAP storage plugin of
    ``rosbags.rosbag2.Writer`` (the methods of rosbags' own). The records are the ones rosbag2
    Jazzy writes (profile ``ros2``, ``ros2msg`` schemas, ``cdr`` channels with
    ``offered_qos_profiles`` and ``topic_type_hash``, uncompressed chunks, indexes,
    statistics, a ``rosbag2`` metadata record, the summary CRC) plus a CRC in every chunk.
    """

    def __init__(self, path: Path, _compression: Any, *, chunk_size: int) -> None:
        self.path = path / f"{path.name}.mcap"
        self.file = _WatchedFile(io.FileIO(self.path, "x"))
        self.mcap = McapWriter(self.file, chunk_size=chunk_size, compression=CompressionType.NONE,
                               index_types=IndexType.CHUNK | IndexType.MESSAGE
                               | IndexType.METADATA, enable_crcs=True)
        self.mcap.start(profile="ros2", library=LIBRARY)
        self.file.written = False  # (the header: no chunk closed yet)
        self.schema_ids: dict[str, int] = {}
        self.channel_ids: dict[int, int] = {}  # rosbags connection id -> MCAP channel id

    def add_msgtype(self, connection: Connection) -> None:
        """One schema record per message type."""
        fmt = "ros2idl" if connection.msgdef.format == MessageDefinitionFormat.IDL else "ros2msg"
        self.schema_ids[connection.msgtype] = self.mcap.register_schema(
            connection.msgtype, fmt, connection.msgdef.data.encode())

    def add_connection(self, connection: Connection, offered_qos_profiles: str) -> None:
        """One channel record per topic (``offered_qos_profiles``: rosbags' YAML text)."""
        meta = {"offered_qos_profiles": offered_qos_profiles,
                "topic_type_hash": connection.digest}
        ext = cast(ConnectionExtRosbag2, connection.ext)
        self.channel_ids[connection.id] = self.mcap.register_channel(
            connection.topic, ext.serialization_format, self.schema_ids[connection.msgtype],
            meta)

    def write(self, connection: Connection, timestamp: int, data: bytes) -> None:
        """Add a message to the pending chunk (mcap closes it beyond ``chunk_size`` bytes)."""
        self.mcap.add_message(self.channel_ids[connection.id], timestamp, data, timestamp)

    def chunk_closed(self) -> bool:
        """True if mcap has written to the file since the last flush (it closed a full chunk)."""
        return self.file.written

    def flush(self, fsync: bool) -> None:
        """Close the pending chunk (if it holds messages) and flush the file to the OS."""
        self.mcap.flush()
        self.file.written = False
        if fsync:
            os.fsync(self.file.fileno())

    def close(self, _version: int, metadata: str) -> None:
        """Last chunk, the ``rosbag2`` metadata record, summary and footer."""
        self.mcap.flush()
        self.mcap.add_metadata("rosbag2", {"serialized_metadata": metadata})
        self.mcap.finish()
        self.file.close()

    def abort(self) -> None:
        """Close the file as it is (no summary)."""
        self.file.close()


class BagWriter:
    """Write a rosbag2 bag folder (metadata version 9) from serialized CDR messages.

    Example::

        with BagWriter("run1", storage="mcap") as bag:
            bag.add_topic("/imu", "sensor_msgs/msg/Imu", offered_qos="sensor_data")
            bag.write("/imu", stamp_ns, raw_cdr)

    Args:
        path: Bag folder to create (must not exist).
        storage: ``'mcap'`` (default) or ``'sqlite3'``.
        chunk_size: Flush when the pending MCAP chunk exceeds this many bytes.
        flush_interval: Flush on a write at least this many seconds after the last flush
            (``0`` flushes on every write).
        fsync: Also ``os.fsync`` on flush (survives power loss, not only process death).
        typestore: Type store for message definitions (default: ROS 2 Jazzy).
    """

    def __init__(
        self,
        path: str | Path,
        storage: str = "mcap",
        *,
        chunk_size: int = 256 * 1024,
        flush_interval: float = 1.0,
        fsync: bool = False,
        typestore: Typestore | None = None,
    ) -> None:
        """Create the bag folder and open the storage file."""
        plugins = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}
        if storage not in plugins:
            raise InputError(f"storage: {storage!r} is not one of {sorted(plugins)}")
        if isinstance(chunk_size, bool) or not isinstance(chunk_size, int) or chunk_size < 1:
            raise InputError(f"chunk_size: {chunk_size!r} is not an integer >= 1")
        if not isinstance(flush_interval, int | float) or not flush_interval >= 0:
            raise InputError(f"flush_interval: {flush_interval!r} is not a number >= 0")
        self.path = Path(path)
        if self.path.exists():
            raise InputError(f"bag {self.path}: exists already, not overwriting")
        self.storage = storage
        self.chunk_size = chunk_size
        self.flush_interval = float(flush_interval)
        self.fsync = fsync
        self.typestore = typestore or get_typestore(Stores.ROS2_JAZZY)
        self.counts: dict[str, int] = {}
        self._conns: dict[str, Connection] = {}
        self._writer = Writer(self.path, version=Writer.VERSION_LATEST,
                              storage_plugin=plugins[storage])
        # the MCAP file is written by mcap's Writer (see _McapStorage), the rest by rosbags
        self._writer.STORAGE_PLUGINS = {**Writer.STORAGE_PLUGINS, StoragePlugin.MCAP: partial(
            _McapStorage, chunk_size=chunk_size)}
        try:
            self._writer.open()
        except (WriterError, OSError) as exc:
            raise InputError(f"bag {self.path}: cannot create: {exc}") from None
        self._last_flush = time.monotonic()
        self._closed = False

    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return sum(self.counts.values())

    def add_topic(
        self,
        name: str,
        msgtype: str,
        offered_qos: Any = None,
        *,
        msgdef: str | None = None,
        rihs01: str | None = None,
    ) -> None:
        """Register a topic before writing to it.

        Args:
            name: Topic name (absolute, e.g. ``/imu``).
            msgtype: ROS type, e.g. ``sensor_msgs/msg/Imu``.
            offered_qos: The publishers' offered QoS: one profile or a list (see
                :func:`to_qos`); ``None`` stores none (rosbag2 then uses its defaults on
                playback).
            msgdef: ``ros2msg`` definition text for a type not in the type store (needs
                ``rihs01`` too).
            rihs01: Type hash for ``msgdef``.
        """
        self._check_open()
        if not isinstance(name, str) or not name.startswith("/") or name == "/":
            raise InputError(f"topic: {name!r} is not an absolute topic name like '/imu'")
        if name in self._conns:
            raise InputError(f"topic {name}: already added")
        if msgdef is None and msgtype not in self.typestore.fielddefs:
            raise InputError(
                f"topic {name}: message type {msgtype!r} is not in the ROS 2 Jazzy type store; "
                "pass msgdef= and rihs01= or a typestore that has it"
            )
        if (msgdef is None) != (rihs01 is None):
            raise InputError(f"topic {name}: msgdef= and rihs01= must be given together")
        qos = _qos_list(offered_qos)
        try:
            conn = self._writer.add_connection(
                name, msgtype, typestore=self.typestore, msgdef=msgdef, rihs01=rihs01,
                offered_qos_profiles=qos,
            )
        except Exception as exc:
            raise InputError(f"topic {name} ({msgtype}): cannot add: {exc}") from None
        self._conns[name] = conn
        self.counts[name] = 0

    def write(self, topic: str, timestamp_ns: int, raw_cdr: bytes | bytearray | memoryview) -> None:
        """Append one serialized message (CDR bytes as received) to a registered topic."""
        self._check_open()
        conn = self._conns.get(topic)
        if conn is None:
            raise InputError(f"topic {topic!r}: not added (call add_topic first); "
                             f"added: {sorted(self._conns)}")
        if isinstance(timestamp_ns, bool) or not isinstance(timestamp_ns, int) \
                or not 0 <= timestamp_ns < 2**63:
            raise InputError(f"timestamp_ns: {timestamp_ns!r} is not an integer in [0, 2**63)")
        if not isinstance(raw_cdr, bytes | bytearray | memoryview):
            raise InputError(f"raw_cdr: expected bytes, got {type(raw_cdr).__name__}")
        self._writer.write(conn, timestamp_ns, bytes(raw_cdr))
        self.counts[topic] += 1
        storage = self._writer.storage
        if (isinstance(storage, _McapStorage) and storage.chunk_closed()) or \
                time.monotonic() - self._last_flush >= self.flush_interval:
            self.flush()

    def set_custom_data(self, key: str, value: str) -> None:
        """Store ``key: value`` (both strings) in ``metadata.yaml``'s ``custom_data`` (rosbag2's
        free-form map of the bag; written by :meth:`close`)."""
        self._check_open()
        if not isinstance(key, str) or not key or not isinstance(value, str):
            raise InputError(f"custom_data: {key!r}: {value!r}: key and value must be strings "
                             "(a non-empty key)")
        self._writer.set_custom_data(key, value)

    def flush(self) -> None:
        """Make everything written so far survive a SIGKILL of this process.

        MCAP: closes the pending chunk (if it holds messages) and flushes the file to the
        OS. sqlite3: commits. With ``fsync=True`` the file is also synced to disk.
        """
        self._check_open()
        storage = self._writer.storage
        self._last_flush = time.monotonic()
        if isinstance(storage, _McapStorage):
            storage.flush(self.fsync)
        elif hasattr(storage, "conn"):  # rosbags Sqlite3Writer
            storage.conn.commit()
            if self.fsync:
                with open(storage.path, "rb+") as fh:
                    os.fsync(fh.fileno())

    def close(self) -> None:
        """Finalize: MCAP summary/footer or sqlite3 commit, then ``metadata.yaml`` (idempotent)."""
        if self._closed:
            return
        self._closed = True
        try:
            self._writer.close()
        except Exception as exc:
            raise InputError(f"bag {self.path}: cannot finalize: {exc}") from None

    def _check_open(self) -> None:
        if self._closed:
            raise InputError(f"bag {self.path}: writer is closed")

    def __enter__(self) -> BagWriter:
        """Context manager: the bag is already open."""
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        """Finalize the bag, also when the block raised (the data written so far is kept)."""
        if exc_type is None:
            self.close()
        else:
            try:
                self.close()
            except Exception:  # do not mask the original exception
                pass


__all__ = ["DURATION_INFINITE", "QOS_PRESETS", "BagWriter", "to_qos"]
