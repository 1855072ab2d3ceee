"""Extract the small data the mock-fitting tests need from the ArduCopter SITL logs (see NOTICE).

Run by hand from the repository root:
``.venv/bin/python tests/data/make_ardusitl_data.py DIR`` with ``DIR`` the folder of the logs
(``../shared/data/logs/ardupilot_sitl``). It writes ``tests/data/ardusitl_logs.json``: the tests
read only that file, never the logs. What it holds, all from the DataFlash ``.BIN`` (SITL's true
state ``SIM`` / ``SIM2``, the targets GUIDED received ``GUIA``, the events ``EV`` / ``MSG``):

- ``step_response``: every GUIA record (time, roll, pitch, yaw relative to the first, thrust;
  the SET_ATTITUDE_TARGET stream as ArduCopter received it), the true attitude (SIM, 10 Hz) and
  vertical velocity (SIM2, 50 of its 400 Hz) over the blocks, and per step the measures of
  ``tests/sitl/ardusitl_fit.py`` (time to 90 %, overshoot; the vertical acceleration of each
  thrust step);
- ``loiter_handback``: the hand-back to LOITER, the descent (SIM2, 10 Hz), "SIM Hit ground", the
  land-complete event (EV 18) and the disarm, with the steady descent rate;
- ``eso_circle_calm.link_timing``: the TIMESYNC round trips and the arrival gaps and bursts of
  the companion's link (:func:`link_timing`), what the profile's io runs are fitted to;
- ``eso_circle_calm.tilt``: the tilt GUIDED was asked for, ArduCopter's desired tilt and the true
  one on the circle (:func:`circle_tilt`): above ANGLE_MAX where the targets were;
- ``eso_circle_calm.ekf_vertical``: the EKF's vertical error over the circle's tracking
  (:func:`ekf_vertical_std`), the longer window the profile's estimator-error time constant uses;
- ``loiter_handback.ekf_error``: EKF3's LOCAL_POSITION_NED against SITL's truth in the ESO hover
  before the hand-back (:func:`ekf_error`: per axis standard deviation, sample-to-sample
  difference, correlation time), what the profile's estimator error is fitted to;
- ``eso_circle_calm``: the tracking error of the recorded ESO circle (eso-offboard's own figure
  from its states.csv, and LOCAL_POSITION_NED of the recorder's link against the reference).

Times are seconds on the autopilot's boot clock (TimeUS), kept as recorded.
"""

from __future__ import annotations

import csv
import json
import math
import sys
from pathlib import Path

from pymavlink import mavutil

HERE = Path(__file__).parent
sys.path.insert(0, str(HERE.parent / "sitl"))
from ardusitl_fit import ACC_WINDOW_S, slope, step_metrics  # noqa: E402


def _records(path: Path, types: list[str]) -> dict[str, list[dict]]:
    m = mavutil.mavlink_connection(str(path))
    out: dict[str, list[dict]] = {t: [] for t in types}
    while True:
        msg = m.recv_match(type=types)
        if msg is None:
            return out
        out[msg.get_type()].append(msg.to_dict())


def _unwrap(deg: list[float]) -> list[float]:
    out = [deg[0]]
    for d in deg[1:]:
        prev = out[-1]
        out.append(prev + ((d - prev + 180.0) % 360.0 - 180.0))
    return out


def step_response(path: Path) -> dict:
    r = _records(path, ["GUIA", "SIM", "SIM2"])
    guia = r["GUIA"]
    t0 = guia[0]["TimeUS"] * 1e-6
    yaw0 = guia[0]["Yaw"]
    cmds = [
        [
            round(g["TimeUS"] * 1e-6, 4),
            round(g["Roll"], 3),
            round(g["Pitch"], 3),
            round((g["Yaw"] - yaw0 + 180.0) % 360.0 - 180.0, 3),
            round(g["Thrust"], 5),
        ]
        for g in guia
    ]
    t_end = cmds[-1][0] + 2.0
    sim = [s for s in r["SIM"] if t0 - 1.0 <= s["TimeUS"] * 1e-6 <= t_end]
    yaw = _unwrap([s["Yaw"] for s in sim])
    att = [
        [round(s["TimeUS"] * 1e-6, 4), round(s["Roll"], 3), round(s["Pitch"], 3), round(y, 3)]
        for s, y in zip(sim, yaw, strict=True)
    ]
    sim2 = [s for s in r["SIM2"] if t0 - 1.0 <= s["TimeUS"] * 1e-6 <= t_end]
    vd = [[round(s["TimeUS"] * 1e-6, 5), round(s["VD"], 4)] for s in sim2[::8]]
    # the steps: where the commanded roll / pitch / yaw / thrust jumps
    steps = []
    ta = [a[0] for a in att]
    for axis, col, jump in (("roll", 1, 5.0), ("pitch", 2, 5.0), ("yaw", 3, 10.0)):
        ys = [a[col] for a in att]
        for prev, c in zip(cmds[:-1], cmds[1:], strict=True):
            if abs(c[col] - prev[col]) > jump:
                y0 = sum(ys[i] for i in range(len(ta)) if c[0] - 0.35 <= ta[i] < c[0])
                y0 /= sum(1 for i in range(len(ta)) if c[0] - 0.35 <= ta[i] < c[0])
                y1 = y0 + (c[col] - prev[col])  # the commanded change (yaw relative)
                steps.append({"axis": axis, "t_s": c[0], "from": prev[col], "to": c[col],
                              "y0": round(y0, 3), **step_metrics(ta, ys, c[0], y0, y1)})  # fmt: skip
    tv, vv = [v[0] for v in vd], [v[1] for v in vd]
    for prev, c in zip(cmds[:-1], cmds[1:], strict=True):
        if abs(c[4] - prev[4]) > 0.04:
            acc_up = -slope(tv, vv, c[0] + ACC_WINDOW_S[0], c[0] + ACC_WINDOW_S[1])
            step = {"axis": "thrust", "t_s": c[0], "from": prev[4], "to": c[4]}
            steps.append({**step, "acc_up_m_s2": round(acc_up, 3)})
    return {"t0_s": t0, "commands": cmds, "attitude": att, "vd": vd, "steps": steps}


def loiter_handback(path: Path) -> dict:
    r = _records(path, ["MODE", "MSG", "EV", "SIM2"])
    handback = next(m["TimeUS"] for m in r["MODE"] if m["Mode"] == 5) * 1e-6
    hit = next(m for m in r["MSG"] if m["Message"].startswith("SIM Hit ground"))
    hit_t = hit["TimeUS"] * 1e-6
    land_complete = next(e["TimeUS"] for e in r["EV"] if e["Id"] == 18) * 1e-6
    disarm = next(m["TimeUS"] for m in r["MSG"] if m["Message"] == "Disarming motors") * 1e-6
    sim2 = [s for s in r["SIM2"] if handback - 1.0 <= s["TimeUS"] * 1e-6 <= hit_t + 1.0]
    descent = [[round(s["TimeUS"] * 1e-6, 4), round(s["PD"], 3), round(s["VD"], 3)] for s in sim2[::40]]
    at = [s for s in sim2 if s["TimeUS"] * 1e-6 >= handback][0]
    steady = [s["VD"] for s in sim2 if handback + 2.5 <= s["TimeUS"] * 1e-6 < hit_t - 0.1]
    return {
        "handback_t_s": handback,
        "alt_at_handback_m": round(-at["PD"] + sim2[-1]["PD"], 3),  # above where it landed
        "hit_ground_t_s": hit_t,
        "hit_ground_text": hit["Message"],
        "land_complete_t_s": land_complete,
        "disarm_t_s": disarm,
        "steady_descent_m_s": round(sum(steady) / len(steady), 3),
        "descent": descent,
    }


def circle_rms(states_csv: Path, tlog: Path, own_tlog: Path) -> dict:
    """RMS tracking error over the engaged rows: eso-offboard's own (its estimate against its
    reference, states.csv) and the recorder's LOCAL_POSITION_NED against that reference."""
    rows = [r for r in csv.DictReader(states_csv.open()) if r["state"] == "engaged"]
    keys = ("n", "e", "d")
    err = [  # the sample rows (each LOCAL_POSITION_NED as it arrived), as the logs' README does
        sum((float(r[f"pos_{k}_m"]) - float(r[f"ref_pos_{k}_m"])) ** 2 for k in keys)
        for r in rows
        if r["tick"] == "sample"
    ]
    own = math.sqrt(sum(err) / len(err))
    # the companion's clock against the vehicle's: states.csv sample rows carry the received
    # LOCAL_POSITION_NED, whose time_boot_ms the companion's own tlog has
    m = mavutil.mavlink_connection(str(own_tlog))
    by_pos: dict[tuple[float, float, float], int] = {}
    while True:
        msg = m.recv_match(type="LOCAL_POSITION_NED")
        if msg is None:
            break
        by_pos[(round(msg.x, 4), round(msg.y, 4), round(msg.z, 4))] = msg.time_boot_ms
    pairs = []
    for r in rows:
        if r["tick"] == "sample":
            key = tuple(round(float(r[f"pos_{k}_m"]), 4) for k in keys)
            if key in by_pos:
                pairs.append((float(r["time_s"]), by_pos[key] * 1e-3))
    offset = sorted(b - a for a, b in pairs)[len(pairs) // 2]  # boot = monotonic + offset
    ref_t = [float(r["time_s"]) + offset for r in rows]
    ref = {k: [float(r[f"ref_pos_{k}_m"]) for r in rows] for k in keys}
    from ardusitl_fit import interp

    m = mavutil.mavlink_connection(str(tlog))
    sq = []
    while True:
        msg = m.recv_match(type="LOCAL_POSITION_NED")
        if msg is None:
            break
        t = msg.time_boot_ms * 1e-3
        if msg.get_srcSystem() == 1 and ref_t[0] <= t <= ref_t[-1]:
            p = (msg.x, msg.y, msg.z)
            sq.append(sum((p[i] - interp(ref_t, ref[k], t)) ** 2 for i, k in enumerate(keys)))
    return {
        "own_rms_m": round(own, 4),
        "link_rms_m": round(math.sqrt(sum(sq) / len(sq)), 4),
        "engaged_s": round(float(rows[-1]["time_s"]) - float(rows[0]["time_s"]), 2),
        "matched_samples": len(pairs),
    }


def sample_ages(own_tlog: Path) -> dict:
    """The age of each LOCAL_POSITION_NED at its arrival as the companion computes it: arrival
    (the tlog's record time) minus its time_boot_ms on our clock, the vehicle's clock from the
    companion's own TIMESYNC exchanges (eso_offboard.timesync.ClockSync, the shortest round trip
    of the latest 16); and the vehicle clock's drift against ours (a line through the offsets of
    the shortest 30 % of round trips)."""
    from eso_offboard.timesync import ClockSync

    m = mavutil.mavlink_connection(str(own_tlog))
    cs, sent, ages, offs = ClockSync(), {}, [], []
    while True:
        msg = m.recv_match(type=["TIMESYNC", "LOCAL_POSITION_NED"])
        if msg is None:
            break
        t = m.timestamp
        vehicle = msg.get_srcSystem() == 1 and msg.get_srcComponent() == 1
        if msg.get_type() == "TIMESYNC":
            if msg.tc1 == 0 and not vehicle:
                sent[msg.ts1] = t
            elif vehicle and msg.ts1 in sent:
                ts1 = int(round(sent[msg.ts1] * 1e9))
                cs.request(sent[msg.ts1])
                cs.on_reply(msg.tc1, ts1, t)
                offs.append((t, sent[msg.ts1], msg.tc1 * 1e-9))
        elif vehicle and cs.offset_s is not None:
            ages.append(t - (msg.time_boot_ms * 1e-3 + cs.offset_s))
    ages.sort()
    rtts = sorted(t - s0 for t, s0, _ in offs)
    cut = rtts[int(0.3 * len(rtts))]
    pts = [(t, tc - 0.5 * (s0 + t)) for t, s0, tc in offs if t - s0 <= cut]
    mt = sum(p[0] for p in pts) / len(pts)
    mo = sum(p[1] for p in pts) / len(pts)
    drift = sum((p[0] - mt) * (p[1] - mo) for p in pts) / sum((p[0] - mt) ** 2 for p in pts)

    def pct(q: float) -> float:
        return round(ages[int(q * (len(ages) - 1))] * 1e3, 2)

    return {
        "samples": len(ages),
        "age_ms_p1_p10_p50_p90_p99": [pct(q) for q in (0.01, 0.1, 0.5, 0.9, 0.99)],
        "clock_drift_ppm": round(drift * 1e6, 1),
    }


def link_timing(own_tlog: Path) -> dict:
    """When the companion received what ArduCopter SITL sent, over the whole flight: the TIMESYNC
    round trips (eso-offboard's requests and the answers, ms), the gaps between consecutive
    LOCAL_POSITION_NED arrivals (ms) and between the bursts of frames (any frame after a gap
    above 1 ms; the intervals of 4.5-7.5 ms: mean and standard deviation), what the profile's io
    runs (sitl/eso_offboard_sitl/vehicle.py IoRuns) are fitted to."""
    sys.path.insert(0, str(HERE))
    import make_ardusitl_timing as mt

    seconds, mt.SECONDS = mt.SECONDS, math.inf
    try:
        data = mt.timing(own_tlog)
    finally:
        mt.SECONDS = seconds
    rtts = sorted((r - s) * 1e-3 for s, r, _ in data["timesync"])
    pos = data["position"]
    gaps = sorted((b[0] - a[0]) * 1e-3 for a, b in zip(pos, pos[1:], strict=False))
    m = mavutil.mavlink_connection(str(own_tlog))
    arrivals = []
    while True:
        msg = m.recv_match()
        if msg is None:
            break
        if (msg.get_srcSystem(), msg.get_srcComponent()) == mt.VEHICLE:
            arrivals.append(m.timestamp * 1e3)
    bursts = [b - a for a, b in zip(arrivals, arrivals[1:], strict=False) if 4.5 <= b - a <= 7.5]
    mean = sum(bursts) / len(bursts)

    def pct(v: list[float], qs: tuple[float, ...]) -> list[float]:
        return [round(v[int(q * (len(v) - 1))], 3) for q in qs]

    return {
        "timesync_exchanges": len(rtts),
        "rtt_ms_min_p10_p50_p90": [round(rtts[0], 3), *pct(rtts, (0.1, 0.5, 0.9))],
        "arrival_gap_ms_p10_p50_p90": pct(gaps, (0.1, 0.5, 0.9)),
        "burst_interval_ms_mean_std": [
            round(mean, 3),
            round(math.sqrt(sum((b - mean) ** 2 for b in bursts) / len(bursts)), 3),
        ],
    }


EKF_WINDOW_S = 8.0  # the hover's last seconds before the hand-back
EKF_LATENCY_S = 0.015  # the estimate's age at its stamp (profile ardusitl3kg, fitted on the circle)


def error_stats(
    t: list[float], est: list[list[float]], truth_t: list[float], truth: list[list[float]]
) -> dict:
    """The estimator's error (estimate minus the truth ``EKF_LATENCY_S`` before its stamp, the
    window's mean removed) per axis of position (m) and velocity (m/s), columns n, e, d, vn, ve,
    vd: standard deviation, sample-to-sample difference's standard deviation, and the lag (s)
    where its autocorrelation falls below 1/e. ``est`` rows are ``[n, e, d, vn, ve, vd]`` at the
    times ``t`` (stamps, one per sample, in order); ``truth`` alike, denser."""
    from ardusitl_fit import interp

    cols = list(zip(*truth, strict=True))
    err = [
        [e[k] - interp(truth_t, list(cols[k]), ti - EKF_LATENCY_S) for k in range(6)]
        for ti, e in zip(t, est, strict=True)
    ]
    out: dict[str, list[float]] = {"std": [], "diff_std": [], "corr_time_s": []}
    dt = (t[-1] - t[0]) / (len(t) - 1)
    for k in range(6):
        x = [e[k] for e in err]
        m = sum(x) / len(x)
        x = [v - m for v in x]
        var = sum(v * v for v in x) / len(x)
        d = [b - a for a, b in zip(x, x[1:], strict=False)]
        md = sum(d) / len(d)
        out["std"].append(math.sqrt(var))
        out["diff_std"].append(math.sqrt(sum((v - md) ** 2 for v in d) / len(d)))
        lag = next(
            (
                n
                for n in range(1, len(x) // 2)
                if sum(a * b for a, b in zip(x, x[n:], strict=False)) / len(x) < var / math.e
            ),
            len(x) // 2,
        )
        out["corr_time_s"].append(lag * dt)
    return {k: [round(v, 6) for v in vs] for k, vs in out.items()}


def circle_tilt(bin_path: Path) -> dict:
    """The tilt on the ESO circle's tracking (GUIA first + 3 s to last; deg): the attitude targets
    GUIDED received (GUIA), ArduCopter's desired attitude (ATT.DesRoll / DesPitch) and SITL's true
    attitude (SIM), as percentiles 5 / 25 / 50 / 75 / 95 / 99, and how often each is above
    ANGLE_MAX (PARM; ArduCopter's GUIDED attitude path does not hold its targets to it)."""
    r = _records(bin_path, ["GUIA", "ATT", "SIM", "PARM"])
    lo, hi = r["GUIA"][0]["TimeUS"] * 1e-6 + 3.0, r["GUIA"][-1]["TimeUS"] * 1e-6
    angle_max = next(p["Value"] for p in r["PARM"] if p["Name"] == "ANGLE_MAX") / 100.0

    def tilt(roll: float, pitch: float) -> float:
        c = math.cos(math.radians(roll)) * math.cos(math.radians(pitch))
        return math.degrees(math.acos(max(-1.0, min(1.0, c))))

    out: dict = {"angle_max_deg": angle_max}
    for name, typ, keys in (("guia", "GUIA", ("Roll", "Pitch")), ("att_des", "ATT", ("DesRoll", "DesPitch")),
                            ("sim", "SIM", ("Roll", "Pitch"))):  # fmt: skip
        v = sorted(tilt(x[keys[0]], x[keys[1]]) for x in r[typ] if lo <= x["TimeUS"] * 1e-6 <= hi)
        out[f"{name}_deg_p5_p25_p50_p75_p95_p99"] = [
            round(v[int(q * (len(v) - 1))], 2) for q in (0.05, 0.25, 0.5, 0.75, 0.95, 0.99)
        ]
        out[f"{name}_above_angle_max"] = round(sum(t > angle_max + 0.5 for t in v) / len(v), 3)
    return out



def _own_positions(own_tlog: Path, lo: float, hi: float) -> dict[int, list[float]]:
    """The vehicle's LOCAL_POSITION_NED (system 1) in the companion's tlog, by time_boot_ms,
    with ``lo <= t <= hi`` (s), the first of each stamp."""
    m = mavutil.mavlink_connection(str(own_tlog))
    seen: dict[int, list[float]] = {}
    while True:
        msg = m.recv_match(type="LOCAL_POSITION_NED")
        if msg is None:
            return seen
        if msg.get_srcSystem() == 1 and lo <= msg.time_boot_ms * 1e-3 <= hi:
            seen.setdefault(msg.time_boot_ms, [msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz])

def ekf_vertical_std(bin_path: Path, own_tlog: Path) -> dict:
    """The EKF's vertical position error (as :func:`error_stats`) over a longer window: the ESO
    circle's tracking after its 3 s ramp (the GUIDED attitude targets, GUIA, first + 3 s to last),
    to compare with the hover's 8 s (how much of a slow process a window keeps)."""
    r = _records(bin_path, ["SIM2", "GUIA"])
    lo, hi = r["GUIA"][0]["TimeUS"] * 1e-6 + 3.0, r["GUIA"][-1]["TimeUS"] * 1e-6
    sim2 = [x for x in r["SIM2"] if lo - 1.0 <= x["TimeUS"] * 1e-6 <= hi + 0.1]
    seen = _own_positions(own_tlog, lo, hi)
    stamps = sorted(seen)
    stats = error_stats(
        [t * 1e-3 for t in stamps],
        [seen[t] for t in stamps],
        [x["TimeUS"] * 1e-6 for x in sim2],
        [[x["PN"], x["PE"], x["PD"], x["VN"], x["VE"], x["VD"]] for x in sim2],
    )
    return {"window_s": round(hi - lo, 2), "pos_d_std_m": stats["std"][2]}


def ekf_error(bin_path: Path, own_tlog: Path) -> dict:
    """EKF3's LOCAL_POSITION_NED (the companion's own tlog, 100 Hz, its time_boot_ms) against
    SITL's truth (SIM2, 400 Hz, the same boot clock) over the ESO hover's last ``EKF_WINDOW_S``
    before the hand-back to LOITER: :func:`error_stats`."""
    r = _records(bin_path, ["SIM2", "MODE"])
    handback = next(m["TimeUS"] for m in r["MODE"] if m["Mode"] == 5) * 1e-6
    lo, hi = handback - EKF_WINDOW_S, handback
    sim2 = [s for s in r["SIM2"] if lo - 1.0 <= s["TimeUS"] * 1e-6 <= hi + 0.1]
    tt = [s["TimeUS"] * 1e-6 for s in sim2]
    truth = [[s["PN"], s["PE"], s["PD"], s["VN"], s["VE"], s["VD"]] for s in sim2]
    seen = _own_positions(own_tlog, lo, hi)
    stamps = sorted(seen)
    stats = error_stats([s * 1e-3 for s in stamps], [seen[s] for s in stamps], tt, truth)
    return {"window_s": [round(lo, 3), round(hi, 3)], "samples": len(stamps), **stats}


def main(logs: Path) -> None:
    data = {
        "source": "ArduCopter SITL (ArduPilot master 90700977c553, frame +), GPL v3 output; see NOTICE",
        "step_response": step_response(logs / "step_response.BIN"),
        "loiter_handback": loiter_handback(logs / "loiter_handback.BIN"),
        "eso_circle_calm": circle_rms(
            logs / "eso_circle_calm.states.csv",
            logs / "eso_circle_calm.tlog",
            logs / "eso_circle_calm.eso-offboard.tlog",
        ),
    }
    data["eso_circle_calm"]["sample_ages"] = sample_ages(logs / "eso_circle_calm.eso-offboard.tlog")
    data["eso_circle_calm"]["link_timing"] = link_timing(logs / "eso_circle_calm.eso-offboard.tlog")
    data["loiter_handback"]["ekf_error"] = ekf_error(
        logs / "loiter_handback.BIN", logs / "loiter_handback.eso-offboard.tlog"
    )
    data["eso_circle_calm"]["tilt"] = circle_tilt(logs / "eso_circle_calm.BIN")
    data["eso_circle_calm"]["ekf_vertical"] = ekf_vertical_std(
        logs / "eso_circle_calm.BIN", logs / "eso_circle_calm.eso-offboard.tlog"
    )
    (HERE / "ardusitl_logs.json").write_text(json.dumps(data, separators=(",", ":")) + "\n")


if __name__ == "__main__":
    main(Path(sys.argv[1]))
