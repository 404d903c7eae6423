"""The head camera's video: what the file holds (frames, rate, clocks, telemetry) and its frames.

The facts come from the MP4's own index (the ``moov`` box) rather than from a decoder: the
video track's sample table gives the exact frame count and rate without decoding, ``mvhd``
and the ``tmcd`` track give the camera's clocks for a first guess at synchronisation, and
GoPro's ``gpmd`` track gives the IMU. Parsing the boxes ourselves avoids an ffprobe binary,
which a Blender extension cannot ship. OpenCV is used only to decode frames.

Times are seconds on the video's clock: 0 at the first frame, frame i at i / fps (GoPro
records at a constant rate; edit lists are not applied).
"""

from __future__ import annotations

import datetime
import os
import struct
from collections.abc import Iterator
from dataclasses import dataclass
from fractions import Fraction

import cv2
import numpy as np

from ..errors import InputError
from . import gpmf

_MP4_EPOCH = datetime.datetime(1904, 1, 1, tzinfo=datetime.UTC)
_TOP_LEVEL = {"ftyp", "moov", "mdat", "free", "skip", "wide", "uuid", "pnot", "meta"}
_FIX_COPY = ("Copy the file again from the camera's card; if the recording itself was cut "
             "short (flat battery, full card), repair it with the camera maker's tool first")
_FIX_MP4 = "Use the MP4 or MOV file as the camera wrote it, or convert the video to MP4"
_SEEK_MARGIN = 4  # frames; OpenCV's seek lands at most one frame late


@dataclass(frozen=True)
class VideoInfo:
    """What ``inspect`` reports about a video, read from the container without decoding."""

    path: str
    frames: int
    fps: float
    width: int
    height: int
    duration_s: float
    creation_time: datetime.datetime | None  # mvhd; GoPros keep local time, labelled UTC here
    timecode: str | None  # HH:MM:SS:FF of the first frame (";" before FF if drop-frame)
    timecode_s: float | None  # the same instant in seconds since midnight, on the real clock
    stabilised: bool | None
    telemetry: dict[str, dict[str, float]]  # {stream: {"samples": n, "rate_hz": r}}
    image_turn_deg: np.ndarray | None  # IORI's angle per sample, where the file has IORI


@dataclass(frozen=True, eq=False)
class TelemetryStream:
    """One GPMF stream over the whole clip.

    ``values`` are in ``units`` after SCAL. ``frame`` says which axes they are in: "camera"
    is the project's OpenCV camera frame (x right, y down, z forward), used for ACCL and GYRO
    when their column order is known; "stored" keeps the order the camera wrote. ``axes_order``
    is that stored order (GoPro's ORIN, e.g. "ZXY" for a HERO5: column 0 is GoPro's Z = up),
    or None where unknown. ACCL is what the sensor reads, gravity included: a camera at rest
    reads 9.81 m/s² upward (-y), unlike the watches' gravity-free ``ImuStream.accel_ms2``.
    CORI/IORI are unit quaternions (x, y, z, w); GRAV unit vectors (see gpmf.physical_values).
    """

    name: str
    time_s: np.ndarray  # (N,)
    values: np.ndarray  # (N, k)
    units: str | None
    label: str | None  # the camera's own description (STNM)
    axes_order: str | None
    frame: str


@dataclass(frozen=True)
class _Track:
    handler: str  # "vide", "soun", "tmcd", "meta"
    format: str  # the sample entry's code: "avc1", "hvc1", "tmcd", "gpmd", ...
    entry: bytes  # the sample entry's body, for format-specific fields
    timescale: int
    durations: np.ndarray  # per sample, in timescale ticks
    sizes: np.ndarray  # per sample, bytes
    offsets: np.ndarray  # per sample, byte offset in the file

    @property
    def duration_s(self) -> float:
        return float(self.durations.sum()) / self.timescale


@dataclass(frozen=True)
class _Movie:
    path: str
    tracks: list[_Track]
    created: datetime.datetime | None
    udta: dict[str, bytes]

    def track(self, handler: str, fmt: str | None = None) -> _Track | None:
        """The matching track with the most samples (GoPro has one of each)."""
        found = [t for t in self.tracks if t.handler == handler and fmt in (None, t.format)]
        return max(found, key=lambda t: t.sizes.size, default=None)

    def video(self) -> _Track:
        video = self.track("vide")
        if video is None or video.sizes.size == 0:
            raise InputError(self.path, "the video has no frames",
                             "Record again, or pick the file that holds the recording")
        return video


def probe_video(path: str | os.PathLike) -> VideoInfo:
    """Frames, rate, size, clocks, stabilisation and telemetry streams of an MP4/MOV."""
    movie = _open_movie(path)
    video = movie.video()
    width, height = struct.unpack_from(">HH", video.entry, 24)
    timecode = _timecode(movie)
    chunks = _gpmf_chunks(movie)
    spans = _payload_spans(movie, video.duration_s)
    telemetry = _telemetry_summary(chunks, spans)
    iori = read_telemetry(path)["IORI"].values if "IORI" in telemetry else None
    return VideoInfo(
        path=movie.path,
        frames=int(video.sizes.size),
        fps=float(_fps(video)),
        width=width,
        height=height,
        duration_s=video.duration_s,
        creation_time=movie.created,
        timecode=timecode[0] if timecode else None,
        timecode_s=timecode[1] if timecode else None,
        stabilised=gpmf.stabilisation(_settings(movie), iori),
        telemetry=telemetry,
        image_turn_deg=gpmf.turn_angles_deg(iori) if iori is not None else None,
    )


def read_telemetry(path: str | os.PathLike) -> dict[str, TelemetryStream]:
    """Every numeric GPMF stream (ACCL, GYRO, CORI, GRAV, ...), timed on the video's clock.

    Streams of complex or text samples (a drone's battery records, GPS time strings) are
    counted by ``probe_video`` but not returned here. A file without GPMF gives {}.
    """
    movie = _open_movie(path)
    starts, ends = _payload_spans(movie, movie.video().duration_s)
    default_orin = gpmf.DEFAULT_ORIN.get(movie.udta.get("FIRM", b"")[:3].decode("latin-1"))
    streams: dict[str, list[tuple[int, gpmf.StreamChunk]]] = {}
    for payload, chunks in enumerate(_gpmf_chunks(movie)):
        for chunk in chunks:
            if chunk.numeric:
                streams.setdefault(chunk.stream, []).append((payload, chunk))
    return {name: _assemble(movie.path, name, parts, starts, ends, default_orin)
            for name, parts in streams.items()}


def iter_frames(path: str | os.PathLike, every: int = 1,
                size: tuple[int, int] | None = None) -> Iterator[tuple[int, float, np.ndarray]]:
    """Yield (index, time_s, BGR uint8 frame) for every ``every``-th frame, resized to
    ``size`` = (width, height) if given; raise InputError where decoding stops early."""
    if every < 1 or (size is not None and min(size) < 1):
        raise ValueError(f"every must be >= 1 and size positive, got {every}, {size}")
    movie = _open_movie(path)
    video = movie.video()
    frames, fps = int(video.sizes.size), float(_fps(video))
    capture = _capture(movie.path)
    try:
        for index in range(frames):
            if index % every:
                ok = capture.grab()
            else:
                ok, image = capture.read()
            if not ok:
                raise InputError(movie.path, f"decoding stopped at frame {index} of {frames}",
                                 _FIX_COPY, frame=index)
            if index % every == 0:
                yield index, index / fps, _resized(image, size)
    finally:
        capture.release()


def read_frame(path: str | os.PathLike, index: int) -> np.ndarray:
    """One BGR uint8 frame by index, for previews and picking frames without a full decode."""
    movie = _open_movie(path)
    video = movie.video()
    frames = int(video.sizes.size)
    if not 0 <= index < frames:
        raise InputError(movie.path, f"frame {index} is outside the video's 0..{frames - 1}",
                         "Pick a frame inside the clip", frame=index)
    capture = _capture(movie.path)
    try:
        skipped = index - _seek_before(capture, index, _fps(video))
        image = capture.read()[1] if all(capture.grab() for _ in range(skipped)) else None
    finally:
        capture.release()
    if image is None:
        raise InputError(movie.path, f"frame {index} could not be decoded", _FIX_COPY,
                         frame=index)
    return image


def inspect_video(path: str | os.PathLike) -> dict:
    """The ``inspect --json`` report of a video: plain JSON types, keys as the CLI documents."""
    info = probe_video(path)
    return {
        "frames": info.frames,
        "fps": info.fps,
        "width": info.width,
        "height": info.height,
        "duration_s": info.duration_s,
        "creation_time": info.creation_time.isoformat() if info.creation_time else None,
        "timecode": info.timecode,
        "stabilised": info.stabilised,
        "telemetry": info.telemetry,
        "stabilisation": _stabilisation_report(info),
    }


def _stabilisation_report(info: VideoInfo) -> dict:
    """What says the picture was stabilised, and how far IORI turned it."""
    turned = info.image_turn_deg
    report: dict = {"stabilised": info.stabilised, "image_turn": "IORI" if turned is not None else None}
    if turned is not None and len(turned):
        report.update(image_turn_median_deg=round(float(np.median(turned)), 3), image_turn_max_deg=round(float(turned.max()), 3))
    report["orientation_streams"] = [k for k in ("CORI", "IORI", "GRAV") if k in info.telemetry]
    return report


# --- the MP4 index -----------------------------------------------------------------------


def _open_movie(path: str | os.PathLike) -> _Movie:
    """Read and check the MP4's index, turning every way a file can be wrong into InputError."""
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise InputError(path, "file not found", "Check the path and that the drive is attached")
    file_size = os.path.getsize(path)
    with open(path, "rb") as file:
        moov = _read_moov(path, file, file_size)
    try:
        movie = _parse_moov(path, moov)
    except (struct.error, ValueError, IndexError, KeyError) as exc:
        raise InputError(path, f"the MP4 index is damaged ({exc})", _FIX_COPY) from exc
    needed = max((int((t.offsets + t.sizes).max()) for t in movie.tracks if t.sizes.size),
                 default=0)
    if needed > file_size:  # an index written first, then the data cut off
        raise InputError(path, f"the file is cut short: its index points to byte {needed}, "
                         f"the file has {file_size}", _FIX_COPY)
    return movie


def _read_moov(path: str, file, file_size: int) -> bytes:
    """The bytes of the top-level moov box; walks box headers only, so big files cost nothing."""
    if file_size == 0:
        raise InputError(path, "the file is empty", _FIX_COPY)
    if file_size < 8:  # shorter than one box header
        raise InputError(path, "this is not an MP4/MOV video", _FIX_MP4)
    offset = 0
    while offset + 8 <= file_size:
        file.seek(offset)
        header = file.read(16)
        size, kind = struct.unpack_from(">I4s", header)
        kind = kind.decode("latin-1")
        if offset == 0 and kind not in _TOP_LEVEL:
            raise InputError(path, "this is not an MP4/MOV video", _FIX_MP4)
        header_size = 16 if size == 1 else 8
        size = struct.unpack_from(">Q", header, 8)[0] if size == 1 else size or file_size - offset
        if size < header_size or offset + size > file_size:
            raise InputError(path, f"the file is cut short: its '{kind}' box needs "
                             f"{offset + size} bytes, the file has {file_size}", _FIX_COPY)
        if kind == "moov":
            file.seek(offset + header_size)
            return file.read(size - header_size)
        offset += size
    raise InputError(path, "the file has no MP4 index ('moov' box)", _FIX_COPY)


def _boxes(buf: bytes, start: int = 0, end: int | None = None) -> Iterator[tuple[str, int, int]]:
    """(type, body start, box end) of the boxes directly inside buf[start:end]."""
    end = len(buf) if end is None else end
    while start + 8 <= end:
        size, kind = struct.unpack_from(">I4s", buf, start)
        header = 8
        if size == 1:
            size, header = struct.unpack_from(">Q", buf, start + 8)[0], 16
        if size < header or start + size > end:
            raise ValueError(f"box '{kind.decode('latin-1')}' overruns its parent")
        yield kind.decode("latin-1"), start + header, start + size
        start += size


def _child(buf: bytes, start: int, end: int, *path: str) -> tuple[int, int]:
    """Body span of the box at ``path`` below buf[start:end]; ValueError where absent."""
    for name in path:
        found = next(((s, e) for kind, s, e in _boxes(buf, start, end) if kind == name), None)
        if found is None:
            raise ValueError(f"no '{name}' box")
        start, end = found
    return start, end


def _parse_moov(path: str, moov: bytes) -> _Movie:
    tracks, udta, created = [], {}, None
    for kind, start, end in _boxes(moov):
        if kind == "mvhd":
            created = _mvhd_time(moov, start)
        elif kind == "trak":
            tracks.append(_parse_track(moov, start, end))
        elif kind == "udta":
            udta = {k: moov[s:e] for k, s, e in _boxes(moov, start, end)}
    return _Movie(path, tracks, created, udta)


def _mvhd_time(buf: bytes, start: int) -> datetime.datetime | None:
    """Creation time (seconds since 1904 UTC); 0 means the writer did not know it."""
    version = buf[start]
    seconds = struct.unpack_from(">Q" if version == 1 else ">I", buf, start + 4)[0]
    return _MP4_EPOCH + datetime.timedelta(seconds=seconds) if seconds else None


def _parse_track(buf: bytes, start: int, end: int) -> _Track:
    mdia = _child(buf, start, end, "mdia")
    hdlr = _child(buf, *mdia, "hdlr")
    mdhd = _child(buf, *mdia, "mdhd")
    stbl = _child(buf, *mdia, "minf", "stbl")
    version = buf[mdhd[0]]
    timescale = struct.unpack_from(">I", buf, mdhd[0] + (20 if version == 1 else 12))[0]
    table = {kind: (s, e) for kind, s, e in _boxes(buf, *stbl)}
    entry_start = table["stsd"][0] + 8  # skip version/flags and the entry count
    entry_size, entry_format = struct.unpack_from(">I4s", buf, entry_start)
    sizes = _stsz(buf, table["stsz"][0])
    chunks = (_table(buf, table["stco"][0], ">u4", 1) if "stco" in table
              else _table(buf, table["co64"][0], ">u8", 1))
    return _Track(
        handler=buf[hdlr[0] + 8:hdlr[0] + 12].decode("latin-1"),
        format=entry_format.decode("latin-1"),
        entry=buf[entry_start + 8:entry_start + entry_size],
        timescale=timescale,
        durations=_stts(buf, table["stts"][0]),
        sizes=sizes,
        offsets=_sample_offsets(chunks.ravel(), _table(buf, table["stsc"][0], ">u4", 3), sizes),
    )


def _table(buf: bytes, start: int, dtype: str, columns: int) -> np.ndarray:
    """A full box's counted table: version/flags, entry count, then the entries."""
    count = struct.unpack_from(">I", buf, start + 4)[0]
    return np.frombuffer(buf, dtype=dtype, count=count * columns,
                         offset=start + 8).reshape(count, columns).astype(np.int64)


def _stts(buf: bytes, start: int) -> np.ndarray:
    runs = _table(buf, start, ">u4", 2)
    return np.repeat(runs[:, 1], runs[:, 0])


def _stsz(buf: bytes, start: int) -> np.ndarray:
    uniform, count = struct.unpack_from(">II", buf, start + 4)
    if uniform:
        return np.full(count, uniform, dtype=np.int64)
    return np.frombuffer(buf, dtype=">u4", count=count, offset=start + 12).astype(np.int64)


def _sample_offsets(chunk_offsets: np.ndarray, stsc: np.ndarray, sizes: np.ndarray) -> np.ndarray:
    """File offset of every sample: samples sit back to back inside their chunk."""
    if sizes.size == 0:
        return sizes
    runs = np.diff(np.append(stsc[:, 0] - 1, chunk_offsets.size))
    per_chunk = np.repeat(stsc[:, 1], runs)
    chunk = np.repeat(np.arange(chunk_offsets.size), per_chunk)[:sizes.size]
    first_sample = np.cumsum(per_chunk) - per_chunk
    before = np.cumsum(sizes) - sizes
    return chunk_offsets[chunk] + before - before[first_sample[chunk]]


def _fps(video: _Track) -> Fraction:
    """Exact rate (30000/1001 for 29.97) from the sample table: frames per track duration."""
    return Fraction(int(video.sizes.size) * video.timescale, int(video.durations.sum()))


def _read_samples(movie: _Movie, track: _Track) -> Iterator[bytes]:
    with open(movie.path, "rb") as file:
        for offset, size in zip(track.offsets.tolist(), track.sizes.tolist(), strict=True):
            file.seek(offset)
            yield file.read(size)


# --- clocks and telemetry ----------------------------------------------------------------


def _timecode(movie: _Movie) -> tuple[str, float] | None:
    """The first frame's timecode label and time of day from the tmcd track.

    The sample is a frame counter since midnight. The label counts whole frames per second,
    30 for 29.97 fps (the entry's own frames-per-second byte says 29 on GoPros, rounded down,
    which would mislabel), so a non-drop-frame label runs 0.1 % behind the clock; the seconds
    use the real rate.
    """
    track = movie.track("tmcd", "tmcd")
    if track is None or track.sizes.size == 0:
        return None
    flags, timescale, frame_duration = struct.unpack_from(">III", track.entry, 12)
    counter = struct.unpack(">I", next(_read_samples(movie, track))[:4])[0]
    base = round(timescale / frame_duration)
    drop = bool(flags & 1)
    frames = _drop_frame_label(counter, base) if drop else counter
    ff = frames % base
    seconds = frames // base
    label = f"{seconds // 3600 % 24:02d}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"
    return f"{label}{';' if drop else ':'}{ff:02d}", counter * frame_duration / timescale


def _drop_frame_label(counter: int, base: int) -> int:
    """Frame number as drop-frame labels count it: labels 0 and 1 (per 30) are skipped each
    minute except every tenth, which keeps the label on the clock at 29.97 and 59.94 fps."""
    dropped = 2 * base // 30
    per_ten_minutes = 600 * base - 9 * dropped
    tens, rest = divmod(counter, per_ten_minutes)
    extra = 0 if rest < dropped else dropped * ((rest - dropped) // (60 * base - dropped))
    return counter + 9 * dropped * tens + extra


def _gpmf_chunks(movie: _Movie) -> list[list[gpmf.StreamChunk]]:
    """The streams of every GPMF payload, in time order; [] for a file without GPMF."""
    track = movie.track("meta", "gpmd")
    if track is None:
        return []
    try:
        return [gpmf.stream_chunks(sample) for sample in _read_samples(movie, track)]
    except gpmf.GpmfError as exc:
        raise InputError(movie.path, f"the GoPro telemetry is damaged ({exc})", _FIX_COPY) from exc


def _payload_spans(movie: _Movie, duration: float) -> tuple[np.ndarray, np.ndarray]:
    """Start and end seconds of each GPMF payload, ends clipped to the video's end.

    The camera writes a full interval (1.001 s) for the last payload even when the recording
    stopped inside it; its samples stop with the video, so its span must stop there too.
    """
    track = movie.track("meta", "gpmd")
    if track is None:
        return np.zeros(0), np.zeros(0)
    ends = np.cumsum(track.durations) / track.timescale
    starts = ends - track.durations / track.timescale
    return starts, np.maximum(np.minimum(ends, duration), starts)


def _settings(movie: _Movie) -> dict[str, str | np.ndarray]:
    """Stabilisation settings, wherever the camera wrote them: moov/udta GPMF or payload 1."""
    sources = [movie.udta.get("GPMF", b"")]
    track = movie.track("meta", "gpmd")
    if track is not None and track.sizes.size:
        sources.append(next(_read_samples(movie, track)))
    settings: dict[str, str | np.ndarray] = {}
    for source in sources:
        try:
            found = gpmf.find_values(source, ("EISE", "EISA"))
        except gpmf.GpmfError as exc:
            raise InputError(movie.path, f"the GoPro settings are damaged ({exc})",
                             _FIX_COPY) from exc
        settings = {**found, **settings}
    return settings


def _telemetry_summary(chunks: list[list[gpmf.StreamChunk]],
                       spans: tuple[np.ndarray, np.ndarray]) -> dict[str, dict[str, float]]:
    """{stream: samples, rate} with the rate over the span the payloads cover."""
    if not chunks:
        return {}
    covered = float(spans[1][-1] - spans[0][0])
    counts: dict[str, int] = {}
    for payload in chunks:
        for chunk in payload:
            counts[chunk.stream] = counts.get(chunk.stream, 0) + chunk.samples
    return {name: {"samples": n, "rate_hz": round(n / covered, 3) if covered > 0 else 0.0}
            for name, n in counts.items()}


def _assemble(path: str, name: str, parts: list[tuple[int, gpmf.StreamChunk]],
              starts: np.ndarray, ends: np.ndarray, default_orin: str | None) -> TelemetryStream:
    """One stream from its per-payload chunks: values joined, times spread, axes mapped."""
    payloads = np.array([payload for payload, _ in parts])
    counts = np.array([chunk.samples for _, chunk in parts])
    stamps = [chunk.stmp_us() for _, chunk in parts]
    first = parts[0][1]
    orin = first.prop_text("ORIN") or (default_orin if name in gpmf.IMU_KEYS else None)
    try:
        raw = np.vstack([chunk.values() for _, chunk in parts])
        values, frame = gpmf.physical_values(name, raw, orin)
    except (gpmf.GpmfError, ValueError) as exc:
        raise InputError(path, f"telemetry stream {name} is malformed ({exc})", _FIX_COPY) from exc
    times = gpmf.sample_times(counts, starts[payloads], ends[payloads],
                              None if None in stamps else np.array(stamps))
    return TelemetryStream(name=name, time_s=times, values=values,
                           units=first.prop_text("SIUN") or first.prop_text("UNIT"),
                           label=first.prop_text("STNM"), axes_order=orin, frame=frame)


# --- frames ------------------------------------------------------------------------------


def _capture(path: str) -> cv2.VideoCapture:
    capture = cv2.VideoCapture(path)
    if not capture.isOpened():
        raise InputError(path, "OpenCV cannot decode this video's codec",
                         "Convert the video to H.264 MP4")
    return capture


def _seek_before(capture: cv2.VideoCapture, index: int, fps: Fraction) -> int:
    """Move near ``index`` and return the index of the next frame that ``read`` will give.

    OpenCV's frame seek can land one frame late (it does on the GoPro fixture past frame 23),
    but the time it reports for the frame it then decodes is right; so seek a few frames
    early, read one frame, and name it by its time. Early frames are reached by decoding.
    """
    if index < 2 * _SEEK_MARGIN:
        return 0
    capture.set(cv2.CAP_PROP_POS_FRAMES, index - _SEEK_MARGIN)
    ok = capture.grab()
    landed = round(Fraction(capture.get(cv2.CAP_PROP_POS_MSEC)) * fps / 1000)
    if ok and 0 < landed <= index:
        return landed + 1
    capture.set(cv2.CAP_PROP_POS_FRAMES, 0)  # an unexpected landing: decode from the start
    return 0


def _resized(image: np.ndarray, size: tuple[int, int] | None) -> np.ndarray:
    if size is None or (image.shape[1], image.shape[0]) == tuple(size):
        return image
    return cv2.resize(image, tuple(size), interpolation=cv2.INTER_AREA)
