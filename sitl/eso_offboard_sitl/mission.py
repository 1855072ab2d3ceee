"""The MAVLink mission protocol of the mock: upload, download, clear, set current, progress.

Mission type 0 (the mission; fence and rally are refused). As the autopilots do it:

- Upload: MISSION_COUNT -> the vehicle requests each item in turn -> MISSION_ACK. PX4 requests
  with MISSION_REQUEST_INT (``src/modules/mavlink/mavlink_mission.cpp``); ArduPilot with
  MISSION_REQUEST (``libraries/GCS_MAVLink/MissionItemProtocol.cpp``, ``queued_request_send``).
  Either accepts MISSION_ITEM or MISSION_ITEM_INT in reply. COUNT 0 clears.
- Download: MISSION_REQUEST_LIST -> MISSION_COUNT; MISSION_REQUEST(_INT) -> MISSION_ITEM(_INT).
  ArduPilot's item 0 is home (``libraries/AP_Mission/AP_Mission.cpp``): it is always there, an
  upload's item 0 is replaced by home, and DroneKit reads home from it.
- MISSION_CLEAR_ALL, MISSION_SET_CURRENT; MISSION_CURRENT on change and at 1 Hz,
  MISSION_ITEM_REACHED for each item done (from :class:`~.navigator.Navigator` events).

Simplifications: no retransmission timers (a lost request is re-sent only when a wrong item
arrives), no opaque ids (0), one transfer at a time.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from typing import Any

from .navigator import MissionItem, Navigator
from .view import Home

log = logging.getLogger(__name__)

MAV_MISSION_ACCEPTED, MAV_MISSION_ERROR, MAV_MISSION_UNSUPPORTED = 0, 1, 3
MAV_MISSION_NO_SPACE, MAV_MISSION_INVALID_SEQUENCE = 4, 13
MAV_FRAME_GLOBAL, MAV_FRAME_MISSION = 0, 2
GLOBAL_FRAMES = (0, 3, 5, 6, 10, 11)  # GLOBAL(_INT), GLOBAL_RELATIVE_ALT(_INT), TERRAIN_ALT(_INT)
LOCAL_FRAMES = (1, 7, 8, 9)
MAX_ITEMS = 500


class MissionProtocol:
    """Mission transfers for one vehicle; ``send`` takes an encoded pymavlink message."""

    def __init__(
        self, nav: Navigator, mav: Any, send: Callable[[Any], None], home: Home, home_is_item0: bool
    ) -> None:
        self.nav, self.mav, self._send, self.home = nav, mav, send, home
        self.home_is_item0 = home_is_item0  # ArduPilot
        self._rx: list[MissionItem] | None = None  # items of the upload in progress
        self._rx_count = 0
        self._rx_int = True
        self._peer = (0, 0)

    # ---- helpers -------------------------------------------------------------------------
    def _ack(self, result: int, peer: tuple[int, int]) -> None:
        self._send(self.mav.mission_ack_encode(peer[0], peer[1], result, 0))

    def _request(self, seq: int) -> None:
        if self.home_is_item0:
            self._send(self.mav.mission_request_encode(self._peer[0], self._peer[1], seq, 0))
        else:
            self._send(self.mav.mission_request_int_encode(self._peer[0], self._peer[1], seq, 0))

    def _home_item(self) -> MissionItem:
        h = self.home
        return MissionItem(0, MAV_FRAME_GLOBAL, 16, 0, 1, 0, 0, 0, 0, h.lat_deg, h.lon_deg, h.alt_amsl_m)

    def stored(self) -> list[MissionItem]:
        """The items a download returns (ArduPilot: home first)."""
        items = list(self.nav.items)
        if self.home_is_item0:
            items = [self._home_item(), *items[1:]]
        return items

    @staticmethod
    def item_from(msg: Any, is_int: bool) -> MissionItem:
        x, y = float(msg.x), float(msg.y)
        if is_int:
            scale = 1e-7 if msg.frame in GLOBAL_FRAMES else (1e-4 if msg.frame in LOCAL_FRAMES else 1.0)
            x, y = x * scale, y * scale
        return MissionItem(
            msg.seq, msg.frame, msg.command, msg.current, msg.autocontinue,
            msg.param1, msg.param2, msg.param3, msg.param4, x, y, float(msg.z),
        )  # fmt: skip

    # ---- messages ------------------------------------------------------------------------
    def handle(self, msg: Any) -> bool:
        """Handle a mission message addressed to us; False if it is not one."""
        t = msg.get_type()
        peer = (msg.get_srcSystem(), msg.get_srcComponent())
        mission_type = getattr(msg, "mission_type", 0)
        if t in ("MISSION_COUNT", "MISSION_REQUEST_LIST", "MISSION_CLEAR_ALL") and mission_type != 0:
            self._ack(MAV_MISSION_UNSUPPORTED, peer)
            return True
        if t == "MISSION_COUNT":
            if msg.count > MAX_ITEMS:
                self._ack(MAV_MISSION_NO_SPACE, peer)
            elif msg.count == 0:
                self._commit([], peer)
            else:
                self._rx, self._rx_count, self._peer = [], msg.count, peer
                self._request(0)
        elif t in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            if self._rx is None or peer != self._peer:
                return True
            if msg.seq != len(self._rx):
                self._request(len(self._rx))  # a missed or repeated item: ask again for the next
                return True
            self._rx.append(self.item_from(msg, t == "MISSION_ITEM_INT"))
            if len(self._rx) == self._rx_count:
                items, self._rx = self._rx, None
                self._commit(items, peer)
            else:
                self._request(len(self._rx))
        elif t == "MISSION_REQUEST_LIST":
            self._send(self.mav.mission_count_encode(peer[0], peer[1], len(self.stored()), 0))
        elif t in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            items = self.stored()
            if not 0 <= msg.seq < len(items):
                self._ack(MAV_MISSION_INVALID_SEQUENCE, peer)
                return True
            self._send_item(items[msg.seq], peer, t == "MISSION_REQUEST_INT")
        elif t == "MISSION_CLEAR_ALL":
            self._commit([], peer)
        elif t == "MISSION_SET_CURRENT":
            self.set_current(msg.seq)
        elif t == "MISSION_ACK":
            pass  # the end of a download
        else:
            return False
        return True

    def _commit(self, items: list[MissionItem], peer: tuple[int, int]) -> None:
        self.nav.items = items
        self.nav.set_current(1 if self.home_is_item0 and len(items) > 1 else 0)
        log.info("mission: %d items stored", len(items))
        self._ack(MAV_MISSION_ACCEPTED, peer)

    def set_current(self, seq: int) -> bool:
        if not 0 <= seq < max(1, len(self.stored())):
            return False
        self.nav.set_current(seq)
        return True

    def _send_item(self, it: MissionItem, peer: tuple[int, int], as_int: bool) -> None:
        x, y = it.x, it.y
        if as_int:
            scale = 1e7 if it.frame in GLOBAL_FRAMES else (1e4 if it.frame in LOCAL_FRAMES else 1.0)
            xi = int(round(x * scale)) if math.isfinite(x) else 0
            yi = int(round(y * scale)) if math.isfinite(y) else 0
            msg = self.mav.mission_item_int_encode(
                peer[0], peer[1], it.seq, it.frame, it.command, 0, it.autocontinue,
                it.param1, it.param2, it.param3, it.param4, xi, yi, it.z, 0,
            )  # fmt: skip
        else:
            msg = self.mav.mission_item_encode(
                peer[0], peer[1], it.seq, it.frame, it.command, 0, it.autocontinue,
                it.param1, it.param2, it.param3, it.param4, x, y, it.z, 0,
            )  # fmt: skip
        self._send(msg)

    def send_events(self) -> None:
        """MISSION_ITEM_REACHED / MISSION_CURRENT for what the navigator did since last time."""
        while self.nav.events:
            kind, seq = self.nav.events.pop(0)
            if kind == "reached":
                self._send(self.mav.mission_item_reached_encode(seq))
            else:
                self.send_current()

    def send_current(self) -> None:
        total = len(self.stored())
        self._send(self.mav.mission_current_encode(min(self.nav.current, max(0, total - 1)), total))
