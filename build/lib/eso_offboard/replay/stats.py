"""Disturbance statistics for the replay summary: per flight mode and over the whole log."""

from __future__ import annotations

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
        "mean_force_n": [_r(mass_kg * v) for v in mean],
        "p95_norm_sigma_m_s2": _r(np.percentile(norm, 95)),
        "max_norm_sigma_m_s2": _r(norm.max()),
    }


def disturbance_stats(rows: list[tuple[str, bool, Vec3]], mass_kg: float, warmup_s: float) -> dict[str, Any]:
    """``rows``: (mode label, armed, sigma^) of the samples past the warm-up.

    ``all``: every such sample; ``armed``: only while armed (on the ground and disarmed the
    ground reaction reads as a disturbance of about ``-g`` on z); ``by_mode``: sorted by name.
    """
    out: dict[str, Any] = {"warmup_s": warmup_s, "axes": "NED", "all": None, "armed": None, "by_mode": {}}
    if not rows:
        return out
    sig = np.array([s for _, _, s in rows], dtype=float)
    out["all"] = _block(sig, mass_kg)
    armed = np.array([a for _, a, _ in rows], dtype=bool)
    if armed.any():
        out["armed"] = _block(sig[armed], mass_kg)
    labels = np.array([m for m, _, _ in rows], dtype=object)
    for mode in sorted(set(labels.tolist())):
        out["by_mode"][mode] = _block(sig[labels == mode], mass_kg)
    return out
