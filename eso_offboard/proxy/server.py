"""The proxy: one vehicle link, one or more planner endpoints, the runner and supervisor between.

Traffic is forwarded both ways as a MAVLink router would (:mod:`eso_offboard.link.planner`:
only the pinned vehicle's datagrams go to the planners, and each endpoint pins its planner);
what is taken out of the planner's stream:

- SET_POSITION_TARGET_LOCAL_NED becomes a target of the live reference
  (:class:`~eso_offboard.core.reference.ReferenceShaper`) once engaged, read in the frame the
  identified autopilot would use (:mod:`eso_offboard.proxy.frames`); the ESO controller flies it
  with SET_ATTITUDE_TARGET. SET_POSITION_TARGET_GLOBAL_INT too, its position converted to the
  vehicle's local frame around the origin the pinned vehicle reported (GPS_GLOBAL_ORIGIN, else
  HOME_POSITION) as that autopilot converts it (:mod:`eso_offboard.proxy.geo`). Before
  engagement targets are only counted: the supervisor streams its own hold setpoints.
- A request for OFFBOARD (PX4) / GUIDED (ArduPilot) goes to the supervisor
  (``engage = "request"``): the planner gets COMMAND_ACK ACCEPTED once our setpoints fly, or
  TEMPORARILY_REJECTED with the reason as STATUSTEXT. Right after the planner's arm command the
  heartbeat is asked for (REQUEST_MESSAGE) before "disarmed" is believed. PX4 armed and landed
  engages on the ground: the ESO takes off along the targets (the fence floor waits for the
  climb, :class:`~eso_offboard.core.fence.Fence`). Any other mode request is forwarded to the
  vehicle, which acks it; our stream stops once its heartbeat shows the new mode (a refusal keeps
  it, then hands back: the vehicle is never left in OFFBOARD without setpoints).
- A target below the fence floor in the air is a landing: the floor goes down to it, the ESO
  flies the descent, the autopilot's LAND does the touchdown and disarms.
- PX4 found in OFFBOARD while we do not command it: a planner reaches the vehicle around the
  proxy; said as STATUSTEXT (the default port layout, ``commands/proxy.py``, prevents it).
- ArduPilot: GUIDED is also the take-off mode. ArduCopter takes off from a NAV_TAKEOFF only in a
  mode with a user take-off, armed and landed (``ArduCopter/takeoff.cpp``
  ``Mode::do_user_takeoff``, reached from ``GCS_Mavlink.cpp``'s NAV_TAKEOFF handler), so
  MAVSDK's ``action.takeoff()`` asks for GUIDED first (``ActionImpl::takeoff_async_apm``; its
  offboard start asks for GUIDED too, ``SystemImpl::flight_mode_to_ardupilot_copter_mode``:
  Offboard -> Guided, Hold -> Loiter). A GUIDED request while the vehicle is on the ground
  (disarmed, or landed as ArduCopter reports it: HEARTBEAT STANDBY, or EXTENDED_SYS_STATE
  ON_GROUND where it sends one; where it reports nothing, less than ``GROUND_HEIGHT_M`` above
  the local origin) is a take-off preparation: it is forwarded, the
  vehicle decides and acks, and so is the NAV_TAKEOFF that follows: the take-off is the
  vehicle's own; position targets for a landed vehicle in GUIDED are not flown (ArduCopter does
  not fly them either) and the planner is told once. While the supervisor waits for an engage
  request it sends nothing to a vehicle
  in GUIDED (:attr:`~eso_offboard.runner.supervisor.Supervisor.paused`), and the planner's
  targets are never forwarded: before engagement the vehicle holds where its own take-off put
  it, nothing flies the planner's targets but the ESO controller. A GUIDED request in the air
  engages the ESO, also from a vehicle in GUIDED already. MAVSDK's offboard stop asks for LOITER
  (Hold): forwarded, our stream stops at once without a hand-back, the vehicle holds. The mock's
  ArduPilot personality behaves alike (``eso_offboard_sitl/ardupilot.py``: NAV_TAKEOFF only in
  GUIDED, armed and landed; SET_ATTITUDE_TARGET flown in GUIDED whenever armed, GUID_TIMEOUT levels it).
- HEARTBEAT, telemetry and acks of forwarded commands are the vehicle's own, so the planner sees
  the true mode. The supervisor's transitions, refusals and the disturbance headroom reach the
  planner as STATUSTEXT / NAMED_VALUE_FLOAT too.

A planner that stops sending (crashed, disconnected) leaves a stale reference: it is held, then
handed back after ``reference.timeout_s``.

MAVLink 2 signing, each side with its own key (docs/security.md): with ``signing_key`` the
vehicle link is signed as ``eso-offboard run``'s is, and every planner frame forwarded to the
vehicle is signed by us with that key (its ids and sequence kept; a signature the planner made is
replaced, a MAVLink 1 frame is dropped); only the vehicle's frames whose signature held reach
the planners. With ``serve_signing_key`` the planners must sign with it
(:class:`~eso_offboard.link.planner.PlannerLink`).
"""

from __future__ import annotations

import asyncio
import logging
import math
from typing import Any

from eso_offboard.autopilot import Autopilot
from eso_offboard.config import Config
from eso_offboard.core.attitude import yaw_from_quat
from eso_offboard.core.vec3 import Vec3
from eso_offboard.link.planner import ModeRequest, PlannerLink, PlannerTarget
from eso_offboard.proxy.frames import FRAME_LOCAL_NED, IGNORE_POS, FrameError, target_from
from eso_offboard.proxy.geo import GeoPoint, global_to_local, origin_from_home
from eso_offboard.proxy.policy import PolicyContext
from eso_offboard.runner.assemble import build_link
from eso_offboard.runner.runner import EXIT_DISENGAGED, EXIT_OK, Runner
from eso_offboard.runner.session import Session
from eso_offboard.runner.supervisor import Engaged, HandedBack, Reason, Released, State
from eso_offboard.samples import ModeSample

log = logging.getLogger(__name__)

MAV_RESULT_ACCEPTED, MAV_RESULT_TEMPORARILY_REJECTED, MAV_RESULT_DENIED = 0, 1, 2
# MAV_CMD_NAV_LOITER_UNLIM, NAV_RETURN_TO_LAUNCH, NAV_LAND, NAV_TAKEOFF, DO_REPOSITION
_MODE_CHANGING = (17, 20, 21, 22, 192)
CMD_COMPONENT_ARM_DISARM, CMD_REQUEST_MESSAGE, MSG_ID_HEARTBEAT = 400, 512, 0
GROUND_HEIGHT_M = 1.0  # no landed state reported: closer to the origin's height is "on the ground"
ARM_FRESH_S = 2.0  # an arm command forwarded this recently: the 1 Hz heartbeat may not show it yet
ARMED_WAIT_S = 1.5  # how long an engage request waits for the heartbeat it asked for
BYPASS_S = 1.5  # the vehicle in OFFBOARD this long while we do not command it: someone else does
LAND_RADIUS_M = 0.15  # a ground-level target: hand over to the autopilot's landing within this
LAND_HEIGHT_M = 0.1  # ... horizontally, and this close above the target


class _Tee:
    """The ground-station messages to the vehicle link and to every planner."""

    def __init__(self, link: Any, planner: PlannerLink) -> None:
        self.link, self.planner = link, planner

    def send_statustext(
        self, text: str | bytes, severity: int = 6, chunk_id: int = 0, chunk_seq: int = 0
    ) -> None:
        self.link.send_statustext(text, severity, chunk_id, chunk_seq)
        self.planner.send_statustext(text, severity, chunk_id, chunk_seq)

    def send_named_float(self, name: str, value: float) -> None:
        self.link.send_named_float(name, value)
        if math.isfinite(value):
            self.planner.send_named_float(name, value, self.link.time_boot_ms())

    def send_debug_vect(self, name: str, v: tuple[float, float, float]) -> None:
        self.link.send_debug_vect(name, v)
        if all(math.isfinite(x) for x in v):
            self.planner.send_debug_vect(name, v, int(self.link.clock() * 1e6))


class Proxy:
    """``await run()`` until stopped (``request_stop``); returns the runner's exit status."""

    def __init__(
        self,
        cfg: Config,
        vehicle_url: str,
        serve_urls: list[str],
        *,
        autopilot: str | None = None,
        vehicle_timeout_s: float = 10.0,
        install_signals: bool = False,
        tlog_path: Any = None,
        sysid: int | None = None,
        signing_key: bytes | None = None,
        serve_signing_key: bytes | None = None,
        record_dir: Any = None,
        on_open: Any = None,
    ) -> None:
        link_kw: dict[str, Any] = {} if sysid is None else {"sysid": sysid}
        if signing_key is not None:
            link_kw["signing_key"] = signing_key
        self.link = build_link(cfg, vehicle_url, tlog_path=tlog_path, **link_kw)
        self.planner = PlannerLink(serve_urls, signing_key=serve_signing_key)
        self._user_on_open = on_open
        self.session = Session(
            cfg,
            link=self.link,
            live_reference=True,
            gcs_sink=_Tee(self.link, self.planner),
            autopilot=autopilot,
            exit_on_disengage=False,
            vehicle_timeout_s=vehicle_timeout_s,
            install_signals=install_signals,
            record_dir=record_dir,
            on_open=self._on_link_open,
        )
        self.cfg = self.session.cfg
        assert self.session.reference is not None
        self.reference = self.session.reference
        self.link.on_raw = self.planner.forward_to_planners
        self.planner.to_vehicle = self.link.send_raw
        self.planner.on_target = self._on_target
        self.planner.on_set_mode = self._on_set_mode
        self.planner.on_forwarded_command = self._on_forwarded_command
        self.planner.policy_context = self._policy_context
        self.targets_flown = 0
        self.targets_before_engage = 0
        self.target_errors: dict[str, int] = {}
        self.engage_replies: list[tuple[float, int]] = []  # (time, MAV_RESULT) sent to planners
        self.guided_on_ground = 0  # ArduPilot GUIDED requests forwarded as take-off preparations
        self.ground_targets = 0  # ArduPilot: targets for a landed vehicle in GUIDED, not flown
        self.landings = 0  # ground-level targets handed to the autopilot's landing
        self.bypasses = 0  # times the vehicle was found in OFFBOARD without us commanding it
        self._arm_sent_s = -math.inf  # when the planner's last arm command went to the vehicle
        self._offboard_since: float | None = None  # OFFBOARD seen while not commanding, since
        self._tasks: set[asyncio.Task[Any]] = set()
        self.exit_code: int | None = None  # run()'s

    @property
    def runner(self) -> Runner:
        """The session's runner (for tests and diagnostics)."""
        return self.session.runner

    def clock(self) -> float:
        return self.session.clock()

    def request_stop(self, reason: str = "proxy stopped") -> None:
        """Hand back and end (while a mode the planner asked for is still unconfirmed the
        supervisor lets go without a hand-back instead, one that would override the request)."""
        self.session.request_stop(reason)

    async def run(self) -> int:
        """The session's exit status, except that stopping while released by the planner (its
        own mode request, not a fault) is a normal end (0)."""
        await self.planner.open()
        try:
            code = await self.session.run()
            stop = self.session.last_stop
            if code == EXIT_DISENGAGED and isinstance(stop, Released) and stop.reason is Reason.RELEASED:
                code = EXIT_OK
            self.exit_code = code
            # the planners hear how it ended (the vehicle link is closed by now)
            text = f"eso: proxy ended, exit {code}, {self.targets_flown} targets flown"
            self.planner.send_statustext(text, 6)
            return code
        finally:
            for t in self._tasks:
                t.cancel()
            self.planner.close()

    # -- planner targets -------------------------------------------------------------------------
    def _on_target(self, t: PlannerTarget, now_s: float) -> None:
        session = self.session
        autopilot = session.autopilot
        if autopilot is None or not session.tracking:
            self.targets_before_engage += 1
            stop = session.last_stop
            landed_by_us = isinstance(stop, HandedBack) and stop.reason is Reason.LAND
            if autopilot is not None and autopilot.takeoff_in_engaged_mode and self._guided_on_ground():
                if not landed_by_us:  # after our landing the planner has been told already
                    self._ground_target()
            return
        s = session.position
        q = session.attitude_q or (1.0, 0.0, 0.0, 0.0)
        if s is None:
            return
        ref = self.reference
        frame, mask, pos = t.frame, t.type_mask, t.pos
        try:
            if t.global_int:
                frame, mask, pos = self._global_as_local(autopilot, t)
            target = target_from(
                autopilot,
                frame,
                mask,
                pos,
                t.vel,
                t.acc,
                t.yaw_rad,
                vehicle_pos_ned_m=s.pos_ned_m,
                vehicle_q_wxyz=q,
                vehicle_yaw_rad=yaw_from_quat(q),
                ref_pos_ned_m=ref.pos_ned_m,
                yaw_rate_rad_s=t.yaw_rate_rad_s,
            )
        except FrameError as err:
            reason = str(err)
            if reason not in self.target_errors:
                log.warning("planner target refused: %s", reason)
                session.say(f"target refused: {reason}")
            self.target_errors[reason] = self.target_errors.get(reason, 0) + 1
            return
        self._landing_target(target.pos_ned_m)
        if ref.set_target(now_s, *target):
            self.targets_flown += 1
            self._watch_landing(target.pos_ned_m, s.pos_ned_m)

    def _global_as_local(self, autopilot: Autopilot, t: PlannerTarget) -> tuple[int, int, Vec3]:
        """A global target as the LOCAL_NED one the autopilot makes of it: the position (used
        only with none of x/y/z ignored, by both autopilots) converted around the vehicle's
        local origin; velocity, acceleration and yaw are NED already."""
        if t.type_mask & IGNORE_POS:
            return FRAME_LOCAL_NED, t.type_mask | IGNORE_POS, (0.0, 0.0, 0.0)
        return FRAME_LOCAL_NED, t.type_mask, self._local_of_global(t.frame, *t.pos)

    def _local_of_global(self, frame: int, lat_deg: float, lon_deg: float, alt_m: float) -> Vec3:
        """A global position in the vehicle's local NED frame around the origin the pinned
        vehicle reported (GPS_GLOBAL_ORIGIN, else HOME_POSITION), as its autopilot converts it;
        :class:`FrameError` when it cannot."""
        autopilot = self.session.autopilot
        assert autopilot is not None
        origin: GeoPoint | None = None
        home = self.link.home_position
        if self.link.gps_origin is not None:
            origin = GeoPoint(*self.link.gps_origin)
        elif home is not None:
            origin = origin_from_home(GeoPoint(*home[:3]), home[3:])
        home_alt = None if home is None else home[2]
        return global_to_local(autopilot, frame, lat_deg, lon_deg, alt_m, origin=origin, home_alt_m=home_alt)

    def _policy_context(self) -> PolicyContext:
        """The forwarding policy's live view of the session (:mod:`eso_offboard.proxy.policy`)."""
        session, link = self.session, self.link
        ap, sup, pos = session.autopilot, session.runner.supervisor, session.position
        return PolicyContext(
            engaged=session.state in (State.ENGAGING, State.ENGAGED),
            checked_params=frozenset(ap.param_names) if ap is not None else frozenset(),
            fence=None if sup is None else sup.fence,
            vehicle_sysid=link.target_system or 1,
            vehicle_compid=link.target_component or 1,
            local_of_global=None if ap is None else self._local_of_global,
            position_ned_m=None if pos is None else pos.pos_ned_m,
        )

    # -- planner mode requests -------------------------------------------------------------------
    def _asks_engage(self, req: ModeRequest) -> bool:
        ap = self.session.autopilot
        assert ap is not None
        if req.custom_mode is not None:  # SET_MODE: the HEARTBEAT encoding
            return ap.is_engaged(ModeSample(0, ap.mav_autopilot, 1, req.custom_mode, 4))
        _, params = ap.engage_command()
        return len(req.params) >= 2 and int(req.params[1]) == int(params[1]) and int(req.params[0]) & 1 == 1

    def _on_ground(self) -> bool:
        """The vehicle is not flying: disarmed, landed as the autopilot reports it
        (:meth:`~eso_offboard.autopilot.base.Autopilot.landed`), or (where it reports nothing)
        its latest position less than ``GROUND_HEIGHT_M`` above the local origin."""
        mode = self.link.last_heartbeat
        if mode is None or not mode.armed:
            return True
        ap = self.session.autopilot
        landed = ap.landed(mode, self.link.landed_state) if ap is not None else None
        if landed is not None:
            return landed
        s = self.session.position
        return s is None or -s.pos_ned_m[2] < GROUND_HEIGHT_M

    def _on_forwarded_command(self, command: int, params: tuple[float, ...], now_s: float) -> None:
        """A command from the planner went to the vehicle: an arm is remembered (the engage
        request that follows must not be judged on a heartbeat from before it); a mode-changing
        one lets go once the vehicle carries it out (:meth:`_expect_mode_change`)."""
        if command == CMD_COMPONENT_ARM_DISARM and params and params[0] == 1.0:
            self._arm_sent_s = now_s
        elif command in _MODE_CHANGING:
            self._expect_mode_change(f"the planner sent command {command}")

    def _expect_mode_change(self, what: str) -> None:
        """The planner asked the vehicle for another mode (forwarded): the supervisor keeps
        streaming until the vehicle shows it, then lets go without a hand-back, or hands back if
        the vehicle refuses (:meth:`~eso_offboard.runner.supervisor.Supervisor.expect_mode_change`).
        The heartbeat is asked for at once, so the change is seen in a round trip rather than at
        the next 1 Hz beat."""
        if self.session.expect_mode_change(what):
            self._request_heartbeat()

    def _request_heartbeat(self) -> None:
        self.link.requests.send_command(CMD_REQUEST_MESSAGE, (float(MSG_ID_HEARTBEAT),))

    def _on_link_open(self, where: str) -> None:
        """The runner has set the link's hooks: see each heartbeat before the supervisor does."""
        inner = self.link.on_heartbeat

        def on_heartbeat(mode: ModeSample, t_s: float) -> None:
            self._before_heartbeat(mode, t_s)
            inner(mode, t_s)

        self.link.on_heartbeat = on_heartbeat
        if self._user_on_open is not None:
            self._user_on_open(where)

    def _before_heartbeat(self, mode: ModeSample, t_s: float) -> None:
        """PX4 in OFFBOARD while we do not command it for ``BYPASS_S``: someone reaches the
        vehicle around the proxy: said once per episode. (ArduPilot's GUIDED is also its
        take-off mode: a vehicle in GUIDED proves nothing.)"""
        ap = self.session.autopilot
        if ap is None:
            return
        engaged_mode = ap.is_engaged(mode)
        commanding = self.session.state in (State.ENGAGING, State.ENGAGED)
        if not engaged_mode or commanding or ap.takeoff_in_engaged_mode:
            self._offboard_since = None
            return
        if self._offboard_since is None:
            self._offboard_since = t_s
        elif t_s - self._offboard_since >= BYPASS_S and self._offboard_since > -math.inf:
            self._offboard_since = -math.inf  # told for this episode
            self.bypasses += 1
            text = (
                f"vehicle in {ap.mode_name(mode.custom_mode)} without the proxy: a planner reaches it "
                "around the proxy (the vehicle also sends to the planner's port?); its setpoints "
                "are not flown by the ESO; see docs/api.md, port layout"
            )
            log.warning("%s", text)
            self.session.say(text)

    def _on_set_mode(self, req: ModeRequest, reply: Any) -> bool:
        autopilot = self.session.autopilot
        if autopilot is None:
            return False
        if not self._asks_engage(req):  # forwarded: the vehicle decides and acks
            self._expect_mode_change("the planner requested another mode")
            return False
        if autopilot.takeoff_in_engaged_mode and self._on_ground():
            log.info("planner asked for GUIDED on the ground: forwarded (a take-off preparation)")
            self.guided_on_ground += 1
            return False
        if self.session.tracking:
            self._reply(reply, MAV_RESULT_ACCEPTED)
            return True
        self._spawn(self._answer_engage(reply))
        return True

    def _spawn(self, coro: Any) -> None:
        task = asyncio.get_running_loop().create_task(coro)
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)

    async def _answer_engage(self, reply: Any) -> None:
        """ACCEPTED once our setpoints fly; TEMPORARILY_REJECTED the moment the supervisor refuses
        (the reason reaches the planner as STATUSTEXT), or if nothing settles it in time. Right
        after the planner's arm command the heartbeat is asked for and awaited (at most
        ``ARMED_WAIT_S``) instead of judging on the one from before the arm. Armed and landed
        (PX4), the ESO engages on the ground and takes off along the planner's targets."""
        if self.clock() - self._arm_sent_s < ARM_FRESH_S:
            await self._await_armed()
        on_ground = self._on_ground() and self._armed()
        sup = self.cfg.supervisor
        outcome = await self.session.engage(sup.prestream_s + sup.engage_timeout_s + 2.0, on_ground)
        ok = isinstance(outcome, Engaged)
        self._reply(reply, MAV_RESULT_ACCEPTED if ok else MAV_RESULT_TEMPORARILY_REJECTED)

    def _armed(self) -> bool:
        mode = self.link.last_heartbeat
        return mode is not None and mode.armed

    async def _await_armed(self) -> None:
        deadline = self.clock() + ARMED_WAIT_S
        while not self._armed() and self.clock() < deadline:
            self._request_heartbeat()
            await asyncio.sleep(0.1)

    # -- the ground ----------------------------------------------------------------------------
    def _guided_on_ground(self) -> bool:
        """ArduPilot: armed, in GUIDED and landed, where ArduCopter does not fly position targets
        (``mode_guided.cpp``: the position controllers' run functions start with
        ``is_disarmed_or_landed()`` -> ``make_safe_ground_handling()``)."""
        ap, mode = self.session.autopilot, self.link.last_heartbeat
        if ap is None or mode is None:
            return False
        return mode.armed and ap.is_engaged(mode) and self._on_ground()

    def _ground_target(self) -> None:
        """A target for a landed ArduCopter in GUIDED: the vehicle would not fly it, neither do
        we; the planner is told once per landing, with what to do."""
        self.ground_targets += 1
        if self.ground_targets == 1:
            text = (
                "position targets are not flown while landed (ArduCopter GUIDED): take off first "
                "(MAV_CMD_NAV_TAKEOFF, MAVSDK action.takeoff()), then start offboard"
            )
            log.warning("%s", text)
            self.session.say(text)

    def _landing_target(self, target_ned_m: Vec3 | None) -> None:
        """A target below the fence floor once in the air means land there: the floor goes down
        to it and the ESO flies the descent (:meth:`Fence.land_at`); a target above the floor
        calls the landing off. Before the first climb (engaged on the ground) nothing changes."""
        sup = self.runner.supervisor
        fence = sup.fence if sup is not None else None
        if target_ned_m is None or fence is None or not (fence.airborne or fence.landing):
            return
        if -target_ned_m[2] < fence.config.min_alt_m:
            fence.land_at(-target_ned_m[2])
        else:
            fence.call_off_landing()

    def _watch_landing(self, target_ned_m: Vec3 | None, pos_ned_m: Vec3) -> None:
        """Landing, over the target and down (the vehicle reports it landed, or is within
        ``LAND_HEIGHT_M`` of the target's height): the autopilot's own landing takes over, which
        detects the touchdown and disarms, as both do at the end of a descent."""
        sup = self.runner.supervisor
        fence = sup.fence if sup is not None else None
        if target_ned_m is None or fence is None or not fence.landing:
            return
        near = math.hypot(pos_ned_m[0] - target_ned_m[0], pos_ned_m[1] - target_ned_m[1]) <= LAND_RADIUS_M
        ap = self.session.autopilot
        landed = ap is not None and ap.landed(self.link.last_heartbeat, self.link.landed_state) is True
        down = landed or pos_ned_m[2] >= target_ned_m[2] - LAND_HEIGHT_M
        if near and down:
            self.landings += 1
            text = "the planner's target is on the ground: landed there, handed to the autopilot's landing"
            self.session.handback(Reason.LAND, text, kind="land")

    def _reply(self, reply: Any, result: int) -> None:
        self.planner.vehicle_system = self.link.target_system or 1
        self.engage_replies.append((self.clock(), result))
        reply(result)
