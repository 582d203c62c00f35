"""The one check of a 1-D array of finite numbers at the Python edge, shared
by the signal functions (driveby.mfcc, di, ...) and driveby.stats; each
caller words the shape and finiteness parts of its message for its users."""
from __future__ import annotations

from typing import Any

import numpy as np


def finite_1d(func: str, name: str, value: Any, *, shape_text: str, finite_text: str, unit: str,
              advice: str = "") -> np.ndarray:
    """``value`` as a contiguous float64 1-D array, or TypeError / ValueError
    naming ``func()``, the argument and the first bad element."""
    a = np.asarray(value)
    if a.dtype == object or a.dtype.kind not in "biuf":
        raise TypeError(f"{func}(): {name} must be an array of numbers (got dtype {a.dtype})")
    if a.ndim != 1:
        raise ValueError(f"{func}(): {name} must be {shape_text} (got shape {a.shape})")
    a = np.ascontiguousarray(a, dtype=np.float64)
    bad = np.flatnonzero(~np.isfinite(a))
    if bad.size:
        i = int(bad[0])
        raise ValueError(f"{func}(): {name}[{i}] is {a[i]}: {finite_text} ({bad.size} such {unit}){advice}")
    return a
