"""Argument types of the command lines: finite numbers and integers within bounds, refused with a message naming the
value (``argparse`` then exits with status 2)."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable

__all__ = ["bounded"]


def bounded(
    low: float | None = None,
    high: float | None = None,
    *,
    integer: bool = False,
    low_open: bool = False,
    why: str = "",
) -> Callable[[str], float]:
    """An ``argparse`` ``type``: the text as a finite number (an ``int`` if ``integer``) in [low, high].

    Parameters
    ----------
    low, high : float, optional
        Bounds (inclusive); None: unbounded on that side. Default: None.
    integer : bool, default False
        Accept only integers (decimal digits).
    low_open : bool, default False
        Exclude ``low`` itself: (low, high].
    why : str, default ""
        The reason for the bounds, added to the message.

    Raises :class:`ValueError` if ``low`` > ``high``. The returned function raises :class:`argparse.ArgumentTypeError`.
    """
    if low is not None and high is not None and low > high:
        raise ValueError(f"low must be <= high, got {low!r} > {high!r}")
    kind = "an integer" if integer else "a finite number"
    if low is not None and high is not None:
        where = f" in {'(' if low_open else '['}{low:g}, {high:g}]"
    elif low is not None:
        where = f" {'>' if low_open else '>='} {low:g}"
    else:
        where = "" if high is None else f" <= {high:g}"
    expected = f"expected {kind}{where}{f' ({why})' if why else ''}"

    def parse(text: str) -> float:
        try:
            value = int(text) if integer else float(text)
        except ValueError:
            value = math.nan
        below = low is not None and (value <= low if low_open else value < low)
        if not math.isfinite(value) or below or (high is not None and value > high):
            raise argparse.ArgumentTypeError(f"{expected}, got {text!r}")
        return value

    return parse
