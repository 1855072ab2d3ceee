"""STATUSTEXT as MAVLink chunks it (common.xml STATUSTEXT ``id`` / ``chunk_seq``): a long
supervisor message reaches a ground station whole, reassembled the way receivers do."""

from __future__ import annotations

import os

import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import ardupilotmega as mavlink2  # noqa: E402

from eso_offboard.link.protocol import statustext_chunks  # noqa: E402
from eso_offboard.runner.telemetry import GroundStation  # noqa: E402


class Wire:
    """Encodes every chunk with pymavlink and decodes it again, as a ground station sees it."""

    def __init__(self) -> None:
        self.mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=191)
        self.heard: list[mavlink2.MAVLink_statustext_message] = []

    def send_statustext(self, text: bytes, severity: int, chunk_id: int = 0, chunk_seq: int = 0) -> None:
        frame = self.mav.statustext_encode(severity, text, chunk_id, chunk_seq).pack(self.mav)
        self.heard.append(mavlink2.MAVLink(None).parse_char(frame))


def reassemble(msgs: list) -> list[str]:
    """Receivers' rule: id 0 is a whole text; otherwise chunks of one id in chunk_seq order until
    one is shorter than 50 bytes."""
    texts, parts = [], {}
    for m in msgs:
        text = m.text if isinstance(m.text, str) else m.text.decode()
        if m.id == 0:
            texts.append(text)
            continue
        parts.setdefault(m.id, []).append((m.chunk_seq, text))
        if len(text.encode()) < 50:
            texts.append("".join(t for _, t in sorted(parts.pop(m.id))))
    return texts


@pytest.mark.parametrize("n", [10, 45, 46, 95, 120, 145, 190])
def test_a_text_of_any_length_reaches_the_ground_station_whole(n: int) -> None:
    wire = Wire()
    gcs = GroundStation(wire, rate_hz=10.0)
    text = ("engage refused: vehicle disarmed; the hover point is 0.5 m below the fence " * 3)[:n]
    gcs.say(text)
    gcs.say("short")
    assert reassemble(wire.heard) == [f"eso: {text}", "eso: short"]
    ids = {m.id for m in wire.heard[:-1]}
    if len(wire.heard) > 2:  # chunked: one non-zero id, chunk_seq counting from 0
        assert len(ids) == 1 and 0 not in ids
        assert [m.chunk_seq for m in wire.heard[:-1]] == list(range(len(wire.heard) - 1))
    else:
        assert ids == {0}
    assert wire.heard[-1].id == 0 and wire.heard[-1].chunk_seq == 0


def test_consecutive_long_texts_get_different_ids_and_an_overlong_one_is_cut_visibly() -> None:
    wire = Wire()
    gcs = GroundStation(wire, rate_hz=10.0)
    gcs.say("a" * 80)
    gcs.say("b" * 80)
    assert len({m.id for m in wire.heard}) == 2
    chunks = statustext_chunks("x" * 500)
    assert len(chunks) == 4 and chunks[-1].endswith(b"...") and all(len(c) <= 50 for c in chunks)
