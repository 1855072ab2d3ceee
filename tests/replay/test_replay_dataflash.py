"""The streaming DataFlash reader against pymavlink's DFReader (the reference it replaces): the
same records, field by field, the same samples and the same replay summary, on the DataFlash cut
and on damaged copies of it; and its memory does not grow with the file."""

from __future__ import annotations

import io
import math
import random
import tracemalloc
from pathlib import Path

import pytest
from pymavlink import DFReader

from eso_offboard.config import load_config
from eso_offboard.core.attitude import normalized, quat_from_euler
from eso_offboard.replay.engine import replay
from eso_offboard.replay.readers import LogData, read_log
from eso_offboard.replay.readers.base import AUTOPILOT_ARDUPILOT
from eso_offboard.replay.readers.dataflash_framing import DataFlashFraming
from eso_offboard.replay.readers.registry import REGISTRY
from eso_offboard.replay.readers.tlog import PARAMS_OF_INTEREST
from eso_offboard.samples import AttitudeSample, ModeSample, PositionSample, ThrustSample

DATA = Path(__file__).resolve().parents[1] / "data"
CUT = (DATA / "copter_sitl_cut.BIN").read_bytes()
TYPES = frozenset(REGISTRY["dataflash"].message_names)
CFG = load_config(None)


def _no_xkq(buf: bytes) -> bytes:
    """The cut with its XKQ type renamed (in its FMT record): attitude must come from ATT."""
    fmt = b"\xa3\x95\x80\x34\x1cXKQ\x00"
    assert buf.count(fmt) == 1
    return buf.replace(fmt, b"\xa3\x95\x80\x34\x1cXKZ\x00")


def _variants() -> dict[str, bytes]:
    rng = random.Random(5)
    junk = bytes(rng.randrange(0, 0xA3) for _ in range(3000))  # no header byte in it
    return {
        "cut": CUT,
        "truncated_mid_record": CUT[:122_540],
        "garbage_inside_and_after": CUT[:100_000] + junk + CUT[100_000:] + junk[:700],
        "no_xkq": _no_xkq(CUT),
    }


VARIANTS = _variants()


def _same(a: object, b: object) -> bool:
    """Equality where NaN equals NaN (logs hold NaN fields)."""
    return repr(a) == repr(b)


def _dfreader_messages(path: Path) -> list[tuple[str, dict[str, object]]]:
    r = DFReader.DFReader_binary(str(path), zero_time_base=False)
    out = []
    while (m := r.recv_match(type=list(TYPES), strict=True)) is not None:
        d = m.to_dict()
        d.pop("mavpackettype")
        out.append((m.get_type(), d))
    r.data_map.close()
    r.filehandle.close()
    return out


def _reference_samples(msgs: list[tuple[str, dict]]) -> tuple[list[object], dict[str, float]]:
    """The samples and parameters by the reader's documented rules, from DFReader's messages."""
    cores = {m["C"] for name, m in msgs if name == "XKF1"}
    core = min(cores)
    use_q = any(name == "XKQ" and m["C"] == core for name, m in msgs)
    params = {
        m["Name"]: float(m["Value"]) for name, m in msgs if name == "PARM" and m["Name"] in PARAMS_OF_INTEREST
    }
    out: list[object] = []
    mode, armed, status = None, False, 0
    for name, m in msgs:
        t = m["TimeUS"] // 1000
        if name == "XKF1" and m["C"] == core:
            out.append(PositionSample(t, (m["PN"], m["PE"], m["PD"]), (m["VN"], m["VE"], m["VD"])))
        elif name == "XKQ" and use_q and m["C"] == core:
            out.append(AttitudeSample(t, normalized((m["Q1"], m["Q2"], m["Q3"], m["Q4"]))))
        elif name == "ATT" and not use_q:
            out.append(
                AttitudeSample(t, quat_from_euler(*(math.radians(m[k]) for k in ("Roll", "Pitch", "Yaw"))))
            )
        elif name == "CTUN":
            out.append(ThrustSample(t, m["ThO"], None))
        elif name in ("MODE", "ARM", "EV", "MSG"):
            if name == "MODE":
                mode = m["Mode"]
            elif name == "ARM":
                armed = bool(m["ArmState"])
            elif name == "EV" and m["Id"] in (10, 11):
                armed = m["Id"] == 10
            elif name == "EV" and m["Id"] in (18, 28):  # LAND_COMPLETE / NOT_LANDED: STANDBY / ACTIVE
                status = 3 if m["Id"] == 18 else 4
            elif name == "MSG" and m["Message"] in ("Arming motors", "Disarming motors"):
                armed = m["Message"] == "Arming motors"
            else:
                continue
            if mode is not None:
                out.append(ModeSample(t, AUTOPILOT_ARDUPILOT, 1 | (128 if armed else 0), mode, status))
    return out, params


@pytest.mark.parametrize("name", list(VARIANTS))
def test_records_samples_and_summary_equal_dfreaders(tmp_path, capfd, name) -> None:
    path = tmp_path / f"{name}.bin"
    path.write_bytes(VARIANTS[name])
    ref = _dfreader_messages(path)
    capfd.readouterr()  # DFReader's complaints about the damage
    framing = DataFlashFraming()
    issues: list[object] = []
    with path.open("rb") as f:  # a 4 KiB window: records straddle its edges many times
        ours = [
            (fmt.name, fmt.decode(b, at)) for _, fmt, b, at in framing.records(f, TYPES, issues.append, 4096)
        ]
    assert len(ours) == len(ref) > 2000 and _same(ours, ref)

    data = read_log(path)
    samples = list(data.samples)
    ref_samples, ref_params = _reference_samples(ref)
    assert _same(samples, ref_samples) and data.info.params == ref_params
    assert any(isinstance(s, AttitudeSample) for s in samples)
    ref_data = LogData(data.info, ref_samples, data.expected)
    assert _same(replay(ref_data, CFG).summary, replay(read_log(path), CFG).summary)


def test_damage_is_reported_with_offsets_and_every_complete_message_kept() -> None:
    buf = VARIANTS["garbage_inside_and_after"]
    issues: list[object] = []
    framing = DataFlashFraming()
    list(framing.records(io.BytesIO(buf), frozenset(), issues.append))
    clean = DataFlashFraming()
    list(clean.records(io.BytesIO(CUT), frozenset(), lambda i: None))
    assert framing.counts == clean.counts  # the record split by the garbage's start is whole
    (inside, tail) = issues
    # the record cut at 100 000 is completed by 12 junk bytes; its own last 12 bytes follow the
    # junk, then the next record (at 100 012 in the cut)
    assert (inside.kind, inside.offset, inside.length) == ("garbage", 100_012, 3000)
    assert tail.kind == "garbage" and tail.offset == len(buf) - 700 and tail.length == 700

    # random bytes that start like an FMT record redefining XKF1 (type 44) are damage, not a format
    at = 100_012  # a record boundary
    fake = b"\xa3\x95\x80\x2c\x10" + bytes((200 + i) % 256 for i in range(84))
    issues.clear()
    damaged = DataFlashFraming()
    list(damaged.records(io.BytesIO(CUT[:at] + fake + CUT[at:]), frozenset(), issues.append))
    assert damaged.counts == clean.counts and damaged.formats[44].name == "XKF1"
    assert [(i.kind, i.offset, i.length) for i in issues] == [("garbage", at, len(fake))]

    cut = VARIANTS["truncated_mid_record"]
    issues.clear()
    list(DataFlashFraming().records(io.BytesIO(cut), frozenset(), issues.append))
    assert [(i.kind, i.offset, i.length) for i in issues] == [("truncated", 122_523, 17)]
    assert "ATT needs 36 bytes" in issues[0].detail


def test_memory_is_the_window_not_the_file() -> None:
    """Ten copies of the cut (2.4 MB) read through a 64 KiB window peak like one copy does: the
    records are not held, the buffer does not grow."""

    def peak(buf: bytes) -> tuple[int, int]:
        tracemalloc.start()
        framing = DataFlashFraming()
        n = sum(1 for _ in framing.records(io.BytesIO(buf), TYPES, lambda i: None, chunk=1 << 16))
        top = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        return n, top

    n1, one = peak(CUT)
    n10, ten = peak(CUT * 10)
    assert n10 == 10 * n1 and ten < one + 50_000 and ten < 1_000_000  # the copies: 2.4 MB
