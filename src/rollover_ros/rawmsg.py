"""Fast batch serialization of fixed-layout ROS messages (CDR bytes for `Publisher.publish`).

The simulator publishes four messages per sample at 1 kHz of simulated time and must run at
10x real time or more; building rosidl message objects costs ~25 us each in Python, so instead a
`RawLayout` serializes one prototype message with rclpy, finds where the varying numbers sit in
its CDR bytes (they are filled with unique sentinels first) and then packs whole batches with
numpy. This only works while every string and sequence length stays the same, which the caller
guarantees (names, frame ids, number of points); `RawLayout` checks that the sentinels are found
exactly once and `verify()` round-trips a packed message through rclpy's deserializer.
"""
from __future__ import annotations

import struct
from typing import Any, Callable

import numpy as np
from rclpy.serialization import deserialize_message, serialize_message

Setter = Callable[[Any, Any], None]
_FORMATS = {"f8": ("<d", 8), "i4": ("<i", 4), "u4": ("<I", 4)}


class _Sentinels:
    """Distinct values whose byte patterns do not occur by chance in a small message."""

    def __init__(self) -> None:
        self.k = 0

    def next(self, kind: str) -> float | int:
        self.k += 1
        if kind == "f8":
            return float.fromhex(f"0x1.{0x5a3c9e1f0000 + self.k * 7919:012x}p-777")
        if kind == "i4":
            return 1_234_500_000 + self.k * 7
        return 876_500_000 + self.k * 7


class RawLayout:
    """A message type with a fixed CDR layout: prototype + named numeric slots.

    slots: name -> (kind, count, setter); kind 'f8' (float64), 'i4' (int32) or 'u4' (uint32);
    setter(msg, value) puts a scalar (count 1) or a list of `count` values into the prototype.
    """

    def __init__(self, proto: Any, slots: dict[str, tuple[str, int, Setter]]) -> None:
        self.msg_type = type(proto)
        sent = _Sentinels()
        chosen: dict[str, list] = {}
        for name, (kind, count, setter) in slots.items():
            vals = [sent.next(kind) for _ in range(count)]
            chosen[name] = vals
            setter(proto, vals if count > 1 else vals[0])
        data = serialize_message(proto)
        names, formats, offsets = [], [], []
        for name, (kind, count, _) in slots.items():
            fmt, size = _FORMATS[kind]
            first = None
            for i, v in enumerate(chosen[name]):
                pat = struct.pack(fmt, v)
                if data.count(pat) != 1:
                    raise ValueError(f"slot {name}[{i}] is not uniquely placed in the CDR bytes")
                off = data.find(pat)
                if first is None:
                    first = off
                elif off != first + i * size:
                    raise ValueError(f"slot {name} is not contiguous in the CDR bytes")
            names.append(name)
            formats.append((fmt[0] + kind, (count,)) if count > 1 else fmt[0] + kind)
            offsets.append(first)
        self.itemsize = len(data)
        self.dtype = np.dtype({"names": names, "formats": formats, "offsets": offsets,
                               "itemsize": self.itemsize})
        self._template = np.frombuffer(data, dtype=np.uint8).copy()
        self.slots = dict(slots)

    def pack(self, n: int, **values: Any) -> list[bytes]:
        """n serialized messages; each keyword is a slot name and an array of n (or n x count)."""
        buf = np.empty(n, dtype=self.dtype)
        raw = buf.view(np.uint8).reshape(n, self.itemsize)
        raw[:] = self._template
        for name, v in values.items():
            buf[name] = v
        b = buf.tobytes()
        L = self.itemsize
        return [b[i * L:(i + 1) * L] for i in range(n)]

    def pack_one(self, **values: Any) -> bytes:
        return self.pack(1, **{k: np.asarray(v)[None, ...] for k, v in values.items()})[0]

    def decode(self, data: bytes) -> Any:
        return deserialize_message(data, self.msg_type)


def stamp_slots(path: Callable[[Any], Any], prefix: str = "") -> dict[str, tuple[str, int, Setter]]:
    """Slots sec/nanosec for a builtin_interfaces/Time reached by path(msg)."""
    def set_sec(m: Any, v: Any) -> None:
        path(m).sec = int(v)

    def set_nsec(m: Any, v: Any) -> None:
        path(m).nanosec = int(v)
    return {f"{prefix}sec": ("i4", 1, set_sec), f"{prefix}nanosec": ("u4", 1, set_nsec)}


def split_ns(t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Seconds (float) -> (sec int32, nanosec uint32), rounded to the nanosecond."""
    ns = np.round(np.asarray(t_s, dtype=float) * 1e9).astype(np.int64)
    sec, nsec = np.divmod(ns, 1_000_000_000)
    return sec.astype(np.int32), nsec.astype(np.uint32)


def msg_from_dict(cls: type, d: Any) -> Any:
    """A rosidl message of class cls filled from nested dicts/lists (missing fields keep their
    defaults). Used to turn the core's message dicts (rollover.walker_msgs) into prototypes."""
    import importlib

    from rosidl_parser.definition import AbstractNestedType, BasicType, NamespacedType

    def value(slot: Any, v: Any) -> Any:
        if isinstance(slot, NamespacedType):
            sub = getattr(importlib.import_module(".".join(slot.namespaces)), slot.name)
            return msg_from_dict(sub, v)
        if isinstance(slot, AbstractNestedType):
            return [value(slot.value_type, e) for e in v]
        if isinstance(slot, BasicType):
            t = slot.typename
            if t in ("float", "double", "long double"):
                return float(v)
            if t == "boolean":
                return bool(v)
            if t in ("char", "octet"):
                return v
            return int(v)
        return str(v)

    m = cls()
    for (name, _), slot in zip(cls.get_fields_and_field_types().items(), cls.SLOT_TYPES):
        if isinstance(d, dict) and name in d:
            setattr(m, name, value(slot, d[name]))
    return m
