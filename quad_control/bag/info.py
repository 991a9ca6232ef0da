"""Bag inspection: :func:`bag_info` (a JSON-friendly dict) and :func:`format_info` (text)."""

from __future__ import annotations

from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from .reader import open_bag


def _qos_dict(qos: Any) -> dict[str, Any]:
    """rosbag2 Jazzy style QoS mapping (policy names in lower case)."""
    return {
        "history": qos.history.name.lower(),
        "depth": qos.depth,
        "reliability": qos.reliability.name.lower(),
        "durability": qos.durability.name.lower(),
        "deadline": {"sec": qos.deadline.sec, "nsec": qos.deadline.nsec},
        "lifespan": {"sec": qos.lifespan.sec, "nsec": qos.lifespan.nsec},
        "liveliness": qos.liveliness.name.lower(),
        "liveliness_lease_duration": {
            "sec": qos.liveliness_lease_duration.sec,
            "nsec": qos.liveliness_lease_duration.nsec,
        },
        "avoid_ros_namespace_conventions": qos.avoid_ros_namespace_conventions,
    }


def bag_info(path: str | Path, *, recover: bool = True) -> dict[str, Any]:
    """Summarize a bag.

    Returns a dict with ``path``, ``storage``, ``metadata_version``, ``mode``,
    ``message_count``, ``metadata_message_count``, ``start_ns``, ``end_ns``,
    ``duration_ns``, ``duration_s``, ``recovered_messages``, ``warnings`` (list of str) and
    ``topics`` (list of ``{name, type, count, serialization_format, offered_qos_profiles}``).

    Raises:
        InputError: Missing, unreadable, corrupt or empty bag.
    """
    with open_bag(path, recover=recover) as bag:
        return {
            "path": str(bag.path),
            "storage": bag.storage_id,
            "metadata_version": bag.metadata_version,
            "mode": bag.mode,
            "message_count": bag.message_count,
            "metadata_message_count": bag.metadata_message_count,
            "start_ns": bag.start_ns,
            "end_ns": bag.end_ns,
            "duration_ns": bag.duration_ns,
            "duration_s": bag.duration_ns / 1e9,
            "recovered_messages": bag.recovered_messages,
            "warnings": list(bag.warnings),
            "topics": [
                {
                    "name": t.name,
                    "type": t.msgtype,
                    "count": t.count,
                    "serialization_format": t.serialization_format,
                    "offered_qos_profiles": [_qos_dict(q) for q in t.offered_qos_profiles],
                }
                for t in bag.topics.values()
            ],
        }


def _stamp(ns: int) -> str:
    return datetime.fromtimestamp(ns / 1e9, tz=UTC).isoformat(timespec="milliseconds")


def format_info(info: dict[str, Any]) -> str:
    """Human-readable text of a :func:`bag_info` dict (like ``ros2 bag info``)."""
    version = info["metadata_version"] if info["metadata_version"] is not None else "unknown"
    lines = [
        f"Bag:              {info['path']}",
        f"Storage:          {info['storage']}",
        f"Metadata version: {version}",
        f"Messages:         {info['message_count']}",
        f"Duration:         {info['duration_s']:.3f} s",
        f"Start:            {_stamp(info['start_ns'])} ({info['start_ns']} ns)",
        f"End:              {_stamp(info['end_ns'])} ({info['end_ns']} ns)",
        "Topics:",
    ]
    width = max((len(t["name"]) for t in info["topics"]), default=0)
    twidth = max((len(t["type"]) for t in info["topics"]), default=0)
    for t in info["topics"]:
        lines.append(
            f"  {t['name']:<{width}}  {t['type']:<{twidth}}  {t['count']:>8} msgs  "
            f"{t['serialization_format']}"
        )
    if info["recovered_messages"]:
        lines.append(f"Recovered:        {info['recovered_messages']} messages (no footer)")
    lines.extend(f"WARNING: {w}" for w in info["warnings"])
    return "\n".join(lines)


__all__ = ["bag_info", "format_info"]
