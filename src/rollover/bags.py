"""rosbag2-layout MCAP bags for rollover, without ROS.

This module owns the project's bag format: writing, reading, resuming and repairing
rosbag2 directory bags (``<bag>/metadata.yaml`` plus ``<bag>/<bag>_<i>.mcap``) that
``ros2 bag``, rosbags and Foxglove read. It never imports rclpy or any ROS Python
package: messages are CDR-encoded with mcap_ros2 from ``ros2msg`` schema text built out
of ``.msg`` files (the repo's ``msgs/msg`` for rollover_interfaces, the venv's
``share/<pkg>/msg`` for standard types, and a vendored copy of the few standard types
the project records, for machines without the ROS wheels).

Layout and guarantees:

- Schema name ``pkg/msg/Type``, encoding ``ros2msg``; nested types follow a line of 80
  ``=`` and ``MSG: pkg/Type`` (no ``msg/``: the form rosbag2 writes and Foxglove needs).
- MCAP profile ``ros2``, message encoding ``cdr``, channel metadata
  ``offered_qos_profiles`` (a YAML string, as the MCAP ros2 profile requires).
- ``metadata.yaml`` is rosbag2 version 9 as Jazzy writes it (QoS as a YAML list there),
  rewritten atomically at open, every ``metadata_every`` messages or
  ``metadata_interval_s`` seconds, and on close.
- Crash safety: by default every message is its own chunk, flushed and fsynced before
  ``write`` returns, so a killed writer leaves a file readable (by this module's readers)
  up to the last message written. Such a file has no footer: rosbags refuses it and
  mcap's own readers raise at the cut after yielding the messages before it; ``repair``
  rewrites it into a complete MCAP and rebuilds ``metadata.yaml``.
- An MCAP file cannot be appended in place, so ``BagWriter(path, resume=True)`` repairs
  what is there and starts the next file ``<bag>_<i+1>.mcap``.
- A live writer holds an advisory ``flock`` on its file; ``repair`` and ``resume``
  refuse to touch a locked file.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
import struct
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from functools import cache, lru_cache
from io import BytesIO
from pathlib import Path
from typing import IO, Any, NamedTuple, TypedDict

import numpy as np
import yaml
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    Channel,
    Chunk,
    Header,
    McapRecord,
    Message,
    Metadata,
    Schema,
)
from mcap.stream_reader import breakup_chunk
from mcap.writer import LIBRARY_IDENTIFIER as _MCAP_LIBRARY
from mcap.writer import CompressionType
from mcap.writer import Writer as _McapWriter
from mcap_ros2 import __version__ as _MCAP_ROS2_VERSION
from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic

try:  # advisory locks; absent on Windows, where locking is skipped
    import fcntl
except ImportError:  # pragma: no cover
    fcntl = None  # type: ignore[assignment]

__all__ = [
    "DEFAULT_QOS",
    "GAIT_TOPIC",
    "GAIT_TYPE",
    "LATCHED_QOS",
    "SWEEP_INFO_TOPIC",
    "SWEEP_INFO_TYPE",
    "TOPIC_QOS",
    "BagBusyError",
    "BagMessage",
    "BagWriter",
    "Field",
    "FileRepair",
    "McapScan",
    "MsgDef",
    "NotAnMcapFileError",
    "RepairSummary",
    "bag_files",
    "bag_info",
    "clear_schema_cache",
    "existing_keys",
    "flatten_gait",
    "format_bag_info",
    "gait_key",
    "gait_result_msg",
    "gait_status_names",
    "msg_definitions",
    "normalize_type",
    "parse_msg",
    "qos_profile",
    "read_gaits",
    "read_messages",
    "read_sweep_info",
    "read_table",
    "repair",
    "schema_text",
    "to_plain",
]

# --------------------------------------------------------------------------------------
# Topics, types, QoS
# --------------------------------------------------------------------------------------

GAIT_TOPIC = "/rollover/gait_results"
GAIT_TYPE = "rollover_interfaces/msg/GaitResult"
SWEEP_INFO_TOPIC = "/rollover/sweep_info"
SWEEP_INFO_TYPE = "std_msgs/msg/String"

METADATA_VERSION = 9
ROS_DISTRO = "jazzy"
LIBRARY = f"rollover-bags/1 {_MCAP_LIBRARY} mcap-ros2-support/{_MCAP_ROS2_VERSION}"
MCAP_MAGIC = b"\x89MCAP0\r\n"
CUSTOM_DATA_RECORD = "rollover_custom_data"  # MCAP Metadata record copying custom_data
_INT64_MAX = 2**63 - 1
_SEPARATOR = "=" * 80
_DEFAULT_CHUNK_SIZE = 1024 * 1024

_INFINITE = {"sec": 9223372036, "nsec": 854775807}  # RMW_DURATION_INFINITE


def qos_profile(
    *,
    reliability: str = "reliable",
    durability: str = "volatile",
    history: str = "keep_last",
    depth: int = 10,
) -> dict[str, Any]:
    """One offered QoS profile in rosbag2 v9 form (lower-case policy names)."""
    return {
        "history": history,
        "depth": depth,
        "reliability": reliability,
        "durability": durability,
        "deadline": dict(_INFINITE),
        "lifespan": dict(_INFINITE),
        "liveliness": "automatic",
        "liveliness_lease_duration": dict(_INFINITE),
        "avoid_ros_namespace_conventions": False,
    }


DEFAULT_QOS = qos_profile()
LATCHED_QOS = qos_profile(durability="transient_local", depth=1)
TOPIC_QOS: dict[str, dict[str, Any]] = {SWEEP_INFO_TOPIC: LATCHED_QOS}


class BagBusyError(RuntimeError):
    """A bag file is locked by a live writer."""


# --------------------------------------------------------------------------------------
# Schemas from .msg files
# --------------------------------------------------------------------------------------

# Verbatim copies of share/<pkg>/msg/<Type>.msg from the Jazzy wheels (Apache-2.0), used
# only when no installed copy is found, so bags are byte-identical either way.
_VENDORED_MSGS: dict[str, str] = {
    "builtin_interfaces/msg/Time": (
        "# This message communicates ROS Time defined here:\n"
        "# https://design.ros2.org/articles/clock_and_time.html\n"
        "\n"
        "# The seconds component, valid over all int32 values.\n"
        "int32 sec\n"
        "\n"
        "# The nanoseconds component, valid in the range [0, 1e9), to be added to the seconds component. \n"  # noqa: E501
        "# e.g.\n"
        "# The time -1.7 seconds is represented as {sec: -2, nanosec: 3e8}\n"
        "# The time 1.7 seconds is represented as {sec: 1, nanosec: 7e8}\n"
        "uint32 nanosec\n"
    ),
    "std_msgs/msg/Header": (
        "# Standard metadata for higher-level stamped data types.\n"
        "# This is generally used to communicate timestamped data\n"
        "# in a particular coordinate frame.\n"
        "\n"
        "# Two-integer timestamp that is expressed as seconds and nanoseconds.\n"
        "builtin_interfaces/Time stamp\n"
        "\n"
        "# Transform frame with which this data is associated.\n"
        "string frame_id\n"
    ),
    "std_msgs/msg/String": (
        "# This was originally provided as an example message.\n"
        "# It is deprecated as of Foxy\n"
        "# It is recommended to create your own semantically meaningful message.\n"
        "# However if you would like to continue using this please use the equivalent in example_msgs.\n"  # noqa: E501
        "\n"
        "string data\n"
    ),
    "sensor_msgs/msg/JointState": (
        "# This is a message that holds data to describe the state of a set of torque controlled joints.\n"  # noqa: E501
        "#\n"
        "# The state of each joint (revolute or prismatic) is defined by:\n"
        "#  * the position of the joint (rad or m),\n"
        "#  * the velocity of the joint (rad/s or m/s) and\n"
        "#  * the effort that is applied in the joint (Nm or N).\n"
        "#\n"
        "# Each joint is uniquely identified by its name\n"
        "# The header specifies the time at which the joint states were recorded. All the joint states\n"  # noqa: E501
        "# in one message have to be recorded at the same time.\n"
        "#\n"
        "# This message consists of a multiple arrays, one for each part of the joint state.\n"
        "# The goal is to make each of the fields optional. When e.g. your joints have no\n"
        "# effort associated with them, you can leave the effort array empty.\n"
        "#\n"
        "# All arrays in this message should have the same size, or be empty.\n"
        "# This is the only way to uniquely associate the joint name with the correct\n"
        "# states.\n"
        "\n"
        "std_msgs/Header header\n"
        "\n"
        "string[] name\n"
        "float64[] position\n"
        "float64[] velocity\n"
        "float64[] effort\n"
    ),
    "geometry_msgs/msg/Vector3": (
        "# This represents a vector in free space.\n"
        "\n"
        "# This is semantically different than a point.\n"
        "# A vector is always anchored at the origin.\n"
        "# When a transform is applied to a vector, only the rotational component is applied.\n"
        "\n"
        "float64 x\n"
        "float64 y\n"
        "float64 z\n"
    ),
    "geometry_msgs/msg/Wrench": (
        "# This represents force in free space, separated into its linear and angular parts.\n"
        "\n"
        "Vector3  force\n"
        "Vector3  torque\n"
    ),
    "geometry_msgs/msg/WrenchStamped": (
        "# A wrench with reference coordinate frame and timestamp\n"
        "\n"
        "std_msgs/Header header\n"
        "Wrench wrench\n"
    ),
    "rosgraph_msgs/msg/Clock": (
        "# This message communicates the current time.\n"
        "#\n"
        "# For more information, see https://design.ros2.org/articles/clock_and_time.html.\n"
        "builtin_interfaces/Time clock\n"
    ),
}

_PRIMITIVES = frozenset(
    ("bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
     "int32", "uint32", "int64", "uint64", "string", "wstring")
)  # fmt: skip
_TYPE_RE = re.compile(r"^(?P<base>[^\[\]]+?)(?:\[(?P<bounded><=)?(?P<size>\d*)\])?$")
_CONST_RE = re.compile(r"^(?P<name>[A-Za-z][A-Za-z0-9_]*)\s*=(?P<value>.*)$")
REPO_ROOT = Path(__file__).resolve().parents[2]


@dataclasses.dataclass(frozen=True)
class Field:
    """One field of a message: ``base`` is a primitive name or ``pkg/msg/Type``."""

    name: str
    base: str
    array: str = ""  # "", "fixed", "bounded" or "dynamic"
    size: int | None = None

    @property
    def is_primitive(self) -> bool:
        return self.base in _PRIMITIVES


@dataclasses.dataclass(frozen=True)
class MsgDef:
    """A parsed .msg: its verbatim text, fields and constants (name -> literal)."""

    type_name: str
    text: str
    fields: tuple[Field, ...]
    constants: Mapping[str, str]

    @property
    def dependencies(self) -> list[str]:
        """Nested types in field order, without repeats."""
        return list(dict.fromkeys(f.base for f in self.fields if not f.is_primitive))


def normalize_type(type_name: str) -> str:
    """``pkg/Type`` or ``pkg/msg/Type`` -> ``pkg/msg/Type``."""
    parts = type_name.strip().split("/")
    if len(parts) == 2:
        return f"{parts[0]}/msg/{parts[1]}"
    if len(parts) == 3 and parts[1] == "msg":
        return type_name.strip()
    raise ValueError(f"not a message type name: {type_name!r}")


def _short_type(type_name: str) -> str:
    pkg, _, name = normalize_type(type_name).split("/")
    return f"{pkg}/{name}"


def _resolve_base(base: str, package: str) -> str:
    base = base.split("<=")[0]  # bounded strings: string<=10
    if base in _PRIMITIVES:
        return base
    if "/" in base:
        return normalize_type(base)
    if base == "Header" and package != "std_msgs":
        return "std_msgs/msg/Header"
    return f"{package}/msg/{base}"


def _parse_field(type_token: str, name: str, package: str) -> Field:
    match = _TYPE_RE.match(type_token)
    if not match:
        raise ValueError(f"cannot parse field type {type_token!r}")
    base = _resolve_base(match["base"], package)
    if match.group(0).endswith("]"):
        size = int(match["size"]) if match["size"] else None
        kind = "bounded" if match["bounded"] else ("fixed" if size is not None else "dynamic")
        return Field(name, base, kind, size)
    return Field(name, base)


def parse_msg(type_name: str, text: str) -> MsgDef:
    """Parse .msg text into fields and constants (comments and defaults are ignored)."""
    type_name = normalize_type(type_name)
    package = type_name.split("/")[0]
    fields: list[Field] = []
    constants: dict[str, str] = {}
    for raw in text.splitlines():
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        type_token, _, rest = line.partition(" ")
        rest = rest.strip()
        if const := _CONST_RE.match(rest):
            value = const["value"]
            if type_token.split("<=")[0] not in ("string", "wstring"):
                value = value.split("#", 1)[0]
            constants[const["name"]] = value.strip()
            continue
        name = rest.split("#", 1)[0].split()[0]
        fields.append(_parse_field(type_token, name, package))
    return MsgDef(type_name, text, tuple(fields), constants)


def _msg_dirs(package: str) -> list[Path]:
    """Where ``<Type>.msg`` files of ``package`` may be, best first."""
    dirs: list[Path] = []
    if package == "rollover_interfaces":
        dirs.append(REPO_ROOT / "msgs" / "msg")
    dirs.append(Path(sys.prefix) / "share" / package / "msg")
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            dirs.append(Path(prefix) / "share" / package / "msg")
    return dirs


def _msg_text(type_name: str) -> str:
    package, _, name = type_name.split("/")
    for directory in _msg_dirs(package):
        path = directory / f"{name}.msg"
        if path.is_file():
            return path.read_text(encoding="utf-8")
    if type_name in _VENDORED_MSGS:
        return _VENDORED_MSGS[type_name]
    raise LookupError(
        f"no .msg file for {type_name} (looked in {[str(d) for d in _msg_dirs(package)]})"
    )


@cache
def _schema(type_name: str) -> tuple[str, Mapping[str, MsgDef]]:
    root = normalize_type(type_name)
    defs: dict[str, MsgDef] = {}
    seen: set[str] = set()

    def load(name: str) -> MsgDef:
        if name not in defs:
            defs[name] = parse_msg(name, _msg_text(name))
        return defs[name]

    def concatenate(name: str) -> str:  # depth first, like rosbag2's message definition source
        text = load(name).text
        for dep in load(name).dependencies:
            if dep not in seen:
                seen.add(dep)
                text += f"\n{_SEPARATOR}\nMSG: {_short_type(dep)}\n" + concatenate(dep)
        return text

    return concatenate(root), defs


def schema_text(type_name: str) -> str:
    """The ros2msg schema text embedded in bags for ``type_name``."""
    return _schema(type_name)[0]


def msg_definitions(type_name: str) -> Mapping[str, MsgDef]:
    """Parsed definitions of ``type_name`` and every type nested in it."""
    return _schema(type_name)[1]


def clear_schema_cache() -> None:
    """Forget loaded .msg files (after msgs/ changed, or in tests)."""
    for cached in (_schema, _status_names, _default_redo):
        cached.cache_clear()


@cache
def _encoder(schema_name: str, text: str) -> Callable[[Any], bytes]:
    return serialize_dynamic(schema_name, text)[schema_name]


@cache
def _decoder(schema_name: str, text: str) -> Callable[[bytes], Any]:
    decoders = generate_dynamic(schema_name, text)
    return decoders.get(schema_name) or decoders[_short_type(schema_name)]


def gait_status_names() -> dict[int, str]:
    """GaitResult status code -> constant name without ``STATUS_``, from the .msg."""
    return dict(_status_names())


@lru_cache(maxsize=1)
def _status_names() -> Mapping[int, str]:
    constants = msg_definitions(GAIT_TYPE)[GAIT_TYPE].constants
    return {
        int(v): k.removeprefix("STATUS_") for k, v in constants.items() if k.startswith("STATUS_")
    }


# --------------------------------------------------------------------------------------
# Messages as plain data
# --------------------------------------------------------------------------------------


def _get(obj: Any, name: str) -> Any:
    if isinstance(obj, Mapping):
        return obj.get(name)
    return getattr(obj, name, None)


def _scalar(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    return value


def _plain_array(field: Field, value: Any, defs: Mapping[str, MsgDef], where: str) -> Any:
    if field.base in ("uint8", "byte") and isinstance(value, (bytes, bytearray)):
        items: Any = bytes(value)
    elif isinstance(value, np.ndarray):
        items = value.tolist()
    elif isinstance(value, (str, bytes, Mapping)) or not isinstance(value, Iterable):
        raise ValueError(f"{where}: expected a sequence, got {type(value).__name__}")
    else:
        items = list(value)
    n = len(items)
    if field.array == "fixed" and n != field.size:
        raise ValueError(f"{where}: needs exactly {field.size} items, got {n}")
    if field.array == "bounded" and field.size is not None and n > field.size:
        raise ValueError(f"{where}: at most {field.size} items, got {n}")
    if isinstance(items, bytes):
        return items
    if field.is_primitive:
        return [_scalar(v) for v in items]
    return [_plain_msg(field.base, v, defs, f"{where}[{i}]") for i, v in enumerate(items)]


def _plain_msg(type_name: str, obj: Any, defs: Mapping[str, MsgDef], where: str) -> dict[str, Any]:
    msgdef = defs[type_name]
    if isinstance(obj, Mapping):
        unknown = set(obj) - {f.name for f in msgdef.fields}
        if unknown:
            raise ValueError(
                f"{where}: unknown field(s) {sorted(unknown)} for {type_name}; "
                f"fields are {[f.name for f in msgdef.fields]}"
            )
    out: dict[str, Any] = {}
    for field in msgdef.fields:
        value = _get(obj, field.name)
        if value is None:
            continue  # the encoder writes the zero value
        sub = f"{where}.{field.name}"
        if field.array:
            out[field.name] = _plain_array(field, value, defs, sub)
        elif field.is_primitive:
            out[field.name] = _scalar(value)
        else:
            out[field.name] = _plain_msg(field.base, value, defs, sub)
    return out


def to_plain(type_name: str, msg: Any) -> dict[str, Any]:
    """Check ``msg`` (dict, dataclass-like or ROS message object) against the schema of
    ``type_name`` and return it as nested dicts/lists of Python scalars.

    Unknown keys and fixed-size arrays of the wrong length raise ValueError (mcap_ros2
    would silently drop, pad or truncate them); missing fields become zero.
    """
    name = normalize_type(type_name)
    return _plain_msg(name, msg, msg_definitions(name), name)


def _to_dict(obj: Any) -> Any:
    """A message decoded by mcap_ros2 -> nested dicts and lists."""
    if isinstance(obj, list):
        return [_to_dict(v) for v in obj]
    slots = getattr(type(obj), "__slots__", None)
    if slots and not isinstance(obj, (str, bytes)):
        return {name: _to_dict(getattr(obj, name)) for name in slots}
    return obj


def _json_default(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, complex):
        return [value.real, value.imag]
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return dataclasses.asdict(value)
    raise TypeError(f"not JSON serializable: {type(value).__name__}")


# --------------------------------------------------------------------------------------
# GaitResult <-> flat records
# --------------------------------------------------------------------------------------

_GAIT_SCALARS = (
    "found",
    "stable",
    "status",
    "message",
    "velocity",
    "step_length",
    "step_period",
    "cot",
    "peak_grf",
    "peak_grf_normalized",
    "required_friction",
    "max_abs_eigenvalue",
    "iterations",
    "residual",
)
_PARAM_FIELDS = (
    "use_defaults",
    "hip_mass",
    "foot_mass",
    "foot_mass_offset",
    "stiffness",
    "damping",
    "natural_leg_length",
    "gravity",
)


def _ns_to_stamp(ns: int) -> dict[str, int]:
    sec, nanosec = divmod(int(ns), 1_000_000_000)
    return {"sec": sec, "nanosec": nanosec}


def _stamp_to_ns(stamp: Mapping[str, Any]) -> int:
    return int(stamp.get("sec", 0)) * 1_000_000_000 + int(stamp.get("nanosec", 0))


def gait_key(ra: float, rb: float, slope: float, ndigits: int = 12) -> tuple[float, float, float]:
    """The identity of a sweep point; rounded so recomputed grids still match."""
    return (round(float(ra), ndigits), round(float(rb), ndigits), round(float(slope), ndigits))


def flatten_gait(msg: Mapping[str, Any], stamp_ns: int | None = None) -> dict[str, Any]:
    """A decoded GaitResult (nested dict) -> one flat record.

    Keys: ra, rb, slope, the result scalars (found ... residual), status_name,
    fixed_point (8 floats), eigenvalues (list of complex), the other BipedParams fields,
    header_stamp_ns and stamp_ns (the bag time).
    """
    foot, params = msg.get("foot", {}), msg.get("params", {})
    row: dict[str, Any] = {
        "ra": foot.get("ra", 0.0),
        "rb": foot.get("rb", 0.0),
        "slope": params.get("slope", 0.0),
    }
    for name in _GAIT_SCALARS:
        row[name] = msg.get(name)
    row["status_name"] = _status_names().get(row["status"], str(row["status"]))
    row["fixed_point"] = list(msg.get("fixed_point", []))
    real, imag = msg.get("eigenvalues_real", []), msg.get("eigenvalues_imag", [])
    row["eigenvalues"] = [complex(r, i) for r, i in zip(real, imag, strict=False)]
    for name in _PARAM_FIELDS:
        row[name] = params.get(name)
    row["header_stamp_ns"] = _stamp_to_ns(msg.get("header", {}).get("stamp", {}))
    row["stamp_ns"] = stamp_ns
    return row


def gait_result_msg(flat: Mapping[str, Any], stamp_ns: int | None = None) -> dict[str, Any]:
    """A flat gait record (as ``flatten_gait`` returns, or any subset) -> GaitResult dict.

    ``eigenvalues`` may be complex numbers or given as eigenvalues_real/eigenvalues_imag.
    The header stamp is header_stamp_ns, else ``stamp_ns``, else left zero.
    """
    msg: dict[str, Any] = {name: flat[name] for name in _GAIT_SCALARS if flat.get(name) is not None}
    msg["foot"] = {"ra": flat.get("ra", 0.0), "rb": flat.get("rb", 0.0)}
    params = {n: flat[n] for n in _PARAM_FIELDS if flat.get(n) is not None}
    msg["params"] = {**params, "slope": flat.get("slope", 0.0)}
    if flat.get("fixed_point") is not None:
        msg["fixed_point"] = flat["fixed_point"]
    if flat.get("eigenvalues") is not None:
        eig = np.asarray(flat["eigenvalues"], dtype=complex).ravel()
        msg["eigenvalues_real"], msg["eigenvalues_imag"] = eig.real.tolist(), eig.imag.tolist()
    for name in ("eigenvalues_real", "eigenvalues_imag"):
        if flat.get(name) is not None:
            msg[name] = flat[name]
    header_ns = flat.get("header_stamp_ns", stamp_ns)
    if header_ns is not None:
        msg["header"] = {"stamp": _ns_to_stamp(header_ns), "frame_id": ""}
    return msg


def _gait_key_of(msg: Mapping[str, Any]) -> tuple[float, float, float]:
    foot, params = msg.get("foot", {}), msg.get("params", {})
    return gait_key(foot.get("ra", 0.0), foot.get("rb", 0.0), params.get("slope", 0.0))


# --------------------------------------------------------------------------------------
# Reading MCAP files tolerantly
# --------------------------------------------------------------------------------------


class NotAnMcapFileError(ValueError):
    """The file does not start with the MCAP magic."""


def _has_footer(path: Path) -> bool:
    """True if the file ends with a Footer record and the closing magic."""
    with open(path, "rb") as f:
        size = os.fstat(f.fileno()).st_size
        if size < 8 + 9 + 20 + 8:
            return False
        f.seek(size - 37)
        tail = f.read(37)
    return (
        tail[:9] == bytes([Opcode.FOOTER]) + (20).to_bytes(8, "little") and tail[-8:] == MCAP_MAGIC
    )


def _parse_record(opcode: int, body: bytes) -> list[McapRecord]:
    stream = ReadDataStream(BytesIO(body))
    if opcode == Opcode.MESSAGE:
        return [Message.read(stream, len(body))]
    if opcode == Opcode.CHUNK:
        return breakup_chunk(Chunk.read(stream), validate_crc=True)
    readers: dict[int, Callable[[ReadDataStream], McapRecord]] = {
        Opcode.HEADER: Header.read,
        Opcode.SCHEMA: Schema.read,
        Opcode.CHANNEL: Channel.read,
        Opcode.METADATA: Metadata.read,
        Opcode.ATTACHMENT: Attachment.read,
    }
    return [readers[opcode](stream)] if opcode in readers else []


class McapScan:
    """The data-section records of one MCAP file, up to the last complete one.

    Iterate ``records()``; afterwards ``valid_bytes`` is the offset just past the last
    good record, ``complete`` tells whether the file was properly finished (DataEnd,
    Footer, magic) and ``stop_reason`` why reading stopped early, if it did.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        self.valid_bytes = 0
        self.file_bytes = 0
        self.data_end = False
        self.stop_reason = ""

    @property
    def complete(self) -> bool:
        return self.data_end and _has_footer(self.path)

    def records(self) -> Iterator[McapRecord]:
        with open(self.path, "rb") as f:
            self.file_bytes = os.fstat(f.fileno()).st_size
            magic = f.read(8)
            if magic != MCAP_MAGIC:
                if MCAP_MAGIC.startswith(magic):
                    self.stop_reason = "truncated before the MCAP magic"
                    return
                raise NotAnMcapFileError(f"{self.path} is not an MCAP file")
            self.valid_bytes = pos = 8
            while True:
                head = f.read(9)
                if len(head) < 9:
                    self.stop_reason = "truncated record header" if head else "no footer"
                    return
                opcode, length = struct.unpack("<BQ", head)
                if not (Opcode.HEADER <= opcode <= Opcode.DATA_END or opcode >= 0x80):
                    self.stop_reason = f"invalid opcode 0x{opcode:02x} at byte {pos}"
                    return
                if length > self.file_bytes - pos - 9:
                    self.stop_reason = f"truncated record at byte {pos}"
                    return
                body = f.read(length)
                try:
                    parsed = _parse_record(opcode, body)
                except Exception as exc:
                    self.stop_reason = f"corrupt record at byte {pos}: {exc}"
                    return
                pos += 9 + length
                self.valid_bytes = pos
                if opcode in (Opcode.DATA_END, Opcode.FOOTER):
                    self.data_end = opcode == Opcode.DATA_END
                    return
                yield from parsed


@dataclasses.dataclass
class _TopicStats:
    name: str
    type_name: str
    qos: list[dict[str, Any]]
    count: int = 0


@dataclasses.dataclass
class _FileStats:
    path: Path
    complete: bool = False
    count: int = 0
    start_ns: int = _INT64_MAX
    end_ns: int = 0
    stop_reason: str = ""
    valid_bytes: int = 0
    file_bytes: int = 0
    topics: dict[str, _TopicStats] = dataclasses.field(default_factory=dict)
    custom_data: dict[str, str] = dataclasses.field(default_factory=dict)

    def add(self, topic: _TopicStats, stamp_ns: int) -> None:
        topic.count += 1
        self.count += 1
        self.start_ns = min(self.start_ns, stamp_ns)
        self.end_ns = max(self.end_ns, stamp_ns)


def _parse_qos_string(text: str) -> list[dict[str, Any]]:
    loaded = yaml.safe_load(text) if text.strip() else []
    return list(loaded or [])


def _scan_file(path: Path) -> _FileStats:
    """Message counts, times, topics and custom data of one (possibly truncated) file."""
    scan = McapScan(path)
    stats = _FileStats(path)
    schemas: dict[int, Schema] = {}
    channels: dict[int, _TopicStats] = {}
    for record in scan.records():
        if isinstance(record, Schema):
            schemas[record.id] = record
        elif isinstance(record, Channel):
            schema = schemas.get(record.schema_id)
            type_name = _type_or_raw(schema.name) if schema else ""
            qos = _parse_qos_string(record.metadata.get("offered_qos_profiles", ""))
            topic = stats.topics.setdefault(record.topic, _TopicStats(record.topic, type_name, qos))
            channels[record.id] = topic
        elif isinstance(record, Message) and record.channel_id in channels:
            stats.add(channels[record.channel_id], record.log_time)
        elif isinstance(record, Metadata) and record.name == CUSTOM_DATA_RECORD:
            stats.custom_data.update(record.metadata)
    stats.complete = scan.complete
    stats.stop_reason = scan.stop_reason
    stats.valid_bytes, stats.file_bytes = scan.valid_bytes, scan.file_bytes
    return stats


class BagMessage(NamedTuple):
    """One message read from a bag."""

    topic: str
    type_name: str
    stamp_ns: int
    msg: Any


def _file_index(path: Path) -> tuple[int, str]:
    match = re.search(r"_(\d+)\.mcap$", path.name)
    return (int(match[1]) if match else _INT64_MAX, path.name)


def _read_metadata_yaml(bag: Path) -> dict[str, Any] | None:
    try:
        loaded = yaml.safe_load((bag / "metadata.yaml").read_text(encoding="utf-8"))
        return dict(loaded["rosbag2_bagfile_information"])
    except (OSError, yaml.YAMLError, KeyError, TypeError):
        return None


def bag_files(path: str | os.PathLike[str]) -> list[Path]:
    """The .mcap files of a bag: a single file, or a directory's files in order
    (those metadata.yaml lists first, then any others by their ``_<i>`` index)."""
    path = Path(path)
    if path.is_file():
        return [path]
    if not path.is_dir():
        raise FileNotFoundError(f"no bag at {path}")
    on_disk = sorted((p for p in path.glob("*.mcap") if p.is_file()), key=_file_index)
    meta = _read_metadata_yaml(path) or {}
    listed = [path / Path(p).name for p in meta.get("relative_file_paths", []) or []]
    ordered = [p for p in listed if p in on_disk]
    return ordered + [p for p in on_disk if p not in ordered]


class _ReadChannel(NamedTuple):
    topic: str
    type_name: str
    decode: Callable[[bytes], Any]


def _read_channel(path: Path, channel: Channel, schema: Schema | None) -> _ReadChannel:
    if schema is None or schema.encoding != "ros2msg" or channel.message_encoding != "cdr":
        raise ValueError(f"{path}: topic {channel.topic} is not ros2msg/cdr")
    decode = _decoder(schema.name, schema.data.decode())
    return _ReadChannel(channel.topic, _type_or_raw(schema.name), decode)


def _read_file(path: Path, topics: set[str] | None, as_dict: bool) -> Iterator[BagMessage]:
    schemas: dict[int, Schema] = {}
    channels: dict[int, _ReadChannel] = {}
    for record in McapScan(path).records():
        if isinstance(record, Schema):
            schemas[record.id] = record
        elif isinstance(record, Channel) and (topics is None or record.topic in topics):
            channels[record.id] = _read_channel(path, record, schemas.get(record.schema_id))
        elif isinstance(record, Message) and record.channel_id in channels:
            channel = channels[record.channel_id]
            decoded = channel.decode(record.data)
            msg = _to_dict(decoded) if as_dict else decoded
            yield BagMessage(channel.topic, channel.type_name, record.log_time, msg)


def _type_or_raw(name: str) -> str:
    try:
        return normalize_type(name)
    except ValueError:
        return name


def read_messages(
    path: str | os.PathLike[str],
    topics: Iterable[str] | None = None,
    *,
    as_dict: bool = True,
) -> Iterator[BagMessage]:
    """Yield (topic, type_name, stamp_ns, msg) from a bag directory or one .mcap file.

    Files are read in order and each in file order; a truncated file (a killed writer)
    is read up to its last complete message. ``msg`` is nested dicts and lists, or the
    mcap_ros2 object when ``as_dict`` is False.
    """
    wanted = None if topics is None else set(topics)
    for file in bag_files(path):
        yield from _read_file(file, wanted, as_dict)


def read_gaits(path: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """Every GaitResult on GAIT_TOPIC, flattened by ``flatten_gait``."""
    return [flatten_gait(m.msg, m.stamp_ns) for m in read_messages(path, [GAIT_TOPIC])]


def read_sweep_info(path: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """The JSON documents on SWEEP_INFO_TOPIC (grid and biped parameters), in order."""
    return [json.loads(m.msg["data"]) for m in read_messages(path, [SWEEP_INFO_TOPIC])]


def existing_keys(
    path: str | os.PathLike[str], *, redo_status: Iterable[int] | None = None
) -> set[tuple[float, float, float]]:
    """``gait_key``s of the GaitResults already in a bag (for resuming a sweep).

    Results whose status is in ``redo_status`` (default: STATUS_CANCELLED) are not
    counted as done.
    """
    path = Path(path)
    if not path.exists():
        return set()
    redo = _default_redo() if redo_status is None else set(redo_status)
    return {
        _gait_key_of(m.msg)
        for m in read_messages(path, [GAIT_TOPIC])
        if m.msg.get("status") not in redo
    }


@lru_cache(maxsize=1)
def _default_redo() -> frozenset[int]:
    constants = msg_definitions(GAIT_TYPE)[GAIT_TYPE].constants
    return frozenset(
        {int(constants["STATUS_CANCELLED"])} if "STATUS_CANCELLED" in constants else ()
    )


def _flat_leaves(value: Any, prefix: str, out: dict[str, Any]) -> None:
    if isinstance(value, dict):
        for key, sub in value.items():
            _flat_leaves(sub, f"{prefix}.{key}" if prefix else key, out)
    else:
        out[prefix] = value


def _column(values: list[Any]) -> np.ndarray:
    try:
        array = np.asarray(values)
    except ValueError:  # ragged
        array = None
    if array is None or array.dtype == object:
        column = np.empty(len(values), dtype=object)
        column[:] = [np.asarray(v) if isinstance(v, list) else v for v in values]
        return column
    return array


def read_table(path: str | os.PathLike[str], topic: str) -> dict[str, np.ndarray]:
    """One topic as columns: ``stamp_ns`` and one column per leaf field
    (``header.stamp.sec``, ``wrench.force.x``, ...); fixed-size arrays become 2-D
    columns, variable-length ones object columns. GAIT_TOPIC uses the ``flatten_gait``
    fields instead."""
    rows: list[dict[str, Any]] = []
    for m in read_messages(path, [topic]):
        if topic == GAIT_TOPIC:
            rows.append(flatten_gait(m.msg, m.stamp_ns))
        else:
            row: dict[str, Any] = {"stamp_ns": m.stamp_ns}
            _flat_leaves(m.msg, "", row)
            rows.append(row)
    if not rows:
        return {"stamp_ns": np.zeros(0, dtype=np.int64)}
    return {key: _column([r.get(key) for r in rows]) for key in rows[0]}


# --------------------------------------------------------------------------------------
# metadata.yaml
# --------------------------------------------------------------------------------------


class _RosbagDumper(yaml.SafeDumper):
    """YAML in yaml-cpp's layout: indented sequences, ``~`` for null, ``""`` for empty."""

    def increase_indent(self, flow: bool = False, indentless: bool = False) -> Any:
        return super().increase_indent(flow, False)

    def ignore_aliases(self, data: Any) -> bool:  # shared QoS dicts: no &id001 anchors
        return True


_RosbagDumper.add_representer(
    type(None), lambda d, _: d.represent_scalar("tag:yaml.org,2002:null", "~")
)
_RosbagDumper.add_representer(
    str,
    lambda d, s: d.represent_scalar("tag:yaml.org,2002:str", s, style='"' if s == "" else None),
)


def _qos_string(qos: list[dict[str, Any]]) -> str:
    """Offered QoS profiles as the YAML string of MCAP channel metadata."""
    return yaml.dump(qos, Dumper=_RosbagDumper, sort_keys=False, default_flow_style=False)


def _metadata_document(
    files: Sequence[_FileStats], topics: Mapping[str, _TopicStats], custom: Mapping[str, str]
) -> dict[str, Any]:
    counted = [f for f in files if f.count]
    start = min((f.start_ns for f in counted), default=_INT64_MAX)
    end = max((f.end_ns for f in counted), default=start)
    info = {
        "version": METADATA_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": max(0, end - start) if counted else 0},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": sum(f.count for f in files),
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": t.name,
                    "type": t.type_name,
                    "serialization_format": "cdr",
                    "offered_qos_profiles": t.qos,
                    "type_description_hash": "",
                },
                "message_count": t.count,
            }
            for t in topics.values()
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [f.path.name for f in files],
        "files": [
            {
                "path": f.path.name,
                "starting_time": {"nanoseconds_since_epoch": f.start_ns},
                "duration": {"nanoseconds": max(0, f.end_ns - f.start_ns) if f.count else 0},
                "message_count": f.count,
            }
            for f in files
        ],
        "custom_data": dict(custom) or None,
        "ros_distro": ROS_DISTRO,
    }
    return {"rosbag2_bagfile_information": info}


def _dump_yaml(document: Any) -> str:
    return yaml.dump(document, Dumper=_RosbagDumper, sort_keys=False, default_flow_style=False)


def _fsync_dir(directory: Path) -> None:
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:  # pragma: no cover - platforms without directory fds
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _atomic_write(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    _fsync_dir(path.parent)


def _merge_topics(files: Iterable[_FileStats]) -> dict[str, _TopicStats]:
    merged: dict[str, _TopicStats] = {}
    for f in files:
        for t in f.topics.values():
            into = merged.setdefault(t.name, _TopicStats(t.name, t.type_name, t.qos))
            into.count += t.count
    return merged


def _write_metadata(bag: Path, files: Sequence[_FileStats], custom: Mapping[str, str]) -> None:
    document = _metadata_document(files, _merge_topics(files), custom)
    _atomic_write(bag / "metadata.yaml", _dump_yaml(document).encode())


# --------------------------------------------------------------------------------------
# Locks and repair
# --------------------------------------------------------------------------------------


def _lock(f: IO[bytes], path: Path) -> None:
    if fcntl is None:  # pragma: no cover
        return
    try:
        fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        raise BagBusyError(f"{path} is being written by a live BagWriter") from None


def _rewrite_complete(path: Path) -> None:
    """Copy the good records of a truncated file into a complete MCAP, then replace it."""
    tmp = path.with_name(f".{path.name}.repair{os.getpid()}")
    header: Header | None = None
    with open(tmp, "wb") as out:
        writer = _McapWriter(out, compression=CompressionType.NONE)
        schema_ids: dict[int, int] = {}
        channel_ids: dict[int, int] = {}
        started = False
        for record in McapScan(path).records():
            if isinstance(record, Header):
                header = record
                continue
            if not started:
                writer.start(profile=header.profile if header else "ros2", library=LIBRARY)
                started = True
            _copy_record(writer, record, schema_ids, channel_ids)
        if not started:
            writer.start(profile=header.profile if header else "ros2", library=LIBRARY)
        writer.finish()
        out.flush()
        os.fsync(out.fileno())
    os.replace(tmp, path)
    _fsync_dir(path.parent)


def _copy_record(
    writer: _McapWriter, record: McapRecord, schema_ids: dict[int, int], channel_ids: dict[int, int]
) -> None:
    if isinstance(record, Schema) and record.id not in schema_ids:
        schema_ids[record.id] = writer.register_schema(record.name, record.encoding, record.data)
    elif isinstance(record, Channel) and record.id not in channel_ids:
        channel_ids[record.id] = writer.register_channel(
            record.topic,
            record.message_encoding,
            schema_ids.get(record.schema_id, 0),
            record.metadata,
        )
    elif isinstance(record, Message) and record.channel_id in channel_ids:
        writer.add_message(
            channel_ids[record.channel_id],
            record.log_time,
            record.data,
            record.publish_time,
            record.sequence,
        )
    elif isinstance(record, Metadata):
        writer.add_metadata(record.name, record.metadata)
    elif isinstance(record, Attachment):
        writer.add_attachment(
            record.create_time, record.log_time, record.name, record.media_type, record.data
        )


class FileRepair(TypedDict):
    path: str
    was_complete: bool
    rewritten: bool
    messages: int
    dropped_bytes: int
    stop_reason: str


class RepairSummary(TypedDict):
    path: str
    files: list[FileRepair]
    message_count: int
    metadata_rewritten: bool


def _repair_file(path: Path) -> tuple[FileRepair, _FileStats]:
    with open(path, "rb") as guard:  # held while rewriting: fails if a writer is live
        _lock(guard, path)
        before = _scan_file(path)
        if not before.complete:
            _rewrite_complete(path)
    after = before if before.complete else _scan_file(path)
    report = FileRepair(
        path=str(path),
        was_complete=before.complete,
        rewritten=not before.complete,
        messages=after.count,
        dropped_bytes=0 if before.complete else before.file_bytes - before.valid_bytes,
        stop_reason="" if before.complete else before.stop_reason,
    )
    return report, after


def _custom_data(bag: Path, files: Sequence[_FileStats]) -> dict[str, str]:
    meta = _read_metadata_yaml(bag)
    if meta is not None and isinstance(meta.get("custom_data"), dict):
        return {str(k): str(v) for k, v in meta["custom_data"].items()}
    custom: dict[str, str] = {}
    for f in files:
        custom.update(f.custom_data)
    return custom


_TEMPORARY_RE = re.compile(r"^\..+\.(tmp|repair)\d+$")  # _atomic_write, _rewrite_complete


def _remove_stale_temporaries(bag: Path) -> None:
    """Temporary files a process killed mid-rename left behind (no writer is live)."""
    for leftover in bag.iterdir():
        if _TEMPORARY_RE.match(leftover.name) and leftover.is_file():
            leftover.unlink()


def repair(path: str | os.PathLike[str]) -> RepairSummary:
    """Make a bag readable by every tool.

    Each .mcap without a footer (a killed writer) is rewritten, through a temporary file
    and an atomic rename, as a complete MCAP holding every complete message; then
    metadata.yaml is rebuilt from the files (custom_data is kept from the old
    metadata.yaml, or recovered from the files). A single .mcap file is repaired alone.
    Raises BagBusyError if a live writer holds a file.
    """
    path = Path(path)
    results = [_repair_file(f) for f in bag_files(path)]
    stats = [s for _, s in results]
    if path.is_dir():
        _remove_stale_temporaries(path)
        _write_metadata(path, stats, _custom_data(path, stats))
    return RepairSummary(
        path=str(path),
        files=[r for r, _ in results],
        message_count=sum(s.count for s in stats),
        metadata_rewritten=path.is_dir(),
    )


# --------------------------------------------------------------------------------------
# Bag info
# --------------------------------------------------------------------------------------


def bag_info(path: str | os.PathLike[str]) -> dict[str, Any]:
    """What ``ros2 bag info`` shows, from scanning the files themselves: files (size,
    complete, counts), topics (type, count), start, end, duration, and whether
    metadata.yaml agrees with the files."""
    path = Path(path)
    stats = [_scan_file(f) for f in bag_files(path)]
    topics = _merge_topics(stats)
    counted = [s for s in stats if s.count]
    start = min((s.start_ns for s in counted), default=None)
    end = max((s.end_ns for s in counted), default=None)
    meta = _read_metadata_yaml(path) if path.is_dir() else None
    return {
        "path": str(path),
        "storage_identifier": "mcap",
        "size_bytes": sum(s.path.stat().st_size for s in stats),
        "files": [
            {
                "path": s.path.name,
                "size_bytes": s.path.stat().st_size,
                "complete": s.complete,
                "message_count": s.count,
                "start_ns": s.start_ns if s.count else None,
                "end_ns": s.end_ns if s.count else None,
            }
            for s in stats
        ],
        "complete": all(s.complete for s in stats),
        "message_count": sum(s.count for s in stats),
        "start_ns": start,
        "end_ns": end,
        "duration_ns": (end - start) if start is not None and end is not None else 0,
        "topics": [
            {"name": t.name, "type": t.type_name, "count": t.count, "serialization_format": "cdr"}
            for t in topics.values()
        ],
        "metadata_consistent": None if meta is None else _metadata_agrees(meta, stats, topics),
        "custom_data": _custom_data(path, stats) if path.is_dir() else {},
    }


def _metadata_agrees(
    meta: Mapping[str, Any], stats: Sequence[_FileStats], topics: Mapping[str, _TopicStats]
) -> bool:
    try:
        listed = {
            t["topic_metadata"]["name"]: t["message_count"]
            for t in meta["topics_with_message_count"]
        }
        return (
            meta["message_count"] == sum(s.count for s in stats)
            and listed == {t.name: t.count for t in topics.values()}
            and list(meta["relative_file_paths"]) == [s.path.name for s in stats]
        )
    except (KeyError, TypeError):
        return False


def format_bag_info(info: Mapping[str, Any]) -> str:
    """``bag_info`` as text, laid out like ``ros2 bag info``."""

    def stamp(ns: int | None) -> str:
        return "-" if ns is None else f"{ns / 1e9:.9f}"

    lines = [
        f"Files:             {', '.join(f['path'] for f in info['files'])}",
        f"Bag size:          {info['size_bytes']} B",
        f"Storage id:        {info['storage_identifier']}",
        f"Duration:          {info['duration_ns'] / 1e9:.9f}s",
        f"Start:             {stamp(info['start_ns'])}",
        f"End:               {stamp(info['end_ns'])}",
        f"Messages:          {info['message_count']}",
        f"Complete:          {'yes' if info['complete'] else 'no (run repair)'}",
    ]
    for i, t in enumerate(info["topics"]):
        label = "Topic information: " if i == 0 else " " * 19
        lines.append(
            f"{label}Topic: {t['name']} | Type: {t['type']} | Count: {t['count']} | "
            f"Serialization Format: {t['serialization_format']}"
        )
    return "\n".join(lines)


# --------------------------------------------------------------------------------------
# Writer
# --------------------------------------------------------------------------------------


@dataclasses.dataclass
class _Channel:
    id: int
    topic: _TopicStats
    schema_name: str
    schema_text: str
    sequence: int = 0


class BagWriter:
    """Write a rosbag2 directory bag of MCAP files, durably.

    ``BagWriter(path)`` creates ``path/`` (it must not exist) with ``path/<name>_0.mcap``
    and ``metadata.yaml``; ``resume=True`` continues an existing bag in a new file
    ``<name>_<i+1>.mcap`` after repairing any truncated file. ``metadata`` becomes
    rosbag2 ``custom_data`` (string values; other values are JSON-encoded).

    Durability: a message is flushed (and fsynced if ``fsync``) before ``write``
    returns when ``sync_every_s`` seconds have passed since the last sync; with the
    default 0 that is every message, each in its own chunk. Use a larger value for
    high-rate topics.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        resume: bool = False,
        metadata: Mapping[str, Any] | None = None,
        sync_every_s: float = 0.0,
        fsync: bool = True,
        chunk_size: int = _DEFAULT_CHUNK_SIZE,
        compression: str = "none",
        metadata_every: int = 100,
        metadata_interval_s: float = 5.0,
    ) -> None:
        self.path = Path(path)
        self.name = self.path.name
        self.sync_every_s = sync_every_s
        self.fsync = fsync
        self.metadata_every = metadata_every
        self.metadata_interval_s = metadata_interval_s
        self._previous: list[_FileStats] = []
        self._custom: dict[str, str] = {}
        self._previous_keys: set[tuple[float, float, float]] | None = None
        self._session_keys: set[tuple[float, float, float]] = set()
        self._closed = False
        self._mutex = threading.RLock()  # one writer may serve several executor threads
        self._open_bag(resume)
        self._custom.update({str(k): _custom_value(v) for k, v in (metadata or {}).items()})
        self.file_path = self.path / f"{self.name}_{self._next_index()}.mcap"
        self._stats = _FileStats(self.file_path)
        self._known_qos = {t.name: t.qos for t in _merge_topics(self._previous).values()}
        self._known_types = {t.name: t.type_name for t in _merge_topics(self._previous).values()}
        self._channels: dict[str, _Channel] = {}
        self._schema_ids: dict[str, int] = {}
        self._file: IO[bytes] = open(self.file_path, "xb")  # noqa: SIM115 - closed in close()
        _lock(self._file, self.file_path)
        self._writer = _McapWriter(
            self._file, chunk_size=chunk_size, compression=_compression(compression)
        )
        self._writer.start(profile="ros2", library=LIBRARY)
        if self._custom:
            self._writer.add_metadata(CUSTOM_DATA_RECORD, dict(self._custom))
        self._since_metadata = 0
        self._last_metadata = time.monotonic()
        self.flush()
        self._write_metadata()

    # -- opening ------------------------------------------------------------------------

    def _open_bag(self, resume: bool) -> None:
        if not self.path.exists():
            self.path.mkdir(parents=True)
            return
        if not resume:
            raise FileExistsError(f"bag {self.path} exists (pass resume=True to continue it)")
        if not self.path.is_dir():
            raise NotADirectoryError(f"{self.path} is not a bag directory")
        self._previous = [_repair_file(f)[1] for f in bag_files(self.path)]
        self._custom = _custom_data(self.path, self._previous)

    def _next_index(self) -> int:
        indices = [_file_index(f.path)[0] for f in self._previous]
        index = max((i for i in indices if i != _INT64_MAX), default=-1) + 1
        while (self.path / f"{self.name}_{index}.mcap").exists():
            index += 1
        return index

    # -- writing ------------------------------------------------------------------------

    def _channel(self, topic: str, type_name: str, qos: Mapping[str, Any] | None) -> _Channel:
        type_name = normalize_type(type_name)
        channel = self._channels.get(topic)
        if channel is None:
            channel = self._register(topic, type_name, qos)
        elif qos is not None and [dict(qos)] != channel.topic.qos:
            raise ValueError(f"topic {topic} was registered with QoS {channel.topic.qos}")
        if channel.topic.type_name != type_name:
            raise ValueError(f"topic {topic} has type {channel.topic.type_name}, not {type_name}")
        return channel

    def _register(self, topic: str, type_name: str, qos: Mapping[str, Any] | None) -> _Channel:
        known_type = self._known_types.get(topic)
        if known_type is not None and normalize_type(known_type) != type_name:
            raise ValueError(f"topic {topic} has type {known_type} in this bag, not {type_name}")
        profiles = [dict(qos)] if qos is not None else None
        known = self._known_qos.get(topic)
        if profiles is not None and known is not None and profiles != known:
            raise ValueError(f"topic {topic} already has QoS {known} in this bag")
        profiles = profiles or known or [dict(TOPIC_QOS.get(topic, DEFAULT_QOS))]
        text = schema_text(type_name)
        if type_name not in self._schema_ids:
            self._schema_ids[type_name] = self._writer.register_schema(
                type_name, "ros2msg", text.encode()
            )
        channel_id = self._writer.register_channel(
            topic,
            "cdr",
            self._schema_ids[type_name],
            {"offered_qos_profiles": _qos_string(profiles)},
        )
        stats = self._stats.topics.setdefault(topic, _TopicStats(topic, type_name, profiles))
        self._channels[topic] = _Channel(channel_id, stats, type_name, text)
        return self._channels[topic]

    def add_topic(
        self, topic: str, type_name: str, *, qos: Mapping[str, Any] | None = None
    ) -> None:
        """Declare a topic (and its offered QoS, see ``qos_profile``) before writing."""
        with self._mutex:
            self._check_open()
            self._channel(topic, type_name, qos)

    def write(
        self,
        topic: str,
        type_name: str,
        msg: Any,
        stamp_ns: int | None = None,
        *,
        qos: Mapping[str, Any] | None = None,
        flush: bool | None = None,
    ) -> None:
        """Encode ``msg`` (dict, nested dicts/lists/numpy arrays, or a message object)
        as ``type_name`` and write it at ``stamp_ns`` (default: now)."""
        with self._mutex:
            self._check_open()
            channel = self._channel(topic, type_name, qos)
            plain = to_plain(channel.schema_name, msg)
            data = _encoder(channel.schema_name, channel.schema_text)(plain)
            self._add(channel, data, stamp_ns, flush)
            self._note_gait(topic, plain)

    def write_raw(
        self,
        topic: str,
        type_name: str,
        data: bytes,
        stamp_ns: int | None = None,
        *,
        qos: Mapping[str, Any] | None = None,
        flush: bool | None = None,
    ) -> None:
        """Write already CDR-encoded bytes (e.g. from a ``raw=True`` subscription)."""
        with self._mutex:
            self._check_open()
            channel = self._channel(topic, type_name, qos)
            self._add(channel, bytes(data), stamp_ns, flush)
            if topic == GAIT_TOPIC:
                decoded = _decoder(channel.schema_name, channel.schema_text)(bytes(data))
                self._note_gait(topic, _to_dict(decoded))

    def _note_gait(self, topic: str, msg: Mapping[str, Any]) -> None:
        if topic == GAIT_TOPIC and msg.get("status") not in _default_redo():
            self._session_keys.add(_gait_key_of(msg))

    def write_gait(self, result: Mapping[str, Any], stamp_ns: int | None = None) -> None:
        """Write one GaitResult on GAIT_TOPIC: a nested GaitResult dict, or a flat
        record as ``flatten_gait`` returns (converted with ``gait_result_msg``)."""
        nested = isinstance(result.get("foot"), Mapping) or isinstance(
            result.get("params"), Mapping
        )
        stamp = time.time_ns() if stamp_ns is None else int(stamp_ns)
        msg = result if nested else gait_result_msg(result, stamp)
        self.write(GAIT_TOPIC, GAIT_TYPE, msg, stamp)

    def write_sweep_info(self, info: Mapping[str, Any], stamp_ns: int | None = None) -> None:
        """Record the sweep's grid and biped parameters as JSON on SWEEP_INFO_TOPIC."""
        text = json.dumps(info, default=_json_default, sort_keys=True)
        self.write(SWEEP_INFO_TOPIC, SWEEP_INFO_TYPE, {"data": text}, stamp_ns)

    def _add(
        self, channel: _Channel, data: bytes, stamp_ns: int | None, flush: bool | None
    ) -> None:
        stamp = time.time_ns() if stamp_ns is None else int(stamp_ns)
        self._writer.add_message(
            channel_id=channel.id,
            log_time=stamp,
            data=data,
            publish_time=stamp,
            sequence=channel.sequence,
        )
        channel.sequence += 1
        self._stats.add(channel.topic, stamp)
        due = time.monotonic() - self._last_sync >= self.sync_every_s
        if flush or (flush is None and due):
            self.flush()
        self._since_metadata += 1
        if (
            self._since_metadata >= self.metadata_every
            or time.monotonic() - self._last_metadata >= self.metadata_interval_s
        ):
            self._write_metadata()

    def flush(self) -> None:
        """End the chunk in progress and push it to the file (and to disk if ``fsync``)."""
        with self._mutex:
            self._check_open()
            self._writer.flush()
            if self.fsync:
                os.fsync(self._file.fileno())
            self._last_sync = time.monotonic()

    def _write_metadata(self) -> None:
        _write_metadata(self.path, [*self._previous, self._stats], self._custom)
        self._since_metadata = 0
        self._last_metadata = time.monotonic()

    # -- queries and closing ------------------------------------------------------------

    @property
    def message_count(self) -> int:
        """Messages in the whole bag, earlier files included."""
        return sum(f.count for f in self._previous) + self._stats.count

    def existing_keys(self) -> set[tuple[float, float, float]]:
        """``gait_key``s of GaitResults already in the bag, this session's included
        (cancelled ones excluded), so a sweep can skip them."""
        with self._mutex:
            if self._previous_keys is None:
                redo = _default_redo()
                self._previous_keys = {
                    _gait_key_of(m.msg)
                    for f in self._previous
                    for m in _read_file(f.path, {GAIT_TOPIC}, True)
                    if m.msg.get("status") not in redo
                }
            return self._previous_keys | self._session_keys

    def _check_open(self) -> None:
        if self._closed:
            raise ValueError(f"BagWriter for {self.path} is closed")

    def close(self) -> None:
        """Finish the MCAP file (summary, footer) and write the final metadata.yaml."""
        with self._mutex:
            if self._closed:
                return
            files = [*self._previous, self._stats]
            document = _metadata_document(files, _merge_topics(files), self._custom)
            # rosbag2's own MCAP plugin stores the same document in each file it closes
            serialized = _dump_yaml(document["rosbag2_bagfile_information"])
            self._writer.add_metadata("rosbag2", {"serialized_metadata": serialized})
            self._writer.finish()
            self._file.flush()
            os.fsync(self._file.fileno())
            self._file.close()  # releases the flock
            self._closed = True
            self._write_metadata()

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _custom_value(value: Any) -> str:
    return value if isinstance(value, str) else json.dumps(value, default=_json_default)


_COMPRESSIONS = {
    "none": CompressionType.NONE,
    "zstd": CompressionType.ZSTD,
    "lz4": CompressionType.LZ4,
}


def _compression(name: str) -> CompressionType:
    if name not in _COMPRESSIONS:
        raise ValueError(f"compression must be none, zstd or lz4, not {name!r}")
    return _COMPRESSIONS[name]
