"""Strict YAML reading for the files users write (scenarios, node parameter files).

:class:`UniqueKeyLoader` is PyYAML's ``SafeLoader`` that refuses a key given twice in one
mapping (PyYAML and rcl silently keep the last one); :func:`load_yaml_file` reads a file with
it and turns every failure (no such file, not readable, not UTF-8 text, YAML syntax error,
duplicate key) into one :class:`InputError` naming the file (and the line). Pure Python.
"""

from __future__ import annotations

from pathlib import Path

import yaml

from quad_control.limits import MAX_FILE_BYTES
from quad_sim.validation import InputError

_MERGE_TAG = "tag:yaml.org,2002:merge"


class DuplicateKeyError(yaml.constructor.ConstructorError):
    """A mapping holds the same key twice."""


class UniqueKeyLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that refuses duplicate mapping keys (``<<`` merges may still be
    overridden, as YAML defines)."""

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen: dict = {}
            for key_node, _ in node.value:
                if key_node.tag == _MERGE_TAG:
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    first = seen.get(key)
                except TypeError:  # unhashable: SafeLoader reports it
                    continue
                line = key_node.start_mark.line + 1
                if first is not None:
                    raise DuplicateKeyError(
                        None, None, f"duplicate key {key!r} at line {line} (first at line "
                        f"{first})", key_node.start_mark)
                seen[key] = line
        return super().construct_mapping(node, deep)


def loads(text: str, source: str = "<string>"):
    """Parse YAML ``text`` with :class:`UniqueKeyLoader` (InputError naming ``source``)."""
    try:
        return yaml.load(text, Loader=UniqueKeyLoader)
    except DuplicateKeyError as exc:
        raise InputError(f"{source}: {exc.problem}") from None
    except RecursionError:
        raise InputError(f"{source}: nested too deeply") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        what = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise InputError(f"{source}: not valid YAML{where}: {what}") from None


def load_yaml_file(path: str | Path, what: str = "file"):
    """The content of a YAML file (UniqueKeyLoader). InputError ``"<what> <path>: ..."`` for a
    missing or unreadable file, one larger than :data:`~quad_control.limits.MAX_FILE_BYTES`
    (refused before it is read), a file that is not UTF-8 text (a binary file), a syntax error
    or a duplicate key (with the line)."""
    p = Path(path)
    shown = str(p) if len(str(p)) <= 300 else f"{str(p)[:300]}... ({len(str(p))} characters)"
    source = f"{what} {shown}"
    try:
        exists = p.exists()
    except OSError as exc:
        raise InputError(f"{source}: cannot be read ({exc.strerror or exc})") from None
    if not exists:
        raise InputError(f"{source}: no such file")
    try:
        if not p.is_file():
            raise InputError(f"{source}: not a file")
        size = p.stat().st_size
    except OSError as exc:  # a name too long, a path through a file ...
        raise InputError(f"{source}: cannot be read ({exc.strerror or exc})") from None
    if size > MAX_FILE_BYTES:
        raise InputError(f"{source}: {size} bytes, allowed at most {MAX_FILE_BYTES} "
                         "(quad_control.limits.MAX_FILE_BYTES)")
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise InputError(f"{source}: cannot be read ({exc.strerror or exc})") from None
    nul = data.find(b"\x00")
    if nul >= 0:
        raise InputError(f"{source}: not a text file (binary content, NUL byte at offset "
                         f"{nul})")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{source}: not a text file (byte {data[exc.start]:#04x} at offset "
                         f"{exc.start} is not UTF-8)") from None
    return loads(text, source)
