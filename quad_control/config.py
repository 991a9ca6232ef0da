"""The shipped configuration folder: ROS parameter files (``config/*.yaml``) read without ROS, and
airframes by name.

A file holds ``<node_name>: {ros__parameters: {...}}`` (the format of ``--ros-args --params-file``);
nested mappings are flattened with dots, as ROS does (``pid: {kp: [...]}`` -> ``pid.kp``). The nodes
read the same files through ROS; both paths then validate with :mod:`quad_sim.validation`.
"""

from __future__ import annotations

from pathlib import Path

from quad_control.limits import MAX_FILE_BYTES, MAX_STRING_CHARS
from quad_control.yaml_load import load_yaml_file
from quad_sim import airframe as _airframe
from quad_sim.validation import InputError


def _config_dir() -> Path:
    """The shipped configuration: next to the sources (checkout, editable install), else the
    package's share folder of a colcon/ament install (``share/quad_control/config``)."""
    here = Path(__file__).resolve().parent.parent / "config"
    if (here / "mixer.yaml").is_file():  # this package's config, not any folder named config
        return here
    try:
        from ament_index_python.packages import get_package_share_directory

        return Path(get_package_share_directory("quad_control")) / "config"
    except Exception:  # no ament index: fall back to the source layout
        return here


#: The shipped configuration folder.
CONFIG_DIR = _config_dir()


def _flatten(prefix: str, d: dict, out: dict) -> None:
    for k, v in d.items():
        key = f"{prefix}.{k}" if prefix else str(k)
        if isinstance(v, dict):
            _flatten(key, v, out)
        else:
            out[key] = v


def load_node_params(path: str | Path, node_name: str) -> dict:
    """Flattened ``ros__parameters`` of ``node_name`` (or of ``/**``) from a ROS parameter file."""
    p = Path(path)
    data = load_yaml_file(p, "parameter file") or {}
    if not isinstance(data, dict):
        raise InputError(f"parameter file {p}: not a mapping of node sections")
    section = None
    for key in (node_name, "/" + node_name, "/**"):
        if key in data:
            section = data[key]
            break
    if section is None or "ros__parameters" not in section:
        raise InputError(f"{p}: no '{node_name}: ros__parameters:' section")
    out: dict = {}
    _flatten("", section["ros__parameters"], out)
    return out


def airframe_path(name_or_path: str | Path) -> Path:
    """The file of a shipped airframe (``"x500"`` -> ``config/airframes/x500.yaml``) or the
    given path as is (anything with a suffix)."""
    p = Path(name_or_path)
    return CONFIG_DIR / "airframes" / f"{name_or_path}.yaml" if not p.suffix else p


def load_airframe(name_or_path: str | Path) -> _airframe.Airframe:
    """Load a shipped airframe by name (``"x500"``) or any airframe file by path. InputError
    (one line) for a name longer than :data:`~quad_control.limits.MAX_STRING_CHARS`, a file
    that cannot be read or is larger than :data:`~quad_control.limits.MAX_FILE_BYTES`."""
    text = str(name_or_path)
    if len(text) > MAX_STRING_CHARS:
        raise InputError(f"airframe: a name of {len(text)} characters ({text[:60]!r}...), "
                         f"allowed at most {MAX_STRING_CHARS} (quad_control.limits."
                         "MAX_STRING_CHARS)")
    p = airframe_path(name_or_path)
    try:
        size = p.stat().st_size if p.is_file() else 0
    except OSError as exc:
        raise InputError(f"airframe {text!r}: cannot be read ({exc.strerror or exc})") from None
    if size > MAX_FILE_BYTES:
        raise InputError(f"airframe file {p}: {size} bytes, allowed at most {MAX_FILE_BYTES} "
                         "(quad_control.limits.MAX_FILE_BYTES)")
    return _airframe.load_airframe(p)


def default_params(node_name: str) -> dict:
    """Parameters of ``node_name`` from the shipped ``config/<node_name>.yaml``."""
    return load_node_params(CONFIG_DIR / f"{node_name}.yaml", node_name)
