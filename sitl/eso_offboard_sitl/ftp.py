"""MAVLink FTP (FILE_TRANSFER_PROTOCOL) of the mock: a server with an empty file system.

Real autopilots serve files (parameters as ``@PARAM/param.pck``, logs) over MAVLink FTP, and
ground stations such as MAVProxy try it before the PARAM protocol. The mock has no files: every
request that names a path is answered NAK ``FileNotFound``, so a client falls back to the PARAM
protocol at once instead of after its FTP timeout. Payload layout and codes from the MAVLink FTP
specification (https://mavlink.io/en/services/ftp.html).
"""

from __future__ import annotations

import struct

HEADER = struct.Struct("<HBBBBBBI")  # seq, session, opcode, size, req_opcode, burst_complete, pad, offset
PAYLOAD_LEN = 251

OP_TERMINATE_SESSION, OP_RESET_SESSIONS = 1, 2
OP_LIST_DIRECTORY, OP_OPEN_FILE_RO, OP_READ_FILE = 3, 4, 5
OP_WRITE_FILE, OP_REMOVE_FILE, OP_REMOVE_DIRECTORY, OP_OPEN_FILE_WO = 7, 8, 10, 11
OP_TRUNCATE_FILE, OP_RENAME, OP_CALC_FILE_CRC32, OP_BURST_READ_FILE = 12, 13, 14, 15
OP_LIST_DIRECTORY_WITH_TIME = 16
OP_ACK, OP_NAK = 128, 129
ERR_INVALID_SESSION, ERR_UNKNOWN_COMMAND, ERR_FILE_NOT_FOUND = 4, 7, 10

_NO_SUCH_PATH = {
    OP_LIST_DIRECTORY,
    OP_LIST_DIRECTORY_WITH_TIME,
    OP_OPEN_FILE_RO,
    OP_OPEN_FILE_WO,
    OP_REMOVE_FILE,
    OP_REMOVE_DIRECTORY,
    OP_TRUNCATE_FILE,
    OP_RENAME,
    OP_CALC_FILE_CRC32,
}
_NO_SESSION = {OP_READ_FILE, OP_BURST_READ_FILE, OP_WRITE_FILE}  # no file can be open


def reply(request: bytes) -> bytes | None:
    """The reply payload (251 bytes) to one request payload; None for a non-request."""
    if len(request) < HEADER.size:
        return None
    seq, session, opcode, _, _, _, _, _ = HEADER.unpack_from(request)
    if opcode == 0 or opcode >= OP_ACK:  # OP_None, or a reply from another server
        return None
    if opcode in (OP_TERMINATE_SESSION, OP_RESET_SESSIONS):
        code, data = OP_ACK, b""
    elif opcode in _NO_SUCH_PATH:
        code, data = OP_NAK, bytes([ERR_FILE_NOT_FOUND])
    elif opcode in _NO_SESSION:
        code, data = OP_NAK, bytes([ERR_INVALID_SESSION])
    else:  # create file/directory and anything newer: this server cannot
        code, data = OP_NAK, bytes([ERR_UNKNOWN_COMMAND])
    head = HEADER.pack((seq + 1) % 65536, session, code, len(data), opcode, 0, 0, 0)
    return (head + data).ljust(PAYLOAD_LEN, b"\0")
