"""Error types of hev_msgs_py: one base class, one subclass per concern (rosbags style).

Every message names the offending field, topic or path and says how to fix it.
"""
from __future__ import annotations

__all__ = ["HevMsgsError", "ConversionError", "ParamError", "BagError", "BagExistsError",
           "BagFormatError"]


class HevMsgsError(Exception):
    """Base class of every error raised by hev_msgs_py."""


class ConversionError(HevMsgsError, ValueError):
    """A message or dataclass value is missing, non-finite or out of range (names the field)."""


class ParamError(HevMsgsError, ValueError):
    """A ROS parameter spec or value is invalid (names the parameter)."""


class BagError(HevMsgsError):
    """A bag cannot be written or read (names the path)."""


class BagExistsError(BagError, FileExistsError):
    """The target bag path exists already; bags are never overwritten."""


class BagFormatError(BagError, ValueError):
    """A bag option (storage, version, topic, type) is unsupported or inconsistent."""
