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
import io
import sqlite3
import struct
import zlib
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any, BinaryIO, NamedTuple

from mcap.opcode import Opcode
from mcap.reader import FOOTER_SIZE, SeekingReader
from mcap.records import (
    Channel,
    Chunk,
    DataEnd,
    Footer,
    Message,
    MessageIndex,
    Schema,
)
from mcap.stream_reader import StreamReader, breakup_chunk, get_chunk_data_stream
from mcap.summary import Summary
from rosbags.interfaces import MessageDefinition, MessageDefinitionFormat, Qos
from rosbags.rosbag2 import Reader, ReaderError
from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from quad_sim.validation import InputError

STORAGE_SUFFIXES = {".mcap": "mcap", ".db3": "sqlite3"}
_MCAP_MAGIC = b"\x89MCAP0\r\n"
_READ_ERRORS = (ReaderError, OSError, sqlite3.Error, ValueError, KeyError, struct.error, TypeError,
                OverflowError)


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


class _McapScanSource:
    """Integrity check and recovery reader of one MCAP file.

    The ``mcap`` package reads every record: the footer and the summary
    (``SeekingReader.get_summary``), each chunk (a ``StreamReader`` at its offset), the records
    inside a chunk (``breakup_chunk``, its CRC checked when the writer stored one, as
    ``BagWriter`` does). What is left here is what the package cannot do: check the summary
    CRC, go on past a damaged chunk and say where it was and what it held, and stop cleanly
    where a truncated file ends. There are two ways through a file:

    * **Summary intact** (footer, summary CRC, chunk indexes, channels, statistics): every
      chunk of the chunk index is read at its offset and checked (framing, decompression,
      size, CRC; the records of a chunk without CRC are parsed). A damaged chunk is skipped
      and named with its offset; the statistics tell how many messages each topic should
      have, so what is missing is known per topic.
    * **No usable summary** (a writer killed with SIGKILL leaves no summary and no footer; or
      the summary is damaged): ``StreamReader`` reads the file from the start, record by
      record. A damaged chunk is skipped and its messages are counted per topic from the
      message index records that follow it. The stream stops at the first record that does
      not parse or that runs past the end of the file (a truncated file).

    :attr:`clean` is True if the file is complete and nothing is damaged: the bag is then read
    with rosbags; otherwise :meth:`load` counts the intact messages and :meth:`messages`
    yields them in file order.
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self.size = path.stat().st_size
        self.schemas: dict[int, Any] = {}
        self.channels: dict[int, Any] = {}
        self.counts: dict[int, int] = {}
        self.lost: dict[int, int] = {}  # channel id -> messages in damaged chunks
        self.count = 0
        self.start_ns = 2**63 - 1
        self.end_ns = 0
        self.stop_reason = "end of file"
        self.stop_offset: int | None = None  # where an unrecoverable tail begins
        self.damage: list[str] = []  # damaged chunks/records, with offsets
        self.chunks = 0
        self.crc_chunks = 0  # chunks that carry a CRC (all checked)
        self.complete = False  # data, summary and footer present and valid
        self.expected: dict[int, int] | None = None  # per-channel counts of the statistics
        self.summary_problem = ""
        self.conns: list[_Conn] = []
        self._good: list[tuple[int, int]] = []  # (start, end) of intact chunk/message records
        self._loaded = False
        with path.open("rb") as fh:
            try:
                reader = SeekingReader(fh, record_size_limit=self.size)
            except Exception:
                raise InputError(f"bag {path}: not an MCAP file (bad magic bytes)") from None
            summary = self._read_summary(fh, reader)
            if summary is not None and summary.statistics is not None:
                self.expected = dict(summary.statistics.channel_message_counts)
            if summary is not None and summary.chunk_indexes and summary.channels \
                    and summary.statistics is not None:
                self.schemas.update(summary.schemas)
                self.channels.update(summary.channels)
                self._check_indexed(fh, summary.chunk_indexes)
            else:
                self._stream(fh)

    @property
    def clean(self) -> bool:
        """Complete file, nothing damaged."""
        return self.complete and not self.damage

    def topic_of(self, cid: int) -> str:
        """Topic name of a channel id (``channel <id>`` if its channel record is lost)."""
        ch = self.channels.get(cid)
        return ch.topic if ch is not None else f"channel {cid}"

    def missing_by_topic(self) -> dict[str, int]:
        """Messages per topic that the file should hold but that could not be read."""
        if self.expected is not None:
            miss = {cid: n - self.counts.get(cid, 0) for cid, n in self.expected.items()}
        else:
            miss = dict(self.lost)
        out: dict[str, int] = {}
        for cid, n in sorted(miss.items()):
            if n > 0:
                out[self.topic_of(cid)] = out.get(self.topic_of(cid), 0) + n
        return out

    def _read_summary(self, fh: BinaryIO, reader: SeekingReader) -> Summary | None:
        """The summary, if the footer is there and the summary CRC (when stored) matches."""
        end = self.size - FOOTER_SIZE - len(_MCAP_MAGIC)
        fh.seek(max(0, end))
        tail = fh.read()
        if end < len(_MCAP_MAGIC) or tail[-len(_MCAP_MAGIC):] != _MCAP_MAGIC:
            self.summary_problem = "no footer (the file ends without the closing records)"
            return None
        try:
            footer = _parse(fh, end, end + FOOTER_SIZE)
        except Exception:
            footer = None
        if not isinstance(footer, Footer) or not 0 <= footer.summary_start <= end \
                or 0 < footer.summary_start < len(_MCAP_MAGIC):
            self.summary_problem = f"footer at offset {end} is damaged"
            return None
        if footer.summary_start == 0:
            return None  # a file without summary section: streamed
        fh.seek(footer.summary_start)
        crc = zlib.crc32(fh.read(end - footer.summary_start) + tail[:FOOTER_SIZE - 4])
        if footer.summary_crc and crc != footer.summary_crc:
            self.summary_problem = (f"summary section (offset {footer.summary_start}-{end}) "
                                    "fails its CRC; it is not used")
            return None
        try:
            return reader.get_summary()
        except Exception as exc:
            self.summary_problem = (f"summary section (offset {footer.summary_start}) is "
                                    f"damaged: {_describe(exc)}")
            return None

    def _check_indexed(self, fh: BinaryIO, indexes: list[Any]) -> None:
        """Check the header record and every chunk of the chunk index (the summary is
        intact; rosbags reads nothing else of the data section)."""
        try:
            op, end = _frame(fh, len(_MCAP_MAGIC), self.size)
            if op != Opcode.HEADER:
                raise ValueError(f"opcode 0x{op:02x}, not a header")
            _parse(fh, len(_MCAP_MAGIC), end)
        except Exception as exc:
            self.damage.append(f"header record at offset {len(_MCAP_MAGIC)} is damaged: "
                               f"{_describe(exc)}")
        for ci in sorted(indexes, key=lambda c: c.chunk_start_offset):
            pos = ci.chunk_start_offset
            self.chunks += 1
            try:
                op, end = _frame(fh, pos, self.size)
                if op != Opcode.CHUNK:
                    raise ValueError(f"the record there has opcode 0x{op:02x}, not a chunk")
                chunk = _parse(fh, pos, end)
                self.crc_chunks += chunk.uncompressed_crc != 0
                for m in _chunk_records(chunk, parse=False):  # records only without a CRC
                    if isinstance(m, Message) and (m.channel_id not in self.channels or not
                            chunk.message_start_time <= m.log_time <= chunk.message_end_time):
                        raise ValueError(f"a message (channel {m.channel_id}, log time "
                                         f"{m.log_time}) does not fit the chunk")
            except Exception as exc:
                self.damage.append(f"chunk at offset {pos} ({ci.chunk_length} bytes) is "
                                   f"damaged: {_describe(exc)}")
                continue
            self._good.append((pos, end))
        self.complete = True

    def _stream(self, fh: BinaryIO) -> None:
        """Read the records one after the other from the start (no usable summary)."""
        pos, bad_chunk, data_end = len(_MCAP_MAGIC), False, False
        while not data_end:
            if pos >= self.size:
                self.stop_reason = f"end of file at offset {pos} without footer"
                self.stop_offset = pos
                break
            try:
                op, end = _frame(fh, pos, self.size)
            except _FramingError as exc:
                self.stop_reason, self.stop_offset = str(exc), pos
                break
            if op == Opcode.MESSAGE_INDEX and not bad_chunk:
                pos = end
                continue
            self.chunks += op == Opcode.CHUNK
            try:
                rec = _parse(fh, pos, end)
                self.crc_chunks += isinstance(rec, Chunk) and rec.uncompressed_crc != 0
                recs = _chunk_records(rec, parse=True)
            except Exception as exc:
                what = "chunk" if op == Opcode.CHUNK else f"record (opcode 0x{op:02x})"
                self.damage.append(f"{what} at offset {pos} ({end - pos} bytes) is damaged: "
                                   f"{_describe(exc)}")
                bad_chunk = op == Opcode.CHUNK or (bad_chunk and op == Opcode.MESSAGE_INDEX)
                pos = end
                continue
            if isinstance(rec, MessageIndex):  # counts the messages of a damaged chunk
                self.lost[rec.channel_id] = self.lost.get(rec.channel_id, 0) + len(rec.records)
            else:
                bad_chunk = False
            if isinstance(rec, Chunk | Message):
                self._good.append((pos, end))
            self._tally(recs)
            data_end = isinstance(rec, DataEnd | Footer)
            pos = end
        self.complete = data_end and not self.summary_problem
        if data_end and self.summary_problem:
            self.damage.append(self.summary_problem)
        self._loaded = True
        self._make_conns()

    def _tally(self, recs: Iterable[Any]) -> None:
        for rec in recs:
            if isinstance(rec, Message) and rec.channel_id not in self.channels:
                self.lost[rec.channel_id] = self.lost.get(rec.channel_id, 0) + 1
            elif isinstance(rec, Message):
                self.count += 1
                self.counts[rec.channel_id] = self.counts.get(rec.channel_id, 0) + 1
                self.start_ns = min(self.start_ns, rec.log_time)
                self.end_ns = max(self.end_ns, rec.log_time)
            elif isinstance(rec, Schema):
                self.schemas.setdefault(rec.id, rec)
            elif isinstance(rec, Channel):
                self.channels.setdefault(rec.id, rec)  # the summary's (CRC-checked) wins

    def load(self) -> None:
        """Count the intact messages per topic (read once, before the file is used as a source)."""
        if self._loaded:
            return
        self._loaded = True
        with self.path.open("rb") as fh:
            for pos, end in self._good:
                self._tally(_chunk_records(_parse(fh, pos, end), parse=True))
        self._make_conns()

    def _make_conns(self) -> None:
        from rosbags.rosbag2.metadata import parse_qos

        if not self.count:
            self.start_ns = 0
        fmt = {"ros2msg": MessageDefinitionFormat.MSG, "ros2idl": MessageDefinitionFormat.IDL}
        self.conns = []
        for cid, ch in self.channels.items():
            schema = self.schemas.get(ch.schema_id)
            if schema is not None and schema.encoding in fmt:
                msgdef = MessageDefinition(fmt[schema.encoding],
                                           schema.data.decode(errors="replace"))
            else:
                msgdef = MessageDefinition(MessageDefinitionFormat.NONE, "")
            try:
                qos = parse_qos(ch.metadata.get("offered_qos_profiles", ""))
            except _READ_ERRORS:
                qos = []
            self.conns.append(_Conn(ch.topic, schema.name if schema is not None else "",
                                    self.counts.get(cid, 0), ch.message_encoding, qos, msgdef,
                                    cid))

    def messages(self, topics: set[str] | None) -> Iterator[BagMessage]:
        """Yield the intact messages in file order (the order the writer wrote them)."""
        by_id = {c.handle: c for c in self.conns}
        with self.path.open("rb") as fh:
            for pos, end in self._good:
                for rec in _chunk_records(_parse(fh, pos, end), parse=True):
                    if not isinstance(rec, Message):
                        continue
                    conn = by_id.get(rec.channel_id)
                    if conn is None or (topics is not None and conn.topic not in topics):
                        continue
                    yield BagMessage(conn.topic, conn.msgtype, rec.log_time, bytes(rec.data))

    def close(self) -> None:
        """Nothing to close: every pass opens and closes the file itself."""


def _describe(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}".rstrip(": ")


class _FramingError(ValueError):
    """No record can be read at an offset (a truncated file or a damaged record header)."""


_OPCODES = frozenset(int(op) for op in Opcode)


def _frame(fh: BinaryIO, pos: int, size: int) -> tuple[int, int]:
    """(opcode, end offset) of the record at ``pos``, checked against the file size.

    The one piece of MCAP framing read here: ``StreamReader`` reads a record's fields from
    its stream as they say, so a record cut off by the end of the file or a damaged length
    would make it read past the record (or allocate what the length says); the record is
    therefore cut out by its header first and only then parsed (:func:`_parse`).
    """
    fh.seek(pos)
    head = fh.read(9)
    length = struct.unpack_from("<Q", head, 1)[0] if len(head) == 9 else 0
    if len(head) < 9 or (head[0] in _OPCODES and pos + 9 + length > size):
        raise _FramingError(f"incomplete record at offset {pos} (the file ends at {size})")
    if head[0] not in _OPCODES or pos + 9 + length > size:
        raise _FramingError(f"bad record header at offset {pos} (opcode 0x{head[0]:02x})")
    return head[0], pos + 9 + length


def _parse(fh: BinaryIO, pos: int, end: int) -> Any:
    """The record in bytes ``pos``..``end`` of the file, parsed by ``mcap``'s StreamReader."""
    fh.seek(pos)
    body = io.BytesIO(fh.read(end - pos))
    return next(StreamReader(body, skip_magic=True, emit_chunks=True).records)


def _chunk_records(rec: Any, *, parse: bool) -> list[Any]:
    """Check a chunk (compression, size, CRC; without a CRC its records must parse) and return
    its records if ``parse``; any other record is returned as it is."""
    if not isinstance(rec, Chunk):
        return [rec]
    if rec.compression not in ("", "zstd", "lz4"):
        raise ValueError(f"unknown chunk compression {rec.compression!r}")
    stream, size = get_chunk_data_stream(rec, validate_crc=True)
    if size != rec.uncompressed_size:
        raise ValueError(f"chunk holds {size} bytes, its header says {rec.uncompressed_size}")
    if not rec.uncompressed_crc:  # nothing vouches for the bytes: the records must fill it
        data, pos = stream.read(size), 0  # (breakup_chunk accepts a record cut off at its end)
        while pos + 9 <= size and data[pos] in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE):
            pos += 9 + struct.unpack_from("<Q", data, pos + 1)[0]
        if pos != size:
            raise ValueError(f"the records of the chunk do not fill it (a record at byte {pos})")
    return breakup_chunk(rec) if parse or not rec.uncompressed_crc else []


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
            directly) or ``'recovered'`` (at least one MCAP file damaged or without summary:
            its intact records were streamed).
        warnings: Human-readable notes on fallbacks taken (empty if none).
        recovered_messages: Messages salvaged from damaged or footerless MCAP files (0 if
            none).
        recovery: One dict per recovered MCAP file: ``file``, ``size_bytes``,
            ``messages_recovered``, ``messages_expected`` (``None`` if unknown),
            ``stop_offset``/``stop_reason`` (where an unreadable tail begins, else ``None``),
            ``damaged`` (damaged chunks/records with their offsets) and ``not_recovered``
            (messages per topic that the file should hold but that are lost).
        metadata_message_count: Count promised by ``metadata.yaml`` (``None`` without one).
        custom_data: ``custom_data`` of ``metadata.yaml`` (``{}`` without). The recorder
            stores there ``lost:<topic>``, the messages that reached the graph but not the
            bag (a warning names them), and ``missed_before_first:<topic>``.
    """

    def __init__(self, path: str | Path, *, recover: bool = True) -> None:
        """Open the bag; raise :class:`InputError` if it is missing, unreadable or empty."""
        self.path = Path(path)
        self.recover = recover
        self.warnings: list[str] = []
        self.recovered_messages = 0
        self.metadata_version: int | None = None
        self.metadata_message_count: int | None = None
        self.custom_data: dict[str, str] = {}
        self.storage_id = ""
        self.mode = "storage"
        self.recovery: list[dict[str, Any]] = []
        self._scans: dict[Path, _McapScanSource] = {}
        self._sources: list[_RosbagsSource | _McapScanSource] = []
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
            self.custom_data = {str(k): str(v) for k, v in (info.get("custom_data") or {}).items()}
        except Exception as exc:
            raise InputError(f"bag {folder}: unreadable metadata.yaml: {exc}") from None
        lost = {k.removeprefix("lost:"): v for k, v in self.custom_data.items()
                if k.startswith("lost:")}
        if lost:
            self.warnings.append(
                "the recorder lost messages before they reached the bag (metadata.yaml "
                "custom_data): " + ", ".join(f"{t}: {n}" for t, n in sorted(lost.items())))
        files = [folder / name for name in rel]
        if missing := [str(f) for f in files if not f.exists()]:
            raise InputError(f"bag {folder}: storage file(s) listed in metadata missing: {missing}")
        if any(f.suffix == ".mcap" and not self._scan(f).clean for f in files):
            self._open_files(files)  # damaged or incomplete: recovered, with warnings
            return
        try:
            src = _RosbagsSource(folder)
        except _READ_ERRORS as exc:
            self.warnings.append(
                f"rosbags could not open the folder {folder} ({exc}); "
                "read the storage files directly"
            )
            self._open_files(files)
            return
        try:
            silent = [c.topic for c in src.conns if c.count > 0 and not src.probe(c)]
        except _READ_ERRORS as exc:
            src.close()
            self.warnings.append(f"rosbags could not read the folder {folder} ({exc}); "
                                 "read the storage files directly")
            self._open_files(files)
            return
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

    def _scan(self, f: Path) -> _McapScanSource:
        """The integrity scan of one MCAP file (done once per file)."""
        if f not in self._scans:
            self._scans[f] = _McapScanSource(f)
        return self._scans[f]

    def _open_files(self, files: list[Path]) -> None:
        """Open storage files directly (damaged or footerless MCAP files are recovered)."""
        for f in files:
            self.storage_id = self.storage_id or STORAGE_SUFFIXES.get(f.suffix, "")
            kind = STORAGE_SUFFIXES.get(f.suffix, f.suffix)
            if f.suffix != ".mcap":
                try:
                    self._sources.append(_RosbagsSource(f))
                except _READ_ERRORS as exc:
                    raise InputError(f"bag {f}: unreadable or corrupt {kind} file: {exc}") from None
                continue
            scan = self._scan(f)
            error = ""
            if scan.clean:
                try:
                    self._sources.append(_RosbagsSource(f))
                    continue
                except _READ_ERRORS as exc:
                    error = f"rosbags cannot read it: {exc}"
            problem = "; ".join(x for x in (scan.summary_problem, *scan.damage[:1], error) if x)
            if not self.recover:
                raise InputError(
                    f"bag {f}: damaged or incomplete MCAP file ({problem}); open it with "
                    "recover=True to salvage the intact records"
                ) from None
            scan.load()
            if scan.count == 0:
                raise InputError(
                    f"bag {f}: unreadable or corrupt MCAP file ({problem}); "
                    f"no complete message could be recovered ({scan.stop_reason})"
                )
            self._sources.append(scan)
            self._add_recovery(f, scan, error)
        if self.metadata_version is None and files:
            self.metadata_version = _embedded_version(files[0])

    def _add_recovery(self, f: Path, scan: _McapScanSource, error: str) -> None:
        """Warnings and :attr:`recovery` entry of a recovered MCAP file."""
        self.recovered_messages += scan.count
        self.mode = "recovered"
        expected: int | None = None
        if scan.expected is not None:
            expected = sum(scan.expected.values())
        elif self.metadata_message_count and len(self._scans) == 1:
            expected = self.metadata_message_count
        missing = scan.missing_by_topic()
        of = f"{expected}" if expected is not None else "?"
        head = f"{f}: recovered {scan.count} of {of} messages"
        if scan.stop_offset is not None:
            self.warnings.append(
                f"{f} has no valid summary/footer ({scan.summary_problem}); this is what a "
                f"writer killed with SIGKILL leaves: recovered {scan.count} complete messages "
                f"before offset {scan.stop_offset} of {scan.size} bytes by streaming the file "
                f"(stopped at: {scan.stop_reason})"
            )
        for d in scan.damage[:10]:
            self.warnings.append(f"{f}: {d}")
        if len(scan.damage) > 10:
            self.warnings.append(f"{f}: ... and {len(scan.damage) - 10} more damaged records")
        if error:
            self.warnings.append(f"{f}: {error}")
        if missing:
            lost = ", ".join(f"{t}: {n}" for t, n in missing.items())
            self.warnings.append(f"{head}; not recovered: {lost}")
        elif scan.damage or expected is not None:
            self.warnings.append(f"{head}")
        if not scan.crc_chunks and scan.chunks:
            self.warnings.append(f"{f}: its chunks carry no CRC, so damage inside a message "
                                 "cannot be detected")
        self.recovery.append({
            "file": str(f),
            "size_bytes": scan.size,
            "messages_recovered": scan.count,
            "messages_expected": expected,
            "stop_offset": scan.stop_offset,
            "stop_reason": scan.stop_reason if scan.stop_offset is not None else None,
            "damaged": list(scan.damage),
            "not_recovered": missing,
        })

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
    def crc_coverage(self) -> tuple[int, int]:
        """(chunks with a CRC, all chunks) over the MCAP files (CRCs are always checked; a
        chunk without one cannot reveal flipped bytes). (0, 0) for sqlite3."""
        return (sum(s.crc_chunks for s in self._scans.values()),
                sum(s.chunks for s in self._scans.values()))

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
        it = gens[0] if len(gens) == 1 else heapq.merge(*gens, key=lambda m: m.timestamp_ns)
        n, last = 0, None
        try:
            for m in it:
                yield m
                n, last = n + 1, m
        except InputError:
            raise
        except Exception as exc:  # storage damaged after opening: say where, no traceback
            where = (f" (the last good one: {last.topic} at log time {last.timestamp_ns} ns)"
                     if last is not None else "")
            raise InputError(f"bag {self.path}: reading failed after {n} messages{where}: "
                             f"{_describe(exc)}") from None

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
