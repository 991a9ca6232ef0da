"""Read any rosbag2 bag (folder or single storage file, MCAP or sqlite3) without rclpy.

:func:`open_bag` returns a :class:`BagReader` that never reports an empty bag silently:

* a bag folder whose ``metadata.yaml`` promises messages the rosbags folder reader does not
  yield (the QoS/type-hash mismatch trap of older bags such as rosbag2's ``talker``) is read
  from its storage files directly, with a warning in :attr:`BagReader.warnings`;
* a bag folder without ``metadata.yaml`` (a recorder killed before closing) is read from the
  ``.mcap``/``.db3`` files it contains, with a warning;
* an MCAP file without summary/footer (writer killed with SIGKILL) is streamed record by
  record and every complete message is recovered (``recover=True``, the default), with the
  number of recovered messages in :attr:`BagReader.recovered_messages`;
* a bag with zero messages, a corrupt or unreadable file, or a nonexistent path raises
  :class:`~quad_sim.validation.InputError` naming the path and the problem.
"""

from __future__ import annotations

import heapq
import sqlite3
import struct
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any, NamedTuple

from rosbags.interfaces import MessageDefinition, MessageDefinitionFormat, Qos
from rosbags.rosbag2 import Reader, ReaderError
from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from quad_sim.validation import InputError

STORAGE_SUFFIXES = {".mcap": "mcap", ".db3": "sqlite3"}
_MCAP_MAGIC = b"\x89MCAP0\r\n"
_READ_ERRORS = (ReaderError, OSError, sqlite3.Error, ValueError, KeyError, struct.error, TypeError)


class BagMessage(NamedTuple):
    """One serialized message: ``(topic, msgtype, timestamp_ns, raw_cdr_bytes)``."""

    topic: str
    msgtype: str
    timestamp_ns: int
    raw: bytes


@dataclass
class TopicInfo:
    """A topic of a bag: name, type, message count, serialization and offered QoS."""

    name: str
    msgtype: str
    count: int
    serialization_format: str = "cdr"
    offered_qos_profiles: list[Qos] = field(default_factory=list)


@dataclass
class _Conn:
    """A storage-level connection (one topic/type pair of one source)."""

    topic: str
    msgtype: str
    count: int
    serialization_format: str
    qos: list[Qos]
    msgdef: MessageDefinition
    handle: Any = None


class _RosbagsSource:
    """A bag folder or storage file opened with ``rosbags.rosbag2.Reader``."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.reader = Reader(path)
        self.reader.open()
        try:
            self.conns = [
                _Conn(
                    c.topic,
                    c.msgtype,
                    c.msgcount,
                    getattr(c.ext, "serialization_format", "cdr"),
                    list(getattr(c.ext, "offered_qos_profiles", [])),
                    c.msgdef,
                    c,
                )
                for c in self.reader.connections
            ]
            self.count = self.reader.message_count
            self.start_ns = self.reader.start_time if self.count else 0
            self.end_ns = self.reader.end_time - 1 if self.count else 0
        except BaseException:
            self.reader.close()
            raise

    def probe(self, conn: _Conn) -> bool:
        """True if the reader yields at least one message for ``conn``."""
        gen = self.reader.messages(connections=[conn.handle])
        try:
            return next(gen, None) is not None
        finally:
            gen.close()

    def messages(self, topics: set[str] | None) -> Iterator[BagMessage]:
        """Yield the messages of the selected topics in time order."""
        handles = [c.handle for c in self.conns if topics is None or c.topic in topics]
        if not handles:
            return
        for conn, timestamp, raw in self.reader.messages(connections=handles):
            yield BagMessage(conn.topic, conn.msgtype, timestamp, bytes(raw))

    def close(self) -> None:
        """Close the underlying reader."""
        if self.reader.is_open:
            self.reader.close()


class _McapStreamSource:
    """Recovery reader: streams an MCAP file that has no (valid) summary or footer.

    Uses the ``mcap`` package's non-seeking :class:`~mcap.stream_reader.StreamReader`
    (chunk CRCs checked) and stops at the first incomplete or damaged record.
    """

    def __init__(self, path: Path) -> None:
        from rosbags.rosbag2.metadata import parse_qos

        self.path = path
        self.size = path.stat().st_size
        with path.open("rb") as fh:
            if fh.read(8) != _MCAP_MAGIC:
                raise InputError(f"bag {path}: not an MCAP file (bad magic bytes)")
        self.schemas: dict[int, Any] = {}
        self.channels: dict[int, Any] = {}
        self.counts: dict[int, int] = {}
        self.count = 0
        self.start_ns = 2**63 - 1
        self.end_ns = 0
        self.embedded_metadata: str | None = None
        self.stop_reason = "end of file"
        for rec in self._records():
            kind = type(rec).__name__
            if kind == "Message":
                self.count += 1
                self.counts[rec.channel_id] = self.counts.get(rec.channel_id, 0) + 1
                self.start_ns = min(self.start_ns, rec.log_time)
                self.end_ns = max(self.end_ns, rec.log_time)
            elif kind == "Metadata" and rec.name == "rosbag2":
                self.embedded_metadata = rec.metadata.get("serialized_metadata")
        if not self.count:
            self.start_ns = 0
        fmt = {"ros2msg": MessageDefinitionFormat.MSG, "ros2idl": MessageDefinitionFormat.IDL}
        self.conns: list[_Conn] = []
        for cid, ch in self.channels.items():
            schema = self.schemas.get(ch.schema_id)
            if schema is not None and schema.encoding in fmt:
                msgdef = MessageDefinition(fmt[schema.encoding], schema.data.decode())
            else:
                msgdef = MessageDefinition(MessageDefinitionFormat.NONE, "")
            try:
                qos = parse_qos(ch.metadata.get("offered_qos_profiles", ""))
            except _READ_ERRORS:
                qos = []
            self.conns.append(
                _Conn(
                    ch.topic,
                    schema.name if schema is not None else "",
                    self.counts.get(cid, 0),
                    ch.message_encoding,
                    qos,
                    msgdef,
                    cid,
                )
            )

    def _records(self) -> Iterator[Any]:
        """Yield complete records; remember schemas and channels; stop at the damaged tail."""
        from mcap.stream_reader import StreamReader

        with self.path.open("rb") as fh:
            it = iter(StreamReader(fh, validate_crcs=True).records)
            while True:
                try:
                    rec = next(it)
                except StopIteration:
                    return
                except Exception as exc:  # truncated/damaged tail: keep what was complete
                    self.stop_reason = f"{type(exc).__name__}: {exc}".rstrip(": ")
                    return
                kind = type(rec).__name__
                if kind == "Schema":
                    self.schemas[rec.id] = rec
                elif kind == "Channel":
                    self.channels[rec.id] = rec
                yield rec

    def messages(self, topics: set[str] | None) -> Iterator[BagMessage]:
        """Yield recovered messages in file order (the order the writer wrote them)."""
        by_id = {c.handle: c for c in self.conns}
        left = self.count
        for rec in self._records():
            if left <= 0:
                return
            if type(rec).__name__ != "Message":
                continue
            left -= 1
            conn = by_id.get(rec.channel_id)
            if conn is None or (topics is not None and conn.topic not in topics):
                continue
            yield BagMessage(conn.topic, conn.msgtype, rec.log_time, bytes(rec.data))

    def close(self) -> None:
        """Nothing to close: every pass opens and closes the file itself."""


def _yaml_load(text: str) -> Any:
    """Safe YAML load (ruamel, a rosbags dependency)."""
    from ruamel.yaml import YAML

    return YAML(typ="safe").load(text)


def _embedded_version(path: Path) -> int | None:
    """Metadata version stored inside a storage file (MCAP metadata record / sqlite table)."""
    try:
        if path.suffix == ".db3":
            con = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
            try:
                row = con.execute(
                    "SELECT metadata_version FROM metadata ORDER BY id DESC LIMIT 1"
                ).fetchone()
            finally:
                con.close()
            return int(row[0]) if row else None
        from mcap.reader import make_reader

        with path.open("rb") as fh:
            for rec in make_reader(fh).iter_metadata():
                if rec.name == "rosbag2" and "serialized_metadata" in rec.metadata:
                    return int(_yaml_load(rec.metadata["serialized_metadata"])["version"])
    except Exception:  # optional information only
        return None
    return None


def _types_from_msgdef(msgtype: str, msgdef: MessageDefinition) -> dict[str, Any]:
    """Parse an embedded definition (``ros2msg`` with dependencies, or ``ros2idl``)."""
    if msgdef.format == MessageDefinitionFormat.MSG:
        return dict(get_types_from_msg(msgdef.data, msgtype))
    sep = "=" * 80 + "\n"
    typs: dict[str, Any] = {}
    if msgdef.data.startswith(f"{sep}IDL: "):
        for part in msgdef.data.split(sep)[1:]:
            typs.update(get_types_from_idl(part.split("\n", 1)[1]))
    else:
        typs.update(get_types_from_idl(msgdef.data))
    return typs


class BagReader:
    """Read a rosbag2 bag folder (metadata versions 4-9) or one ``.mcap``/``.db3`` file.

    Attributes:
        path: The path given.
        storage_id: ``'mcap'`` or ``'sqlite3'``.
        metadata_version: ``version`` of ``metadata.yaml`` (or the one embedded in a storage
            file), ``None`` if unknown.
        mode: ``'folder'`` (rosbags folder reader), ``'storage'`` (storage files read
            directly) or ``'recovered'`` (at least one MCAP streamed without summary).
        warnings: Human-readable notes on fallbacks taken (empty if none).
        recovered_messages: Messages salvaged from MCAP files without footer (0 if none).
        metadata_message_count: Count promised by ``metadata.yaml`` (``None`` without one).
    """

    def __init__(self, path: str | Path, *, recover: bool = True) -> None:
        """Open the bag; raise :class:`InputError` if it is missing, unreadable or empty."""
        self.path = Path(path)
        self.recover = recover
        self.warnings: list[str] = []
        self.recovered_messages = 0
        self.metadata_version: int | None = None
        self.metadata_message_count: int | None = None
        self.storage_id = ""
        self.mode = "storage"
        self._sources: list[_RosbagsSource | _McapStreamSource] = []
        self._typestore: Typestore | None = None
        self._type_problems: dict[str, str] = {}
        p = self.path
        if not p.exists():
            raise InputError(f"bag {p}: no such file or directory")
        try:
            if p.is_dir():
                if (p / "metadata.yaml").is_file():
                    self._open_folder(p)
                else:
                    files = sorted(f for f in p.iterdir() if f.suffix in STORAGE_SUFFIXES)
                    if not files:
                        raise InputError(
                            f"bag {p}: folder has neither metadata.yaml nor .mcap/.db3 files"
                        )
                    self.warnings.append(
                        f"{p} has no metadata.yaml (the recorder was probably stopped before "
                        "closing the bag); read the storage files directly"
                    )
                    self._open_files(files)
            elif p.name == "metadata.yaml":
                self._open_folder(p.parent)
            elif p.suffix in STORAGE_SUFFIXES:
                self._open_files([p])
            else:
                raise InputError(
                    f"bag {p}: unrecognized storage format {p.suffix!r} "
                    "(expected a bag folder, a .mcap or a .db3 file)"
                )
            if self.message_count == 0:
                names = ", ".join(sorted(self.topics)) or "none"
                raise InputError(f"bag {p}: contains zero messages (topics: {names})")
        except BaseException:
            self.close()
            raise

    # -- opening -----------------------------------------------------------------------

    def _open_folder(self, folder: Path) -> None:
        """Open via metadata.yaml; fall back to the storage files if it does not deliver."""
        meta_path = folder / "metadata.yaml"
        try:
            info = _yaml_load(meta_path.read_text())["rosbag2_bagfile_information"]
            self.metadata_version = int(info["version"])
            self.storage_id = str(info["storage_identifier"])
            self.metadata_message_count = int(info.get("message_count", 0))
            rel = [Path(str(x)).name for x in info.get("relative_file_paths", [])]
        except Exception as exc:
            raise InputError(f"bag {folder}: unreadable metadata.yaml: {exc}") from None
        files = [folder / name for name in rel]
        if missing := [str(f) for f in files if not f.exists()]:
            raise InputError(f"bag {folder}: storage file(s) listed in metadata missing: {missing}")
        try:
            src = _RosbagsSource(folder)
        except _READ_ERRORS as exc:
            self.warnings.append(
                f"rosbags could not open the folder {folder} ({exc}); "
                "read the storage files directly"
            )
            self._open_files(files)
            return
        silent = [c.topic for c in src.conns if c.count > 0 and not src.probe(c)]
        if not silent and src.count > 0:
            self._sources = [src]
            self.mode = "folder"
            return
        src.close()
        self._open_files(files)
        found = self.message_count
        if silent:
            self.warnings.append(
                f"metadata.yaml of {folder} lists {src.count} messages but the rosbags folder "
                f"reader yields none for {', '.join(silent)} (the topic metadata, e.g. its "
                "offered QoS, does not match what the storage file holds); read the storage "
                f"files directly instead: {found} messages"
            )
        elif found:
            self.warnings.append(
                f"metadata.yaml of {folder} says 0 messages but the storage files hold {found}; "
                "read the storage files directly"
            )

    def _open_files(self, files: list[Path]) -> None:
        """Open storage files directly (MCAP files without footer are recovered)."""
        for f in files:
            self.storage_id = self.storage_id or STORAGE_SUFFIXES.get(f.suffix, "")
            try:
                self._sources.append(_RosbagsSource(f))
                continue
            except _READ_ERRORS as exc:
                error = exc
            kind = STORAGE_SUFFIXES.get(f.suffix, f.suffix)
            if f.suffix != ".mcap":
                raise InputError(f"bag {f}: unreadable or corrupt {kind} file: {error}") from None
            if not self.recover:
                raise InputError(
                    f"bag {f}: unreadable MCAP file ({error}); open it with recover=True to "
                    "salvage the complete records"
                ) from None
            src = _McapStreamSource(f)
            if src.count == 0:
                raise InputError(
                    f"bag {f}: unreadable or corrupt MCAP file ({error}); "
                    f"no complete message could be recovered ({src.stop_reason})"
                )
            self._sources.append(src)
            self.recovered_messages += src.count
            self.mode = "recovered"
            self.warnings.append(
                f"{f} has no valid summary/footer ({error}); this is what a writer killed "
                f"with SIGKILL leaves: recovered {src.count} complete messages by streaming "
                f"the file (stopped at: {src.stop_reason})"
            )
            if self.metadata_version is None and src.embedded_metadata:
                try:
                    self.metadata_version = int(_yaml_load(src.embedded_metadata)["version"])
                except Exception:
                    pass
        if self.metadata_version is None and files:
            self.metadata_version = _embedded_version(files[0])

    # -- information -------------------------------------------------------------------

    @property
    def _conns(self) -> list[_Conn]:
        return [c for s in self._sources for c in s.conns]

    @property
    def topics(self) -> dict[str, TopicInfo]:
        """Topics by name (sorted), with type, message count, serialization and QoS."""
        out: dict[str, TopicInfo] = {}
        for c in sorted(self._conns, key=lambda c: c.topic):
            if c.topic in out:
                out[c.topic].count += c.count
            else:
                out[c.topic] = TopicInfo(c.topic, c.msgtype, c.count, c.serialization_format,
                                         list(c.qos))
        return out

    @property
    def message_count(self) -> int:
        """Total number of messages that :meth:`messages` yields."""
        return sum(s.count for s in self._sources)

    @property
    def start_ns(self) -> int:
        """Timestamp of the earliest message (ns since epoch; 0 if empty)."""
        starts = [s.start_ns for s in self._sources if s.count]
        return min(starts) if starts else 0

    @property
    def end_ns(self) -> int:
        """Timestamp of the latest message (ns since epoch; 0 if empty)."""
        ends = [s.end_ns for s in self._sources if s.count]
        return max(ends) if ends else 0

    @property
    def duration_ns(self) -> int:
        """``end_ns - start_ns`` (the ``duration`` of rosbag2 metadata)."""
        return max(0, self.end_ns - self.start_ns)

    @property
    def warning(self) -> str | None:
        """All warnings joined into one string, ``None`` if there are none."""
        return "; ".join(self.warnings) if self.warnings else None

    # -- messages ----------------------------------------------------------------------

    def messages(self, topics: str | Iterable[str] | None = None) -> Iterator[BagMessage]:
        """Yield ``(topic, msgtype, timestamp_ns, raw_cdr_bytes)``, optionally for some topics.

        Raises:
            InputError: A requested topic is not in the bag.
        """
        selected: set[str] | None = None
        if topics is not None:
            selected = {topics} if isinstance(topics, str) else set(topics)
            if unknown := sorted(selected - set(self.topics)):
                raise InputError(
                    f"bag {self.path}: unknown topic(s) {unknown}; available: {sorted(self.topics)}"
                )
        gens = [s.messages(selected) for s in self._sources]
        if len(gens) == 1:
            yield from gens[0]
        else:
            yield from heapq.merge(*gens, key=lambda m: m.timestamp_ns)

    def __iter__(self) -> Iterator[BagMessage]:
        """Iterate over all messages (see :meth:`messages`)."""
        return self.messages()

    # -- types -------------------------------------------------------------------------

    @property
    def typestore(self) -> Typestore:
        """Jazzy type store extended with the definitions embedded in the bag (lazy)."""
        if self._typestore is None:
            store = get_typestore(Stores.ROS2_JAZZY)
            problems: dict[str, str] = {}
            for c in self._conns:
                if c.msgtype in store.fielddefs or c.msgtype in problems:
                    continue  # the Jazzy definition wins over whatever a bag embeds
                if c.msgdef.format == MessageDefinitionFormat.NONE or not c.msgdef.data.strip():
                    problems[c.msgtype] = "no message definition is embedded in the bag"
                    continue
                try:
                    typs = _types_from_msgdef(c.msgtype, c.msgdef)
                    store.register({k: v for k, v in typs.items() if k not in store.fielddefs})
                except Exception as exc:
                    problems[c.msgtype] = f"the embedded definition cannot be used: {exc}"
                    continue
                if c.msgtype not in store.fielddefs:
                    problems[c.msgtype] = "the embedded definition does not define it"
            self._typestore, self._type_problems = store, problems
        return self._typestore

    def unknown_types(self) -> dict[str, str]:
        """Message types of the bag that cannot be deserialized, with the reason."""
        _ = self.typestore
        return dict(self._type_problems)

    def deserialize(self, raw: bytes | memoryview, msgtype: str) -> Any:
        """Deserialize CDR bytes into a rosbags message object.

        Raises:
            InputError: The type is unknown (named in the message) or the bytes do not decode.
        """
        store = self.typestore
        if msgtype not in store.fielddefs:
            reason = self._type_problems.get(msgtype, "it is not a type of this bag")
            raise InputError(
                f"cannot deserialize {msgtype!r} from bag {self.path}: the type is not in the "
                f"ROS 2 Jazzy type store and {reason} (the raw CDR bytes are still readable)"
            )
        try:
            return store.deserialize_cdr(raw, msgtype)
        except Exception as exc:
            raise InputError(
                f"cannot deserialize a {msgtype} message from bag {self.path}: {exc}"
            ) from None

    # -- lifetime ----------------------------------------------------------------------

    def close(self) -> None:
        """Close all storage files (idempotent)."""
        sources, self._sources = self._sources, []
        for s in sources:
            try:
                s.close()
            except Exception:  # closing must not mask anything
                pass

    def __enter__(self) -> BagReader:
        """Context manager: the bag is already open."""
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        """Close on leaving the ``with`` block."""
        self.close()


def open_bag(path: str | Path, *, recover: bool = True) -> BagReader:
    """Open a bag folder or storage file; see :class:`BagReader`."""
    return BagReader(path, recover=recover)


__all__ = ["BagMessage", "BagReader", "TopicInfo", "open_bag"]
