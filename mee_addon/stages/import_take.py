"""``import``: read a take's watch CSVs and video once, into arrays later stages load fast.

Also works out what the files' own clocks say: each watch's offset from the camera by wall
clock (the coarse sync that the calibration stage refines), rates, durations, and every
warning the readers raised, for the panel to show.
"""

from __future__ import annotations

import time
from datetime import datetime
from pathlib import Path

from .. import atomic
from ..capture.imu_stream import save_imu_npz
from ..capture.stabilisation import stabilisation_warning
from ..capture.video import probe_video
from ..capture.watch_csv import read_watch_csv
from ..errors import InputError
from ..estimation.frame_rate import check_frame_rate
from ..progress import Report
from ..take import read_take
from .record import record_stage

#: The calibration protocol needs about 40 s of watch data before the performance.
MIN_WATCH_S = 25.0
SIDES = ("left", "right")


def _camera_start(take: dict, video_creation: datetime | None, folder: Path) -> datetime:
    """The camera's start on the wall clock: the shutter time the take recorded, else the file's."""
    if take.get("camera_start_wall_time"):
        return datetime.fromisoformat(take["camera_start_wall_time"])
    if video_creation is not None:
        return video_creation
    raise InputError(folder / "take.json", "gives no camera start time and the video has none", "Add camera_start_wall_time (ISO 8601) to take.json")


def run(folder: Path, report: Report) -> dict:
    start = time.perf_counter()
    take = read_take(folder)
    report(0.0, "reading watches")
    streams = {side: read_watch_csv(folder / take[f"watch_{side}"], min_duration_s=MIN_WATCH_S) for side in SIDES}
    report(0.6, "reading video")
    video = probe_video(folder / take["video"])
    check_frame_rate(video.fps, folder / take["video"])
    camera_start = _camera_start(take, video.creation_time, folder)
    warning = stabilisation_warning(video.stabilised, video.telemetry)
    summary = {
        "video": {"file": take["video"], "frames": video.frames, "fps": video.fps, "duration_s": video.duration_s,
                  "width": video.width, "height": video.height, "stabilised": video.stabilised,
                  "telemetry": video.telemetry, "camera_start_wall_time": camera_start.isoformat(),
                  "warnings": [warning] if warning else []},
        "watches": {},
    }
    for side, stream in streams.items():
        # Wall clock of the watch's first sample minus the camera's: where the watch's
        # timeline starts on the video's, before the swing refines it.
        start_on_video = (stream.start_wall_time - camera_start).total_seconds()
        summary["watches"][side] = {
            "file": take[f"watch_{side}"], "samples": len(stream.time_s), "rate_hz": stream.rate_hz,
            "duration_s": stream.duration_s, "first_sample_on_video_s": start_on_video,
            "coarse_clock_offset_s": float(stream.time_s[0] - start_on_video), "warnings": stream.warnings,
        }
        save_imu_npz(folder / f"imu_{side}.npz", stream)
    atomic.write_json(folder / "import.json", summary)
    record_stage(
        folder, "import", inputs=[take["watch_left"], take["watch_right"], take["video"], "take.json"],
        outputs=["imu_left.npz", "imu_right.npz", "import.json"], seconds=time.perf_counter() - start,
    )
    report(1.0, "imported")
    return summary
