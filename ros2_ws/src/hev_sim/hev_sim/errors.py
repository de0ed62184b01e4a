"""The error base of hev_sim (a leaf module): every error hev_sim raises on bad input derives from
:class:`HevSimError`, itself a ``ValueError`` so existing ``except ValueError`` handlers still work."""
from __future__ import annotations


class HevSimError(ValueError):
    """Bad input to hev_sim (a config, cycle, map or reference); the message names the fix."""
