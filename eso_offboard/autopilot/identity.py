"""Which MAVLink source is the vehicle: one rule for the live link and the log readers. Pure.

A source is the vehicle's autopilot when it sends HEARTBEAT from component 1
(``MAV_COMP_ID_AUTOPILOT1``) naming a real autopilot (``autopilot`` not ``MAV_AUTOPILOT_INVALID``)
and a vehicle ``type`` (not a ground station, gimbal, camera, onboard computer, ...). ``sysid``
(the operator's choice) restricts the candidates to that system. What happens with more than one
candidate differs by necessity: the live link refuses to fly (naming both,
:mod:`eso_offboard.link.identify`); a log reader, which cannot ask, takes the busiest
(:func:`eso_offboard.replay.readers.tlog.choose_source`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import NamedTuple, TypeVar

MAV_AUTOPILOT_INVALID = 8
MAV_COMP_ID_AUTOPILOT1 = 1
# MAV_TYPE values that are not a vehicle: GCS, gimbal, ADSB, camera, onboard computer, ...
NOT_A_VEHICLE = frozenset((6, 18, 26, 27, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39, 40, 41, 42, 43))

K = TypeVar("K")


class Heartbeat(NamedTuple):
    """The HEARTBEAT fields the rule reads, with the sender's ids."""

    system: int
    component: int
    autopilot: int  # MAV_AUTOPILOT
    mav_type: int  # MAV_TYPE


def is_autopilot(hb: Heartbeat) -> bool:
    """``hb`` comes from a vehicle's autopilot (see the module docstring)."""
    return (
        hb.component == MAV_COMP_ID_AUTOPILOT1
        and hb.autopilot != MAV_AUTOPILOT_INVALID
        and hb.mav_type not in NOT_A_VEHICLE
    )


def vehicle_candidates(heard: Mapping[K, Heartbeat], sysid: int | None) -> list[K]:
    """The keys of the heartbeats in ``heard`` that may be the vehicle: autopilots
    (:func:`is_autopilot`), of system ``sysid`` when it is given; in the order heard."""
    return [k for k, hb in heard.items() if is_autopilot(hb) and (sysid is None or hb.system == sysid)]
