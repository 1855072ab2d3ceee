"""The ``runner`` config section (QUALITY.md R5-R9 thresholds and loop settings)."""

from __future__ import annotations

from dataclasses import dataclass

from eso_offboard.core.params import bounded


@dataclass(frozen=True)
class RunnerConfig:
    rate_hz: float = bounded(250.0, ge=10.0, le=1000.0, doc="fixed control rate (timer ticks)")
    position_rate_hz: float = bounded(50.0, gt=0.0, le=500.0, doc="LOCAL_POSITION_NED rate requested")
    attitude_rate_hz: float = bounded(100.0, gt=0.0, le=500.0, doc="ATTITUDE_QUATERNION rate requested")
    realtime_priority: int = bounded(0, ge=0, le=98, doc="SCHED_FIFO priority of the loop (0: off)")
    send_on_sample: bool = True  # also compute and send at once when a fresh sample arrives (S2)
    predict: bool = True  # timer ticks predict the state from the last sample to now
    eso_input: str = bounded("applied", choices=("applied", "command"))
    ref_lead_s: float = bounded(0.0, ge=0.0, le=0.5, doc="feed-forward acceleration taken this far ahead")
    ramp_s: float = bounded(3.0, ge=0.0, doc="trajectory clock eased in from rest over this time")
    stale_s: float = bounded(0.2, gt=0.0, le=2.0, doc="position older than this is not used (R5)")
    prestream_s: float = bounded(1.0, ge=1.0, doc="setpoints streamed before a mode request")
    heartbeat_lost_s: float = bounded(3.0, gt=0.0, doc="vehicle heartbeat silence that disengages (R7)")
    precondition_timeout_s: float = bounded(10.0, gt=0.0, doc="give up waiting for engage preconditions")
    engage: str = bounded("pilot", choices=("pilot", "auto"), doc="who switches to OFFBOARD/GUIDED")
    auto_arm: bool = False  # arm and take off (SITL / mock only)
    takeoff_alt_m: float = bounded(2.0, gt=0.0)
    handback: str = bounded("hold", choices=("hold", "land"))
    duration_s: float = bounded(0.0, ge=0.0, doc="tracking time, ramp included; 0: the trajectory's own")
    gcs_rate_hz: float = bounded(10.0, ge=0.0, doc="DEBUG_VECT / NAMED_VALUE_FLOAT rate (0: off)")
    source_system: int = bounded(1, ge=1, le=255)
    source_component: int = bounded(191, ge=1, le=255)
