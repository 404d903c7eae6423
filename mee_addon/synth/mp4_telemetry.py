"""Adding a GoPro telemetry track (``meta``/``gpmd``) and settings to an MP4 that OpenCV wrote.

OpenCV's writer has no way to add a data track, so the boxes are written here. The file
keeps its bytes up to the old index, whose box is renamed ``free`` so that every existing
sample offset stays valid; the payloads follow in their own ``mdat``, then a new ``moov``
with the old tracks, the telemetry track and a ``udta/GPMF`` box of settings, as GoPro
cameras lay them out. Decoders skip the ``free`` box and read the new index.
"""

from __future__ import annotations

import os
import struct

from ..errors import OutputError

#: Telemetry track clock: milliseconds, as GoPro's meta tracks use.
TIMESCALE = 1000


def box(kind: str, *parts: bytes) -> bytes:
    body = b"".join(parts)
    return struct.pack(">I4s", 8 + len(body), kind.encode("latin-1")) + body


def full_box(kind: str, version: int, flags: int, *parts: bytes) -> bytes:
    return box(kind, struct.pack(">I", (version << 24) | flags), *parts)


def _top_level(data: bytes) -> list[tuple[str, int, int]]:
    """(type, start, end) of the file's top-level boxes."""
    out, offset = [], 0
    while offset + 8 <= len(data):
        size, kind = struct.unpack_from(">I4s", data, offset)
        if size == 1:
            size = struct.unpack_from(">Q", data, offset + 8)[0]
        size = size or len(data) - offset
        out.append((kind.decode("latin-1"), offset, offset + size))
        offset += size
    return out


def _children(data: bytes, start: int, end: int) -> list[tuple[str, bytes]]:
    out = []
    while start + 8 <= end:
        size, kind = struct.unpack_from(">I4s", data, start)
        out.append((kind.decode("latin-1"), data[start:start + size]))
        start += size
    return out


def _movie_header(mvhd: bytes, next_track: int) -> tuple[bytes, int]:
    """mvhd with the next track id set, and the movie's timescale."""
    body = bytearray(mvhd)
    timescale = struct.unpack_from(">I", body, 28 if body[8] == 1 else 20)[0]
    struct.pack_into(">I", body, len(body) - 4, next_track)
    return bytes(body), timescale


def _telemetry_trak(track_id: int, durations_ms: list[int], sizes: list[int], first_offset: int,
                    movie_timescale: int) -> bytes:
    total_ms = sum(durations_ms)
    movie_duration = total_ms * movie_timescale // TIMESCALE
    identity = struct.pack(">9i", 0x10000, 0, 0, 0, 0x10000, 0, 0, 0, 0x40000000)
    tkhd = full_box("tkhd", 0, 0, struct.pack(">IIIII", 0, 0, track_id, 0, movie_duration), b"\0" * 8,
                    struct.pack(">hhhh", 0, 0, 0, 0), identity, struct.pack(">II", 0, 0))
    mdhd = full_box("mdhd", 0, 0, struct.pack(">IIIIHH", 0, 0, TIMESCALE, total_ms, 0x55C4, 0))
    hdlr = full_box("hdlr", 0, 0, struct.pack(">I4s", 0, b"meta"), b"\0" * 12, b"GoPro MET\0")
    dinf = box("dinf", full_box("dref", 0, 0, struct.pack(">I", 1), full_box("url ", 0, 1)))
    entry = box("gpmd", b"\0" * 6, struct.pack(">H", 1))
    runs: list[list[int]] = []
    for duration in durations_ms:
        if runs and runs[-1][1] == duration:
            runs[-1][0] += 1
        else:
            runs.append([1, duration])
    offsets, offset = [], first_offset
    for size in sizes:
        offsets.append(offset)
        offset += size
    stbl = box(
        "stbl",
        full_box("stsd", 0, 0, struct.pack(">I", 1), entry),
        full_box("stts", 0, 0, struct.pack(">I", len(runs)), b"".join(struct.pack(">II", *r) for r in runs)),
        full_box("stsc", 0, 0, struct.pack(">IIII", 1, 1, 1, 1)),
        full_box("stsz", 0, 0, struct.pack(">II", 0, len(sizes)), b"".join(struct.pack(">I", s) for s in sizes)),
        full_box("stco", 0, 0, struct.pack(">I", len(offsets)), b"".join(struct.pack(">I", o) for o in offsets)),
    )
    minf = box("minf", full_box("nmhd", 0, 0), dinf, stbl)
    return box("trak", tkhd, box("mdia", mdhd, hdlr, minf))


def add_telemetry(path: str | os.PathLike, payloads: list[bytes], durations_ms: list[int],
                  settings: bytes | None = None) -> None:
    """Append ``payloads`` (one MP4 sample each, lasting ``durations_ms``) as a gpmd track and
    ``settings`` (GPMF KLV) as ``udta/GPMF``; either may be empty. Rewrites ``path`` in place,
    so call it on a file still being built."""
    path = os.fspath(path)
    with open(path, "rb") as file:
        data = bytearray(file.read())
    moovs = [(s, e) for kind, s, e in _top_level(data) if kind == "moov"]
    if len(moovs) != 1:
        raise OutputError(f"{path}: expected one MP4 index, found {len(moovs)}")
    start, end = moovs[0]
    children = _children(data, start + 8, end)
    traks = [body for kind, body in children if kind == "trak"]
    mvhd, timescale = _movie_header(next(body for kind, body in children if kind == "mvhd"), len(traks) + 2)
    udta = [body for kind, body in children if kind == "udta"]
    udta_children = [b for _, b in _children(udta[0], 8, len(udta[0]))] if udta else []
    if settings:
        udta_children.append(box("GPMF", settings))
    data[start + 4:start + 8] = b"free"
    tail = bytearray()
    new_traks = list(traks)
    if payloads:
        mdat_at = len(data)
        tail += box("mdat", *payloads)
        new_traks.append(_telemetry_trak(len(traks) + 1, durations_ms, [len(p) for p in payloads], mdat_at + 8, timescale))
    tail += box("moov", mvhd, *new_traks, box("udta", *udta_children) if udta_children else b"")
    if len(data) + len(tail) >= 2**32:
        raise OutputError(f"{path}: a synthetic take over 4 GB is not supported")
    with open(path, "wb") as file:
        file.write(data + tail)
