"""Physical bounds of every value on the hev topics, and the pure checks that apply them.

No ROS, no message types: the nodes' boundary layer (:mod:`hev_msgs_py.validation`) and the
cores (the agent clips its actor's inputs with :func:`clip_state`) share these. The defaults are
deliberately loose envelopes; a node builds the real ones from its vehicle parameters
(``hev_sim.nodes.message_bounds.message_bounds(prius())``), so a value a correct publisher can produce
always passes and anything else is named.

A value outside its bounds is *clamped* when the nearest bound is a sound substitute (a
reference speed above the vehicle's top speed, an engine command above its rating) and
*rejected* when no substitute is sound (NaN, an SoC of 3, a negative fuel mass).
"""
from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

from .errors import ConversionError

__all__ = ["Bounds", "STEP_DIGITS_MAX", "JSON_DEPTH_MAX", "check_step_text", "clamp",
           "clip_state", "check_range", "check_int", "check_positive", "safe_text", "safe_json"]

STEP_DIGITS_MAX = 15
"""Longest decimal step index accepted in ``header.frame_id`` (10¹⁵ steps: far beyond any
episode, well inside float64's exact integers and Python's int-conversion limit)."""
JSON_DEPTH_MAX = 8
"""Deepest nesting of objects / lists accepted in an episode event's ``info`` (the graph's own
events nest 2 levels: ``info.commands``, ``info.wall``)."""


@dataclass(frozen=True)
class Bounds:
    """Envelope of the values on the hev topics (defaults: loose; see module docstring)."""

    speed_max_mps: float = 100.0
    """Highest vehicle / reference speed, m/s (vehicle: MG2's top speed through the gearing)."""
    accel_max_mps2: float = 20.0
    """Largest |acceleration|, m/s² (vehicle: tyre-road friction limit μ·g)."""
    power_eng_max_w: float = 1e6
    """Highest engine power command / applied power, W (vehicle: the engine rating)."""
    power_batt_max_w: float = 1e6
    """Largest |battery terminal power| in an energy report, W."""
    voltage_max_v: float = 5e3
    """Highest battery terminal voltage, V."""
    current_max_a: float = 5e3
    """Largest |battery current|, A."""
    fuel_rate_max_g_s: float = 100.0
    """Highest engine fuel rate, g/s."""
    n_steps_max: int = 10_000_000
    """Most steps of one episode (a start event announcing more is rejected)."""
    dt_s_min: float = 1e-3
    """Shortest step an episode may announce, s."""
    dt_s_max: float = 60.0
    """Longest step an episode may announce, s."""
    t_s_max: float = 1e10
    """Latest sim time, s (~317 years; an event or stamp beyond is forged or corrupt)."""
    text_max_chars: int = 256
    """Longest cycle name / source / key in an episode event."""
    event_max_bytes: int = 65_536
    """Largest ``episode/events`` JSON document, bytes."""
    record_max_values: int = 256
    """Most values in a ``vehicle/step`` record or keys in a DiagnosticArray status."""

    def __post_init__(self) -> None:
        for name in ("speed_max_mps", "accel_max_mps2", "power_eng_max_w", "power_batt_max_w",
                     "voltage_max_v", "current_max_a", "fuel_rate_max_g_s", "dt_s_min",
                     "dt_s_max", "t_s_max"):
            check_positive(f"Bounds.{name}", getattr(self, name))
        if not self.dt_s_min <= self.dt_s_max:
            raise ConversionError(f"Bounds.dt_s_min {self.dt_s_min} > dt_s_max {self.dt_s_max}")


def check_step_text(text: object, where: str = "header.frame_id",
                    limit: int | None = None) -> int:
    """The step index in ``text`` (ASCII decimal digits only), or ConversionError.

    ``str.isdigit`` accepts "²" and ``int`` refuses it; more than :data:`STEP_DIGITS_MAX` digits
    would hit Python's int-conversion limit: both are refused here, with the reason.
    """
    if not isinstance(text, str) or not text or not text.isascii() or not text.isdecimal():
        shown = text[:40] if isinstance(text, str) else text
        raise ConversionError(f"{where} = {shown!r}; hev topics carry the step index there as a "
                              "decimal integer ≥ 0 (ASCII digits)")
    if len(text) > STEP_DIGITS_MAX:
        raise ConversionError(f"{where} has {len(text)} digits; a step index has at most "
                              f"{STEP_DIGITS_MAX}")
    step = int(text)
    if limit is not None and step >= limit:
        raise ConversionError(f"{where} = {step} is beyond the bound {limit - 1}")
    return step


def clamp(value: float, low: float, high: float) -> tuple[float, bool]:
    """``(value moved into [low, high], moved?)`` for a finite ``value``."""
    if value < low:
        return low, True
    if value > high:
        return high, True
    return value, False


def check_range(where: str, value: object, low: float, high: float) -> float:
    """``value`` as a float if it is a finite real number in [low, high], else ConversionError."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConversionError(f"{where} = {str(value)[:40]!r} is not a number")
    try:
        out = float(value)
    except OverflowError:
        raise ConversionError(f"{where} is too large for a float") from None
    if not math.isfinite(out) or not low <= out <= high:
        raise ConversionError(f"{where} = {out!r} is outside [{low}, {high}]")
    return out


def check_positive(where: str, value: object, error: type[Exception] = ConversionError,
                   unit: str = "") -> float:
    """``value`` as a float if it is a finite real number > 0, else ``error`` naming ``where``.

    Args:
        where: the field, as the message should name it (e.g. ``Bounds.dt_s_min``).
        value: the value to check.
        error: the exception type raised (a package's own, e.g. hev_sim's CycleError).
        unit: the unit, for the message (e.g. ``"s"``).
    """
    if (isinstance(value, bool) or not isinstance(value, numbers.Real)
            or not math.isfinite(value) or not value > 0):
        raise error(f"{where} = {value!r}; give a finite number > 0" + (f" ({unit})" if unit else ""))
    return float(value)


def check_int(where: str, value: object, low: int, high: int) -> int:
    """``value`` if it is an int (not a bool) in [low, high], else ConversionError."""
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ConversionError(f"{where} = {str(value)[:40]!r}; give an integer in "
                              f"[{low}, {high}]")
    return value


def clip_state(bounds: Bounds, soc: float, speed_mps: float,
               accel_mps2: float) -> tuple[float, float, float, bool]:
    """(SoC, speed, acceleration) clipped to [0, 1] × [0, v_max] × [−a_max, a_max].

    Returns the three values and whether any moved. Inputs must be finite (the caller handles
    NaN/inf); this keeps an actor inside the state space its weights were trained on.
    """
    soc_c, m0 = clamp(soc, 0.0, 1.0)
    v_c, m1 = clamp(speed_mps, 0.0, bounds.speed_max_mps)
    a_c, m2 = clamp(accel_mps2, -bounds.accel_max_mps2, bounds.accel_max_mps2)
    return soc_c, v_c, a_c, m0 or m1 or m2


def safe_text(text: str, max_chars: int = 256) -> str:
    """``text`` made safe for every consumer (logger, UTF-8 serialisation, JSON), at most
    ``max_chars`` characters.

    JSON's ``"\\ud800"`` escape decodes to a lone surrogate that no UTF-8 encoder accepts: the
    rcutils logger and the CDR serialiser raised on it (a latched event killed ems_agent at every
    restart). Lone surrogates and NUL (which C strings truncate at) become U+FFFD; a longer text is
    cut, with ``…`` as its last character.
    """
    out = text.encode("utf-16", "surrogatepass").decode("utf-16", "replace")
    out = out.replace("\x00", "\ufffd")
    if len(out) > max_chars:
        out = out[:max(max_chars - 1, 0)] + "…"
    return out


def safe_json(value: object, where: str, key_max_chars: int = 256, depth: int = 0) -> object:
    """A JSON value (from ``json.loads``) with every string and key made :func:`safe_text`.

    String values are cleaned, not cut (the document's size is bounded before parsing).

    Raises:
        ConversionError: nesting deeper than :data:`JSON_DEPTH_MAX`, or a key longer than
            ``key_max_chars`` (a key is a name; a cut one could silently merge with another).
    """
    if depth > JSON_DEPTH_MAX:
        raise ConversionError(f"{where} nests deeper than {JSON_DEPTH_MAX} levels")
    if isinstance(value, str):
        return safe_text(value, len(value))
    if isinstance(value, list):
        return [safe_json(v, where, key_max_chars, depth + 1) for v in value]
    if isinstance(value, dict):
        out = {}
        for key, item in value.items():
            if len(key) > key_max_chars:
                raise ConversionError(f"{where} has a key of {len(key)} chars; the bound is "
                                      f"{key_max_chars}")
            name = safe_text(key, key_max_chars)
            out[name] = safe_json(item, f"{where}.{safe_text(key, 40)}", key_max_chars, depth + 1)
        return out
    return value
