"""A timestamping UDP relay between the mock (port PV) and the runner (port PR), for S2.

Usage: _relay.py PV PR. Prints ``ready`` once bound; on SIGTERM prints one JSON list of
latencies (s): each LOCAL_POSITION_NED datagram forwarded to the runner -> the first
SET_ATTITUDE_TARGET datagram the runner sends after it (within 20 ms)."""

import json
import select
import signal
import socket
import sys
import time

MSG_LOCAL_POSITION_NED, MSG_SET_ATTITUDE_TARGET = 32, 82


def msgids(data: bytes) -> list[int]:
    ids, i = [], 0
    while i + 10 <= len(data):
        if data[i] == 0xFD:  # MAVLink 2: len, incompat, compat, seq, sys, comp, msgid[3]
            n = data[i + 1]
            ids.append(data[i + 7] | data[i + 8] << 8 | data[i + 9] << 16)
            i += 12 + n + (13 if data[i + 2] & 1 else 0)
        elif data[i] == 0xFE:
            ids.append(data[i + 5])
            i += 8 + data[i + 1]
        else:
            i += 1
    return ids


def main() -> None:
    pv, pr = int(sys.argv[1]), int(sys.argv[2])
    sv = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sv.bind(("127.0.0.1", pv))
    sr = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sr.bind(("127.0.0.1", pr))
    mock_addr = runner_addr = None
    pending = None
    lat: list[float] = []
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    print("ready", flush=True)
    while not stop:
        r, _, _ = select.select([sv, sr], [], [], 0.2)
        for s in r:
            data, addr = s.recvfrom(65536)
            if s is sv:
                mock_addr = addr
                if runner_addr is not None:
                    sr.sendto(data, runner_addr)
                    if MSG_LOCAL_POSITION_NED in msgids(data):
                        pending = time.perf_counter()
            else:
                runner_addr = addr
                if pending is not None and MSG_SET_ATTITUDE_TARGET in msgids(data):
                    dt = time.perf_counter() - pending
                    if dt < 0.02:
                        lat.append(dt)
                    pending = None
                if mock_addr is not None:
                    sv.sendto(data, mock_addr)
    print(json.dumps(lat), flush=True)


if __name__ == "__main__":
    main()
