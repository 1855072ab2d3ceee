"""3-vectors as plain float tuples.

The control tick runs on tuples of floats rather than numpy arrays: for 3 components the
per-call overhead of numpy dominates (a whole control tick takes a few microseconds).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]  # (w, x, y, z)

ZERO3: Vec3 = (0.0, 0.0, 0.0)


def as_vec3(v: Sequence[float], name: str, finite: bool = True) -> Vec3:
    """``v`` as a float 3-tuple; ``ValueError`` naming ``name`` on a wrong length or, with
    ``finite``, a NaN/inf component. For API boundaries, not for the per-tick hot path."""
    if len(v) != 3:
        raise ValueError(f"{name}: expected 3 components, got {len(v)}")
    out = (float(v[0]), float(v[1]), float(v[2]))
    if finite and not all(math.isfinite(c) for c in out):
        raise ValueError(f"{name}: expected finite components, got {out!r}")
    return out
