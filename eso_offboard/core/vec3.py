"""3-vectors as plain float tuples.

The control tick runs on tuples of floats rather than numpy arrays: for 3 components the
per-call overhead of numpy dominates (QUALITY.md S1 wants a tick under 10 us).
"""

from __future__ import annotations

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]  # (w, x, y, z)

ZERO3: Vec3 = (0.0, 0.0, 0.0)
