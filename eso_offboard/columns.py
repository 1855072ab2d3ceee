"""Column names for every table the package writes (replay CSV and dataset, ``states.csv``,
``truth.csv``): ``<quantity>_<axis>_<unit>``.

- ``quantity``: lower-case words joined by ``_`` (``pos``, ``vel``, ``sigma``, ``force_dist``,
  ``ref_pos``). The frame is part of the quantity: the world frame is the local NED frame and
  needs no word; any other frame is named in the quantity (``rate_body``, ``vel_enu``).
- ``axis``: ``n``, ``e``, ``d`` for NED; ``x``, ``y``, ``z`` for a body (FRD) frame; ``w``, ``x``,
  ``y``, ``z`` for quaternion components; left out for a scalar (``time_s``, ``mass_kg``).
- ``unit``: SI, ``/`` written ``_`` and powers as digits: ``m``, ``m_s``, ``m_s2``, ``rad``,
  ``rad_s``, ``deg``, ``s``, ``ms``, ``kg``; newton is ``N`` (upper case, never confused with
  north). Dimensionless quantities (normalised thrust, quaternion components, flags, labels)
  have no unit.

So ``pos_n_m`` is the north position in metres, ``sigma_d_m_s2`` the estimated down
disturbance acceleration, ``force_dist_e_N`` the east disturbance force, ``q_w`` the scalar part
of the attitude quaternion.
"""

from __future__ import annotations

NED = ("n", "e", "d")
BODY = ("x", "y", "z")
QUAT = ("w", "x", "y", "z")


def column(quantity: str, axis: str = "", unit: str = "") -> str:
    """``<quantity>_<axis>_<unit>`` with empty parts left out: ``column("pos", "n", "m")`` is
    ``"pos_n_m"``, ``column("time", unit="s")`` is ``"time_s"``."""
    if not quantity or not quantity.replace("_", "").isalnum() or quantity != quantity.lower():
        raise ValueError(f"column quantity {quantity!r}: lower-case words joined by '_'")
    return "_".join(p for p in (quantity, axis, unit) if p)


def columns(quantity: str, unit: str = "", axes: tuple[str, ...] = NED) -> list[str]:
    """One column per axis: ``columns("vel", "m_s")`` is ``["vel_n_m_s", "vel_e_m_s", "vel_d_m_s"]``."""
    return [column(quantity, a, unit) for a in axes]
