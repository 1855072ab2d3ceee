"""The link's rate budget: do the runner's messages fit the link, in each direction?

Pure arithmetic, no I/O and no pymavlink: a MAVLink 2 frame is a 10-byte header, the payload, a
2-byte CRC and, when signed, a 13-byte signature. The payload lengths below are pymavlink
2.4.50's ``common`` dialect (``MAVLink_<name>_message.unpacker.size``, the full length with the
MAVLink 2 extension fields). MAVLink 2 trims the payload's trailing zero bytes, so a real frame
can be shorter: the full length is the worst case, and the budget uses it.

What the runner sends to the vehicle (*uplink*): SET_ATTITUDE_TARGET at ``runner.rate_hz`` (the
timer ticks) plus one per position sample when ``runner.send_on_sample`` is on (the sample
ticks, at most ``runner.position_rate_hz``), our HEARTBEAT at 1 Hz, TIMESYNC at up to 5 Hz (the
first five requests are 0.2 s apart), and the ground-station telemetry at ``runner.gcs_rate_hz``
(two DEBUG_VECT and one NAMED_VALUE_FLOAT a tick). What the vehicle sends (*downlink*):
LOCAL_POSITION_NED at ``runner.position_rate_hz``, ATTITUDE_QUATERNION at
``runner.attitude_rate_hz``, its HEARTBEAT, the TIMESYNC answers, SYS_STATUS and RC_CHANNELS at
2 Hz (asked for on ArduPilot), and an allowance for the streams the autopilot sends on that port
by default (:data:`DEFAULT_STREAMS`).

A serial link at ``baud`` carries ``baud / 10`` bytes/s each way (8N1: a start and a stop bit
per byte). The plan accepts the rates when each direction's load is at most
:data:`MARGIN` of that; otherwise, by policy, it refuses with the numbers and the keys to
change, or scales every rate the runner chooses by one common factor so that both directions
fit (:func:`plan_rates`). :func:`apply_rate_budget` applies that verdict to a config for a
connection string (the serial baud from the URL, ``runner.link_capacity_bytes_s`` otherwise).
"""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from eso_offboard.config import Config

log = logging.getLogger(__name__)

HEADER_BYTES = 10  # MAVLink 2: magic, len, incompat, compat, seq, sysid, compid, msgid (3)
CRC_BYTES = 2
SIGNATURE_BYTES = 13  # link id (1), timestamp (6), signature (6)
BITS_PER_BYTE_8N1 = 10  # a UART byte on the wire: start bit, 8 data bits, stop bit
MARGIN = 0.7  # the share of the link's capacity a plan may use in each direction

# Full payload lengths (pymavlink 2.4.50, dialects/v20/common.py, unpacker.size).
PAYLOAD_BYTES: dict[str, int] = {
    "HEARTBEAT": 9,
    "SYS_STATUS": 43,  # 31 + the 12 bytes of extended sensor bits
    "ATTITUDE": 28,
    "ATTITUDE_QUATERNION": 48,  # 32 + repr_offset_q (16) in the extensions
    "LOCAL_POSITION_NED": 28,
    "GLOBAL_POSITION_INT": 28,
    "RC_CHANNELS": 42,
    "VFR_HUD": 20,
    "SET_ATTITUDE_TARGET": 39,  # time_boot_ms, q[4], 3 body rates, thrust, 3 uint8
    "SET_POSITION_TARGET_LOCAL_NED": 53,
    "TIMESYNC": 16,
    "GPS_RAW_INT": 52,
    "BATTERY_STATUS": 54,
    "DEBUG_VECT": 30,
    "NAMED_VALUE_FLOAT": 18,
    "STATUSTEXT": 54,
    "EXTENDED_SYS_STATE": 2,
}

# The autopilot's own streams on a companion port, as an allowance (frames/s of each): what a
# ground-station-like default set costs at a few hertz (ArduPilot's SRn_* stream groups, PX4's
# Onboard mode at a reduced rate). Ask the autopilot to stop them, or lower its stream rates on
# that port (SRn_* on ArduPilot, MAV_n_RATE on PX4), to get this share back.
DEFAULT_STREAMS: tuple[tuple[str, float], ...] = (
    ("ATTITUDE", 10.0),
    ("GLOBAL_POSITION_INT", 5.0),
    ("GPS_RAW_INT", 5.0),
    ("VFR_HUD", 4.0),
    ("SYS_STATUS", 2.0),
    ("BATTERY_STATUS", 1.0),
    ("EXTENDED_SYS_STATE", 1.0),
    ("STATUSTEXT", 1.0),
)
# What the autopilots stream by default that the runner does not read (the link only counts
# them: eso_offboard.link.mavlink.COUNTED_ONLY), by MAVLink message id. On a link with a budget
# the runner asks the autopilot to stop them (stop_streams). Not in the list: what the runner or
# the supervisor reads (LOCAL_POSITION_NED, ATTITUDE_QUATERNION, HEARTBEAT, SYS_STATUS,
# EXTENDED_SYS_STATE, HOME_POSITION, STATUSTEXT, ...).
UNUSED_STREAMS: dict[str, int] = {
    "GPS_RAW_INT": 24,
    "ATTITUDE": 30,
    "GLOBAL_POSITION_INT": 33,
    "MISSION_CURRENT": 42,
    "VFR_HUD": 74,
    "ATTITUDE_TARGET": 83,
    "BATTERY_STATUS": 147,
    "EKF_STATUS_REPORT": 193,  # ArduPilot (ardupilotmega dialect)
}
TIMESYNC_HZ = 5.0  # the first requests' rate; 1 Hz afterwards (the worst case counts)
RC_REPORT_HZ = 2.0  # SYS_STATUS and RC_CHANNELS, asked for on ArduPilot
POLICIES = ("refuse", "fit")


def frame_bytes(name: str, signed: bool = False) -> int:
    """The worst-case bytes of one MAVLink 2 frame of message ``name``."""
    return HEADER_BYTES + PAYLOAD_BYTES[name] + CRC_BYTES + (SIGNATURE_BYTES if signed else 0)


def serial_capacity_bytes_s(baud: int) -> float:
    """What a UART at ``baud`` carries each way in bytes/s (8N1)."""
    return baud / BITS_PER_BYTE_8N1


@dataclass(frozen=True)
class Rates:
    """The rates the runner chooses (the ``runner`` config keys of the same names)."""

    rate_hz: float
    position_rate_hz: float
    attitude_rate_hz: float
    gcs_rate_hz: float = 10.0
    send_on_sample: bool = True

    def scaled(self, s: float) -> Rates:
        """Every rate times ``s``, rounded down to a whole hertz (a ground-station rate that
        rounds to 0 turns that telemetry off)."""

        def down(x: float) -> float:
            return float(math.floor(x * s + 1e-9))

        return Rates(
            down(self.rate_hz),
            down(self.position_rate_hz),
            down(self.attitude_rate_hz),
            down(self.gcs_rate_hz),
            self.send_on_sample,
        )


@dataclass(frozen=True)
class Load:
    """Bytes/s in one direction: ``fixed`` does not depend on the runner's rates, ``variable``
    scales with them; ``items`` is each message's share (name -> bytes/s)."""

    fixed: float
    variable: float
    items: dict[str, float] = field(default_factory=dict)

    @property
    def total(self) -> float:
        return self.fixed + self.variable


def _add(items: dict[str, float], name: str, hz: float, signed: bool, label: str = "") -> float:
    cost = hz * frame_bytes(name, signed)
    key = label or name
    items[key] = items.get(key, 0.0) + cost
    return cost


def uplink(r: Rates, signed: bool = False) -> Load:
    """What the runner sends to the vehicle, in bytes/s."""
    items: dict[str, float] = {}
    setpoints_hz = r.rate_hz + (r.position_rate_hz if r.send_on_sample else 0.0)
    var = _add(items, "SET_ATTITUDE_TARGET", setpoints_hz, signed)
    var += _add(items, "DEBUG_VECT", 2.0 * r.gcs_rate_hz, signed)
    var += _add(items, "NAMED_VALUE_FLOAT", r.gcs_rate_hz, signed)
    fixed = _add(items, "HEARTBEAT", 1.0, signed)
    fixed += _add(items, "TIMESYNC", TIMESYNC_HZ, signed)
    return Load(fixed, var, items)


def downlink(r: Rates, signed: bool = False) -> Load:
    """What the vehicle sends to the runner's port, in bytes/s (its default streams included)."""
    items: dict[str, float] = {}
    var = _add(items, "LOCAL_POSITION_NED", r.position_rate_hz, signed)
    var += _add(items, "ATTITUDE_QUATERNION", r.attitude_rate_hz, signed)
    fixed = _add(items, "HEARTBEAT", 1.0, signed)
    fixed += _add(items, "TIMESYNC", TIMESYNC_HZ, signed)
    fixed += _add(items, "SYS_STATUS", RC_REPORT_HZ, signed, "SYS_STATUS + RC_CHANNELS")
    fixed += _add(items, "RC_CHANNELS", RC_REPORT_HZ, signed, "SYS_STATUS + RC_CHANNELS")
    for name, hz in DEFAULT_STREAMS:
        fixed += _add(items, name, hz, signed, "autopilot default streams")
    return Load(fixed, var, items)


@dataclass(frozen=True)
class Plan:
    """The budget's verdict. ``rates``: what to fly (the configured ones, or the fitted ones);
    ``fitted``: they were lowered; ``error``: the refusal (then ``rates`` is None)."""

    capacity_bytes_s: float | None
    up: Load
    down: Load
    rates: Rates | None
    fitted: bool = False
    error: str = ""

    @property
    def ok(self) -> bool:
        return self.rates is not None


def describe_capacity(capacity_bytes_s: float, baud: int | None) -> str:
    if baud:
        return f"serial at {baud} carries {baud / 1000:g} kbaud ({capacity_bytes_s / 1000:.2f} kB/s each way)"
    return f"the link carries {capacity_bytes_s / 1000:.2f} kB/s each way (runner.link_capacity_bytes_s)"


def _needs(load: float, baud: int | None) -> str:
    """What a load needs, bare and within the margin, in the link's own unit."""
    if baud:
        kbaud = load * BITS_PER_BYTE_8N1 / 1000
        return f"{kbaud:.1f} kbaud ({kbaud / MARGIN:.1f} with the margin)"
    return f"{load / 1000:.2f} kB/s ({load / MARGIN / 1000:.2f} with the margin)"


def fit_factor(r: Rates, capacity_bytes_s: float, signed: bool = False) -> float:
    """The largest common factor (<= 1) on the runner's rates that keeps both directions within
    the margin; 0 when the fixed part alone does not fit."""
    budget = MARGIN * capacity_bytes_s
    s = 1.0
    for load in (uplink(r, signed), downlink(r, signed)):
        if load.fixed >= budget:
            return 0.0
        if load.variable > 0.0:
            s = min(s, (budget - load.fixed) / load.variable)
    return s


def plan_rates(
    r: Rates,
    capacity_bytes_s: float | None,
    *,
    signed: bool = False,
    policy: str = "refuse",
    baud: int | None = None,
    min_rate_hz: float = 10.0,
) -> Plan:
    """Accept ``r`` when both directions fit within :data:`MARGIN` of ``capacity_bytes_s`` (None:
    unlimited, always accepted); otherwise refuse naming the figures and the keys to change, or
    with ``policy = "fit"`` return every rate scaled by the largest common factor that fits
    (refused when the control rate would fall below ``min_rate_hz``). ``baud``: the serial rate,
    for the message's units."""
    if policy not in POLICIES:
        raise ValueError(f"rate budget policy must be one of {', '.join(POLICIES)}, got {policy!r}")
    up, down = uplink(r, signed), downlink(r, signed)
    if capacity_bytes_s is None:
        return Plan(None, up, down, r)
    budget = MARGIN * capacity_bytes_s
    if up.total <= budget and down.total <= budget:
        return Plan(capacity_bytes_s, up, down, r)
    s = fit_factor(r, capacity_bytes_s, signed)
    fit = r.scaled(s) if s > 0.0 else None
    if fit is not None and (fit.rate_hz < min_rate_hz or min(fit.position_rate_hz, fit.attitude_rate_hz) < 1):
        fit = None
    if policy == "fit" and fit is not None:
        return Plan(capacity_bytes_s, uplink(fit, signed), downlink(fit, signed), fit, fitted=True)
    over = []
    if up.total > budget:
        sample = f" + {r.position_rate_hz:g} Hz on samples" if r.send_on_sample else ""
        over.append(f"{r.rate_hz:g} Hz{sample} needs {_needs(up.total, baud)} to the vehicle")
    if down.total > budget:
        over.append(
            f"its streams at {r.position_rate_hz:g}/{r.attitude_rate_hz:g} Hz need "
            f"{_needs(down.total, baud)} from it"
        )
    if fit is not None:
        fix = (
            f"use runner.rate_hz <= {fit.rate_hz:g}, runner.position_rate_hz <= {fit.position_rate_hz:g}, "
            f"runner.attitude_rate_hz <= {fit.attitude_rate_hz:g} and runner.gcs_rate_hz <= "
            f"{fit.gcs_rate_hz:g} (or runner.rate_budget=fit), or a faster link"
        )
    else:
        fix = "even the lowest rates do not fit: use a faster link"
    error = (
        f"rate budget: {' and '.join(over)}, at most {MARGIN:.0%} of capacity; "
        f"{describe_capacity(capacity_bytes_s, baud)}: {fix}"
    )
    return Plan(capacity_bytes_s, up, down, None, error=error)


def apply_rate_budget(cfg: Config, connect: str, signed: bool) -> Config:
    """The config to fly over ``connect`` after the link's rate budget (``runner.rate_budget``;
    :func:`plan_rates` decides): unchanged when the rates fit or the link is unlimited, the
    fitted rates under ``fit``, else ``ValueError`` with the one-line refusal. The one place
    ``eso-offboard run``, ``eso-offboard proxy`` and :func:`eso_offboard.connect` decide it, before
    the port is opened; ``signed``: the link signs every frame (13 bytes more each)."""
    from eso_offboard.link.endpoint import parse_endpoint

    ep, rc = parse_endpoint(connect), cfg.runner
    capacity = link_capacity_bytes_s(cfg, connect)
    # the refusal speaks baud when the UART is the narrower part of the link
    baud = ep.baud if ep.scheme == "serial" and capacity == serial_capacity_bytes_s(ep.baud) else None
    rates = Rates(rc.rate_hz, rc.position_rate_hz, rc.attitude_rate_hz, rc.gcs_rate_hz, rc.send_on_sample)
    plan = plan_rates(rates, capacity, signed=signed, policy=rc.rate_budget, baud=baud)
    if plan.rates is None:
        raise ValueError(plan.error)
    if plan.capacity_bytes_s is not None:
        log.info(
            "rate budget: %.0f B/s to the vehicle, %.0f B/s from it, of %.0f B/s each way",
            plan.up.total,
            plan.down.total,
            plan.capacity_bytes_s,
        )
    if not plan.fitted:
        return cfg
    new = plan.rates
    log.warning(
        "rate budget: the configured rates do not fit %s; flying runner.rate_hz=%g, position_rate_hz=%g, "
        "attitude_rate_hz=%g, gcs_rate_hz=%g (runner.rate_budget=fit)",
        connect,
        new.rate_hz,
        new.position_rate_hz,
        new.attitude_rate_hz,
        new.gcs_rate_hz,
    )
    runner = dataclasses.replace(
        rc,
        rate_hz=new.rate_hz,
        position_rate_hz=new.position_rate_hz,
        attitude_rate_hz=new.attitude_rate_hz,
        gcs_rate_hz=new.gcs_rate_hz,
    )
    return dataclasses.replace(cfg, runner=runner)


def link_capacity_bytes_s(cfg: Config, connect: str) -> float | None:
    """What the link to ``connect`` carries each way in bytes/s: the serial baud's share, or
    ``runner.link_capacity_bytes_s``, the smaller of the two; None when neither says (unlimited)."""
    from eso_offboard.link.endpoint import parse_endpoint

    ep = parse_endpoint(connect)
    capacities = [serial_capacity_bytes_s(ep.baud)] if ep.scheme == "serial" else []
    if cfg.runner.link_capacity_bytes_s is not None:
        capacities.append(cfg.runner.link_capacity_bytes_s)
    return min(capacities) if capacities else None


def stop_streams(cfg: Config, connect: str) -> tuple[int, ...]:
    """The message ids the runner asks the autopilot to stop on the link to ``connect``
    (MAV_CMD_SET_MESSAGE_INTERVAL, interval -1): :data:`UNUSED_STREAMS` on a link with a budget
    (serial, or ``runner.link_capacity_bytes_s`` set), where every byte of the port is the
    runner's; none on an unlimited link (a UDP port is often shared with a ground station
    through a router, and the interval applies to the whole port). The plan keeps the allowance
    for them (:data:`DEFAULT_STREAMS`): an autopilot may refuse, and they run until asked."""
    return tuple(UNUSED_STREAMS.values()) if link_capacity_bytes_s(cfg, connect) is not None else ()
