"""Disturbance statistics for the replay summary: per flight mode and over the whole log.

Samples are kept packed (three float arrays, an armed flag and a mode index: 27 bytes each),
so the statistics of a long log cost little memory.
"""

from __future__ import annotations

from array import array
from typing import Any

import numpy as np

from eso_offboard.core.vec3 import Vec3


def _r(x: float) -> float:
    return round(float(x), 6)


def _block(sig: np.ndarray, mass_kg: float) -> dict[str, Any]:
    norm = np.sqrt((sig * sig).sum(axis=1))
    mean = sig.mean(axis=0)
    return {
        "samples": int(sig.shape[0]),
        "mean_sigma_m_s2": [_r(v) for v in mean],
        "std_sigma_m_s2": [_r(v) for v in sig.std(axis=0)],
        "rms_sigma_m_s2": [_r(v) for v in np.sqrt((sig * sig).mean(axis=0))],
        "mean_force_N": [_r(mass_kg * v) for v in mean],
        "p95_norm_sigma_m_s2": _r(np.percentile(norm, 95)),
        "max_norm_sigma_m_s2": _r(norm.max()),
    }


class DisturbanceStats:
    """Collects (mode label, armed, sigma^) of the samples past the warm-up."""

    def __init__(self) -> None:
        self.sig = (array("d"), array("d"), array("d"))
        self.armed = array("b")
        self.mode = array("H")
        self.labels: dict[str, int] = {}

    def add(self, mode_label: str, armed: bool, sigma: Vec3) -> None:
        x, y, z = self.sig
        x.append(sigma[0])
        y.append(sigma[1])
        z.append(sigma[2])
        self.armed.append(armed)
        idx = self.labels.get(mode_label)
        if idx is None:
            idx = self.labels[mode_label] = len(self.labels)
        self.mode.append(idx)

    def summary(self, mass_kg: float, warmup_s: float) -> dict[str, Any]:
        """``all``: every sample; ``armed``: only while armed (on the ground and disarmed the
        ground reaction reads as a disturbance of about ``-g`` on z); ``by_mode``: sorted by name.
        ``mean_force_N`` is ``mass_kg`` times the mean acceleration."""
        out: dict[str, Any] = {"warmup_s": warmup_s, "axes": "NED", "all": None, "armed": None, "by_mode": {}}
        if not self.armed:
            return out
        sig = np.column_stack([np.frombuffer(a, dtype=float) for a in self.sig])
        out["all"] = _block(sig, mass_kg)
        armed = np.frombuffer(self.armed, dtype=np.int8).astype(bool)
        if armed.any():
            out["armed"] = _block(sig[armed], mass_kg)
        mode = np.frombuffer(self.mode, dtype=np.uint16)
        for label in sorted(self.labels):
            out["by_mode"][label] = _block(sig[mode == self.labels[label]], mass_kg)
        return out


def disturbance_stats(rows: list[tuple[str, bool, Vec3]], mass_kg: float, warmup_s: float) -> dict[str, Any]:
    """The same statistics over ``(mode label, armed, sigma^)`` rows."""
    st = DisturbanceStats()
    for label, armed, sig in rows:
        st.add(label, armed, sig)
    return st.summary(mass_kg, warmup_s)
