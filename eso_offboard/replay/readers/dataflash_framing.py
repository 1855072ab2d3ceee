"""Framing of DataFlash ``.bin`` files: the FMT table, records, resynchronisation, byte offsets.

A DataFlash log (ArduPilot ``libraries/AP_Logger``, record layout in ``LogStructure.h``) is a
sequence of records ``0xA3 0x95 type payload``, with no file header, no CRC and no timestamp in
the framing. A record's full length (header included) and its payload layout come from the FMT
record (type 128) that defines ``type``: ``Type B, Length B, Name n, Format N, Columns Z``
(89 bytes). The log defines every type, FMT included, with FMT records of its own.

Framing follows the rules of pymavlink's DFReader indexer (``dfindexer.c``), so both see the same
records in the same log:

- at each offset, a record starts when the two header bytes match and the type's length is
  known (from an FMT seen earlier in the file); otherwise the byte is skipped;
- an FMT record sets its type's length as soon as it is met. It must be plausible: a length of
  at least 3, a name of 1-4 letters, digits or ``_``, a format and columns of printable ASCII;
  anything else that starts like an FMT record is damage, skipped a byte at a time (DFReader's
  indexer takes any FMT with a length of at least 3, so random bytes could redefine a type);
- a record is taken whole: its payload is not checked (DataFlash has none to check with).

Damage (docs/quality.md R11: every complete record is kept, damage is reported with its byte
offset): a stretch of skipped bytes is one ``garbage`` issue (``truncated`` when it is the
file's last, shorter than 528 bytes: a cut-off or padded last block, as ArduPilot's block
logging leaves); a last record that runs past the end of the file is ``truncated``.

The file is read through a window of ``chunk`` bytes (a record is at most 255): memory does not
grow with the file, and only the wanted types are decoded.
"""

from __future__ import annotations

import re
import struct
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import BinaryIO

from eso_offboard.replay.readers.base import IntegrityIssue

HEAD = b"\xa3\x95"
FMT_TYPE = 0x80
FMT_LEN = 89  # 3 header bytes + Type B, Length B, Name char[4], Format char[16], Columns char[64]
_FMT_BODY = struct.Struct("<BB4s16s64s")
# a plausible FMT record (each field up to its first NUL): its Name, its Format and Columns
_NAME = re.compile(rb"[A-Za-z0-9_]{1,4}")
_PRINTABLE = re.compile(rb"[!-~]*")
_TAIL_BLOCK = 528  # a shorter stretch at the end of the file is a cut-off/padded block, not garbage
_MARGIN = 512  # more than one record (255 bytes) past every decision point, or the end of the file
CHUNK_BYTES = 1 << 20

# Format character -> (struct code, divisor of the raw value). LogStructure.h: ``c C e E`` are the
# value x 100 (int16, uint16, int32, uint32), ``L`` latitude/longitude in degrees x 1e7, ``M`` the
# flight mode (uint8), ``a`` int16[32], ``n N Z`` char[4] / [16] / [64]; ``g`` (half float) is
# pymavlink's (DFReader's format table).
FORMAT_CHARS: dict[str, tuple[str, float | None]] = {
    "a": ("32h", None),
    "b": ("b", None),
    "B": ("B", None),
    "h": ("h", None),
    "H": ("H", None),
    "i": ("i", None),
    "I": ("I", None),
    "f": ("f", None),
    "d": ("d", None),
    "g": ("e", None),
    "n": ("4s", None),
    "N": ("16s", None),
    "Z": ("64s", None),
    "c": ("h", 100.0),
    "C": ("H", 100.0),
    "e": ("i", 100.0),
    "E": ("I", 100.0),
    "L": ("i", 1e7),
    "M": ("B", None),
    "q": ("q", None),
    "Q": ("Q", None),
}


def _text(raw: bytes) -> str:
    """A char[] field: up to its first NUL, UTF-8 (else Latin-1, which decodes any byte)."""
    raw = raw.split(b"\0", 1)[0]
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        return raw.decode("latin-1")


@dataclass(slots=True)
class Format:
    """One message type as an FMT record defines it; ``error`` says why it cannot be decoded
    (an unknown format character, a length that does not match the format), else ``""``."""

    type: int
    name: str
    length: int  # whole record, header included
    format: str
    columns: list[str]
    error: str = ""
    _struct: struct.Struct | None = field(default=None, repr=False)
    _post: list[tuple[int, float | None, int]] = field(default_factory=list, repr=False)

    def __post_init__(self) -> None:
        codes = []
        for c in self.format:
            if c not in FORMAT_CHARS:
                self.error = f"unknown format character {c!r} in {self.name} format {self.format!r}"
                return
            codes.append(FORMAT_CHARS[c][0])
        st = struct.Struct("<" + "".join(codes))
        if st.size != self.length - 3:
            self.error = f"{self.name}: FMT says {self.length} bytes, format {self.format!r} is {st.size + 3}"
            return
        if len(self.columns) != len(self.format):
            self.error = f"{self.name}: {len(self.columns)} columns for {len(self.format)} format characters"
            return
        self._struct = st
        # per column: (first value index, divisor, value count)
        at = 0
        for c in self.format:
            n = 32 if c == "a" else 1
            self._post.append((at, FORMAT_CHARS[c][1], n))
            at += n

    def column_offset(self, column: str) -> int | None:
        """Byte offset of ``column`` in a record (header included), or None."""
        if self.error or column not in self.columns:
            return None
        i = self.columns.index(column)
        return 3 + struct.calcsize("<" + "".join(FORMAT_CHARS[c][0] for c in self.format[:i]))

    def decode(self, buf: bytes, at: int) -> dict[str, object]:
        """The fields of the record at ``buf[at]`` (its header), scaled (``c C e E L``) and
        strings decoded; ValueError when the format cannot be decoded."""
        if self._struct is None:
            raise ValueError(self.error)
        raw = self._struct.unpack_from(buf, at + 3)
        out: dict[str, object] = {}
        for name, (i, div, n) in zip(self.columns, self._post, strict=True):
            v = raw[i]
            if n > 1:
                out[name] = raw[i : i + n]
            elif div is not None:
                out[name] = v / div
            elif type(v) is bytes:
                out[name] = _text(v)
            else:
                out[name] = v
        return out


class DataFlashFraming:
    """Splits a DataFlash stream into records (see the module docstring); after a pass,
    ``formats`` is the FMT table and ``counts`` the complete records of each type id."""

    def __init__(self) -> None:
        self.formats: dict[int, Format] = {}
        self.counts = [0] * 256
        self.format_errors: Counter[str] = Counter()  # wanted types whose FMT cannot be decoded

    def counts_by_name(self) -> Counter[str]:
        """Records by message name (the FMT table at the end of the pass)."""
        fmts = self.formats
        return Counter({fmts[t].name: n for t, n in enumerate(self.counts) if n and t in fmts})

    def records(
        self,
        f: BinaryIO,
        want: frozenset[str],
        on_issue: Callable[[IntegrityIssue], None],
        chunk: int = CHUNK_BYTES,
    ) -> Iterator[tuple[int, Format, bytes, int]]:
        """Yield ``(file_offset, format, buf, at)`` for every complete record of a type named in
        ``want``, in file order: the record is ``buf[at : at + format.length]`` (valid until the
        next step). Every record is counted; damage goes to ``on_issue``."""
        lengths = [0] * 256
        lengths[FMT_TYPE] = FMT_LEN  # assumed until the log's own FMT for FMT is read
        wanted = [False] * 256
        counts = self.counts
        chunk = max(chunk, 4 * _MARGIN)
        buf, base, eof = b"", 0, False
        p = n = 0
        gap = -1  # file offset where the current stretch of skipped bytes began
        while True:
            if n - p < _MARGIN and not eof:
                data, eof = _read(f, chunk)
                buf, base = buf[p:] + data, base + p
                p, n = 0, len(buf)
            if n - p < 3:
                break
            if buf[p] != 0xA3 or buf[p + 1] != 0x95:
                if gap < 0:
                    gap = base + p
                q = buf.find(HEAD, p + 1)
                p = q if q >= 0 else (n if eof else n - 1)  # a 0xA3 last may start a header
                continue
            t = buf[p + 2]
            if t == FMT_TYPE and p + FMT_LEN <= n:  # (a shorter rest of the file is cut off)
                if not self._define(buf, p, wanted, want):
                    gap = base + p if gap < 0 else gap
                    p += 1
                    continue
                lengths[buf[p + 3]] = buf[p + 4]
            ln = lengths[t]
            if ln == 0:  # a type no FMT has defined (yet): not a record
                gap = base + p if gap < 0 else gap
                p += 1
                continue
            if gap >= 0:
                _report_gap(on_issue, gap, base + p, None)
                gap = -1
            if p + ln > n:  # only at the end of the file (the margin is longer than a record)
                name = self.formats[t].name if t in self.formats else f"type {t}"
                what = f"last record cut off ({name} needs {ln} bytes, {n - p} left)"
                on_issue(IntegrityIssue("truncated", base + p, n - p, what))
                return
            counts[t] += 1
            if wanted[t]:
                yield base + p, self.formats[t], buf, p
            p += ln
        if gap < 0 and p < n:
            gap = base + p
        if gap >= 0:
            _report_gap(on_issue, gap, base + n, base + n)

    def _define(self, buf: bytes, p: int, wanted: list[bool], want: frozenset[str]) -> bool:
        """Add (or replace) the format the FMT record at ``buf[p]`` defines; False when it is
        not a plausible FMT record (damage that starts like one)."""
        ftype, flen, name, fmt, cols = _FMT_BODY.unpack_from(buf, p + 3)
        name, fmt, cols = (v.split(b"\0", 1)[0] for v in (name, fmt, cols))
        if flen < 3 or not (
            _NAME.fullmatch(name) and _PRINTABLE.fullmatch(fmt) and _PRINTABLE.fullmatch(cols)
        ):
            return False
        name_s, fmt_s, cols_s = name.decode(), fmt.decode(), cols.decode()
        columns = cols_s.split(",") if cols_s else []
        cur = self.formats.get(ftype)
        key = (flen, name_s, fmt_s, columns)
        if cur is not None and (cur.length, cur.name, cur.format, cur.columns) == key:
            return True  # the same definition again (logs repeat their FMT records)
        new = Format(ftype, name_s, flen, fmt_s, columns)
        if new.error and name_s in want:
            self.format_errors[new.error] += 1
        self.formats[ftype] = new
        wanted[ftype] = name_s in want
        return True


def _read(f: BinaryIO, size: int) -> tuple[bytes, bool]:
    """Up to ``size`` bytes, and whether the stream has ended."""
    parts, got = [], 0
    while got < size:
        part = f.read(size - got)
        if not part:
            return b"".join(parts), True
        parts.append(part)
        got += len(part)
    return b"".join(parts), False


def _report_gap(on_issue: Callable[[IntegrityIssue], None], a: int, b: int, size: int | None) -> None:
    """Skipped bytes ``[a, b)``; ``size`` is the file's size when the stretch runs to its end."""
    if b <= a:
        return
    kind, what = "garbage", "skipped to the next message"
    if size is not None:
        kind = "truncated" if b - a < _TAIL_BLOCK else "garbage"
        what = "a cut-off or padded last block" if kind == "truncated" else "none from here to the end"
    on_issue(IntegrityIssue(kind, a, b - a, f"{b - a} bytes without a DataFlash message: {what}"))
