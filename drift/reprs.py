"""Short representations of results: what a result is, not its arrays.

:func:`short_repr` is the ``__repr__`` of the dataclasses a user prints (a closed loop's trace, a design, a DMDc
model, ...): scalars as they are, an array by its shape, a nested result by its class, a long text or sequence by its
length.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

__all__ = ["short_repr", "short_value"]

_TEXT = 60
"""Longest text or repr shown in full (characters)."""


def short_value(value: Any) -> str:
    """One field's value in a :func:`short_repr`: an array as ``array(shape)``, a float to 6 significant digits.

    Parameters
    ----------
    value : object
    """
    if isinstance(value, np.ndarray):
        return f"array{value.shape}"
    if isinstance(value, (bool, np.bool_, int, np.integer)) or value is None:
        return repr(value.item() if isinstance(value, np.generic) else value)
    if isinstance(value, (float, np.floating)):
        return f"{float(value):.6g}"
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return f"{type(value).__name__}(...)"
    if isinstance(value, (list, tuple)) and len(value) > 4:
        return f"[{len(value)} items]"
    text = repr(value)
    return text if len(text) <= _TEXT else f"{type(value).__name__}({len(text)} characters)"


def short_repr(obj: Any) -> str:
    """``Class(field=value, ...)`` over the dataclass fields of ``obj`` shown in its repr, each by :func:`short_value`.

    Parameters
    ----------
    obj : dataclass instance
    """
    fields = (f for f in dataclasses.fields(obj) if f.repr)
    return f"{type(obj).__name__}({', '.join(f'{f.name}={short_value(getattr(obj, f.name))}' for f in fields)})"
