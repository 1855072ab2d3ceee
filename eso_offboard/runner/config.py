"""The ``runner`` config section: the live loop's timing and identity on the link."""

from __future__ import annotations

from dataclasses import dataclass

from eso_offboard.core.params import bounded


@dataclass(frozen=True)
class RunnerConfig:
    rate_hz: float = bounded(250.0, ge=10.0, le=1000.0, doc="fixed control rate (timer ticks)")
    # Above the estimator's rate: PX4 sends an estimate only once it has updated, so an estimate
    # goes out as it arrives; at a matched rate it can wait up to a period for the stream's slot.
    position_rate_hz: float = bounded(100.0, gt=0.0, le=500.0, doc="LOCAL_POSITION_NED rate requested")
    attitude_rate_hz: float = bounded(100.0, gt=0.0, le=500.0, doc="ATTITUDE_QUATERNION rate requested")
    realtime_priority: int = bounded(0, ge=0, le=98, doc="SCHED_FIFO priority of the loop (0: off)")
    send_on_sample: bool = True  # also compute and send at once when a fresh sample arrives
    gcs_rate_hz: float = bounded(10.0, ge=0.0, le=100.0, doc="DEBUG_VECT / NAMED_VALUE_FLOAT rate (0: off)")
    source_system: int = bounded(1, ge=1, le=255)
    source_component: int = bounded(191, ge=1, le=255)
