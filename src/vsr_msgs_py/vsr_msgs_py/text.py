"""Figures from the wire as text for a person: whatever a message holds, the text is short."""
import math
from datetime import timedelta


def seconds(value: float) -> str:
    """A duration from the wire as [D days, ]H:MM:SS, or ? if it cannot be one (NaN,
    infinite, negative or beyond a thousand years)."""
    if not math.isfinite(value) or not 0 <= value < 3e10:
        return "?"
    return str(timedelta(seconds=round(value)))
