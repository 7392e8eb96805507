"""Instants as the API takes them: RFC 3339 text or epoch seconds, always returned as epoch seconds (float)."""

from __future__ import annotations

import math
from datetime import datetime, timezone
from typing import Any

from .errors import InvalidTimeError

# Earlier than 1970 or later than 2200 is a unit mistake (ms for s) or a typo, not a time of this twin.
MAX_EPOCH_S = 7.3e9


def parse_time(value: Any, what: str = "time") -> float:
    """Epoch seconds from a number, a numeric string or an RFC 3339 timestamp (zone required)."""
    if isinstance(value, bool) or value is None:
        raise InvalidTimeError(f"{what} must be RFC 3339 or epoch seconds, not {value!r}")
    if isinstance(value, str):
        text = value.strip()
        try:
            t = float(text)
        except ValueError:
            t = _rfc3339(text, what)
    elif isinstance(value, (int, float)):
        t = float(value)
    else:
        raise InvalidTimeError(f"{what} must be RFC 3339 or epoch seconds, not {value!r}")
    if not math.isfinite(t) or not 0.0 <= t <= MAX_EPOCH_S:
        raise InvalidTimeError(f"{what} = {value!r} is not an epoch time in seconds within 1970-2200")
    return t


def _rfc3339(text: str, what: str) -> float:
    try:
        dt = datetime.fromisoformat(text.replace("Z", "+00:00").replace("z", "+00:00"))
    except ValueError:
        raise InvalidTimeError(f"{what} {text!r} is neither RFC 3339 (e.g. 2026-12-15T20:30:00Z) "
                               "nor epoch seconds") from None
    if dt.tzinfo is None:
        raise InvalidTimeError(f"{what} {text!r} has no time zone; add Z or an offset such as +01:00")
    return dt.timestamp()


def rfc3339(t: float) -> str:
    """An epoch time as RFC 3339 UTC with microseconds."""
    return datetime.fromtimestamp(t, tz=timezone.utc).isoformat().replace("+00:00", "Z")
