"""argparse value types shared by the finger-sim commands; a bad value is reported as
`found '<text>'; expected ...` like every other input error."""
from __future__ import annotations

import argparse
import math


def positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        v = 0
    if v < 1:
        raise argparse.ArgumentTypeError(f"found {text!r}; expected a whole number >= 1")
    return v


def positive_float(text: str, expected: str = "a positive number") -> float:
    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if not 0 < v < math.inf:
        raise argparse.ArgumentTypeError(f"found {text!r}; expected {expected}")
    return v


def positive_seconds(text: str) -> float:
    return positive_float(text, "a positive number of seconds")
