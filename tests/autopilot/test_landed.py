"""On the ground or in the air, as each autopilot reports it (``Autopilot.landed``): PX4 in
EXTENDED_SYS_STATE only, ArduCopter in its HEARTBEAT's system_status (and EXTENDED_SYS_STATE
where it sends one); never from a height."""

from __future__ import annotations

import pytest

from eso_offboard.autopilot import autopilot_for
from eso_offboard.samples import ModeSample

STANDBY, ACTIVE, CRITICAL = 3, 4, 5
ON_GROUND, IN_AIR, TAKEOFF, LANDING = 1, 2, 3, 4


def _hb(autopilot: int, status: int) -> ModeSample:
    return ModeSample(0, autopilot, 128 | 1, 4, status)


def test_px4_reads_extended_sys_state_only() -> None:
    px4 = autopilot_for("px4")
    assert px4.landed(_hb(12, STANDBY), None) is None  # PX4's STANDBY means disarmed, not landed
    assert [px4.landed(_hb(12, ACTIVE), s) for s in (0, ON_GROUND, IN_AIR, TAKEOFF, LANDING)] == [
        None, True, False, False, False
    ]  # fmt: skip


@pytest.mark.parametrize(
    ("status", "landed"), [(STANDBY, True), (ACTIVE, False), (CRITICAL, None), (0, None)]
)
def test_arducopter_reads_its_heartbeat(status: int, landed: bool | None) -> None:
    assert autopilot_for("ardupilot").landed(_hb(3, status), None) is landed


def test_ardupilot_extended_sys_state_counts_first_and_other_firmwares_heartbeats_say_nothing() -> None:
    ap = autopilot_for("ardupilot")
    assert ap.landed(_hb(3, STANDBY), IN_AIR) is False
    assert ap.landed(_hb(3, STANDBY), None, vehicle="sub") is None
    assert ap.landed(None, None) is None


def test_a_landed_state_mavlink_does_not_define_is_not_known() -> None:
    for name in ("px4", "ardupilot"):
        assert autopilot_for(name).landed(_hb(3, ACTIVE), 200) is not True
    assert autopilot_for("px4").landed(_hb(12, ACTIVE), 200) is None
