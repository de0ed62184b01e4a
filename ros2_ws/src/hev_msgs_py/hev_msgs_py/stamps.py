"""Header helpers shared by the conversions: sim-time stamps, the step index, value checks.

``header.stamp`` holds the sim time ``t_s`` (int nanoseconds on the wire); ``header.frame_id``
holds the step index in decimal (see :mod:`hev_msgs_py.topics`). Pure functions, no ROS context.
"""
from __future__ import annotations

import math
from typing import Any, Iterable

from .errors import ConversionError

__all__ = ["NS_PER_S", "STAMP_SEC_MAX", "cdr_frame_id",
           "ns_from_t_s", "t_s_from_ns", "set_header", "step_of", "t_s_of",
           "stamp_ns_of", "check_finite", "check_step"]

NS_PER_S = 1_000_000_000
"""Nanoseconds per second."""


STAMP_SEC_MAX = 2**31 - 1
"""Latest time a ``builtin_interfaces/Time`` holds (its ``sec`` is an int32), s."""


def ns_from_t_s(t_s: float, field_name: str = "t_s") -> int:
    """Sim time [s] → int nanoseconds (rounded); rejects NaN/inf, negative times and times
    beyond :data:`STAMP_SEC_MAX` (1e308 s overflowed ``round`` and a stamp's int32 ``sec``)."""
    if not math.isfinite(t_s) or not 0.0 <= t_s <= STAMP_SEC_MAX:
        raise ConversionError(f"{field_name} = {t_s!r}; sim time must be finite and in "
                              f"[0, {STAMP_SEC_MAX}] s")
    return round(t_s * NS_PER_S)


def t_s_from_ns(t_ns: int) -> float:
    """Int nanoseconds → seconds."""
    return t_ns / NS_PER_S


def set_header(header: Any, step: int, t_s: float) -> None:
    """Write sim time ``t_s`` [s] and the step index into a ``std_msgs/Header``."""
    sec, nsec = divmod(ns_from_t_s(t_s), NS_PER_S)
    header.stamp.sec, header.stamp.nanosec = sec, nsec
    header.frame_id = str(step)


def stamp_ns_of(header: Any) -> int:
    """The header stamp as int nanoseconds."""
    return header.stamp.sec * NS_PER_S + header.stamp.nanosec


def t_s_of(header: Any) -> float:
    """The header stamp in seconds."""
    return header.stamp.sec + header.stamp.nanosec / NS_PER_S


def step_of(header: Any) -> int:
    """The step index carried in ``header.frame_id``.

    Raises:
        ConversionError: when the frame id is not a decimal integer ≥ 0 in ASCII digits of
            at most :data:`hev_msgs_py.bounds.STEP_DIGITS_MAX` digits.
    """
    from .bounds import check_step_text
    return check_step_text(header.frame_id)


def check_step(step: Any) -> None:
    """Reject a step index that is not an int ≥ 0."""
    if isinstance(step, bool) or not isinstance(step, int) or step < 0:
        raise ConversionError(f"step = {step!r}; give an int ≥ 0")


def check_finite(obj: Any, names: Iterable[str]) -> None:
    """Reject NaN/inf (or non-numbers) in the named attributes of ``obj``."""
    for name in names:
        value = getattr(obj, name)
        try:
            ok = math.isfinite(value)
        except TypeError:
            ok = False
        if not ok:
            raise ConversionError(f"{type(obj).__name__}.{name} = {value!r} is not a finite "
                                  "number; drop or clamp the value before publishing")


_CDR_ENDIAN = {b"\x00\x00": "big", b"\x00\x01": "little"}
"""CDR encapsulation ids (plain CDR; rclpy writes little-endian) → byte order."""
FRAME_ID_OFFSET = 12
"""Byte offset of ``header.frame_id``'s length in a serialized stamped message: 4 bytes of CDR
encapsulation, then ``header.stamp`` (int32 sec, uint32 nanosec)."""


def cdr_frame_id(data: bytes, max_chars: int = 64) -> str:
    """``header.frame_id`` read from a serialized (CDR) message whose first field is a Header.

    A cheap look at the step index before deserializing: taking a TwistStamped typed cost ~500 µs
    against ~60 µs raw on the loaded 2-core machine, so a junk flood is refused ~3× cheaper
    (with the check and count) this way.

    Raises:
        ConversionError: not CDR, truncated, or a frame id longer than ``max_chars``.
    """
    order = _CDR_ENDIAN.get(bytes(data[:2]))
    if order is None or len(data) < FRAME_ID_OFFSET + 4:
        raise ConversionError("serialized message is not CDR with a std_msgs/Header first")
    size = int.from_bytes(data[FRAME_ID_OFFSET:FRAME_ID_OFFSET + 4], order)
    if size < 1 or size - 1 > max_chars or len(data) < FRAME_ID_OFFSET + 4 + size:
        raise ConversionError(f"header.frame_id of {size - 1} bytes; a step index has at most "
                              f"{max_chars}")
    raw = bytes(data[FRAME_ID_OFFSET + 4:FRAME_ID_OFFSET + 3 + size])
    return raw.decode("utf-8", "replace")
