"""Command-line argument types shared by the commands (argparse ``type=`` functions)."""
from __future__ import annotations

import argparse
import math


def positive(text: str) -> float:
    """A finite positive number."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"{text} must be finite and positive")
    return value


def step_argument(text: str):
    """A step in s, or "ac"."""
    if text == "ac":
        return text
    try:
        float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is neither a step in s nor 'ac'") from None
    return positive(text)
