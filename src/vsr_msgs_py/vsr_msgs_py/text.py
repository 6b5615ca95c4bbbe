"""Figures from the wire as text for a person: whatever a message holds, the text is short."""
import math
from datetime import timedelta

NONE = "-"                   # a figure that does not exist yet (NaN on the wire) or cannot be one
LINE_PERIOD = 30.0           # seconds between unchanged progress lines when the output is not a terminal


def seconds(value: float) -> str:
    """A duration from the wire as [D days, ]H:MM:SS, or - if it cannot be one (NaN,
    infinite, negative or beyond a thousand years)."""
    if not math.isfinite(value) or not 0 <= value < 3e10:
        return NONE
    return str(timedelta(seconds=round(value)))


def figure(value: float) -> str:
    """A q or another figure from the wire with 3 decimals, or - if it is NaN or infinite."""
    return f"{value:.3f}" if math.isfinite(value) else NONE


def plural(count: int, noun: str) -> str:
    """'1 worker', '2 workers'."""
    return f"{count} {noun}{'' if count == 1 else 's'}"
