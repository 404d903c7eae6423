"""One wrist's IMU recording as arrays, independent of the file it came from.

Every later stage (calibration, time sync, F_est) reads this one data model, so the frame and
sign conventions are fixed here once:

- ``quat_xyzw`` is ``R_ref_device``: it rotates vectors in the watch's device frame into its
  reference frame (CoreMotion's ``XArbitraryZVertical``: z up, yaw arbitrary per watch).
- ``accel_ms2`` is the physical acceleration of the watch (d²p/dt², gravity removed) in m/s²,
  expressed in the reference frame; a watch at rest reads zero, a watch lifted reads +z.
- ``gravity`` is the direction of gravity in the reference frame in g, (0, 0, -1) up to the
  attitude filter's error; its device-frame form is what CoreMotion reports.
- ``gyro_rads`` is the angular velocity in the device frame, rad/s.
- ``time_s`` is seconds on the watch's motion clock (since reboot), strictly increasing.
"""

from __future__ import annotations

import dataclasses
import os
from datetime import datetime, timedelta

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from ..atomic import write_npz
from ..errors import InputError

LONG_GAP_S = 0.5
_ARRAYS = ("time_s", "quat_xyzw", "accel_ms2", "gravity", "gyro_rads", "gaps")


@dataclasses.dataclass(frozen=True, eq=False)
class ImuStream:
    """Arrays of one watch on one clock; stages derive new streams instead of editing one."""

    time_s: np.ndarray
    start_wall_time: datetime
    quat_xyzw: np.ndarray
    accel_ms2: np.ndarray
    gravity: np.ndarray
    gyro_rads: np.ndarray
    source: str = ""
    warnings: list[str] = dataclasses.field(default_factory=list)
    gaps: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 2)))

    def __post_init__(self) -> None:
        for name in _ARRAYS:
            object.__setattr__(self, name, np.asarray(getattr(self, name), dtype=np.float64))
        object.__setattr__(self, "gaps", self.gaps.reshape(-1, 2))

    @property
    def rotation(self) -> Rotation:
        return Rotation.from_quat(self.quat_xyzw)

    @property
    def accel_device_ms2(self) -> np.ndarray:
        """Physical acceleration in the device frame, as the watch's own axes see it."""
        return self.rotation.inv().apply(self.accel_ms2)

    @property
    def gravity_device(self) -> np.ndarray:
        """Gravity in the device frame in g: CoreMotion's ``motionGravity`` columns."""
        return self.rotation.inv().apply(self.gravity)

    @property
    def duration_s(self) -> float:
        return float(self.time_s[-1] - self.time_s[0]) if len(self.time_s) else 0.0

    @property
    def rate_hz(self) -> float:
        """Median rate, which jitter and the odd gap do not move."""
        steps = np.diff(self.time_s)
        return float(1.0 / np.median(steps)) if len(steps) else 0.0


def resample(stream: ImuStream, times_s: np.ndarray) -> ImuStream:
    """The stream at other clock times (a video's frames): slerp for attitude, linear otherwise.

    Times up to half a sample beyond the ends are held at the end values, because a video
    frame that starts a moment before the first IMU sample is normal; anything further
    would be invented data and is refused.
    """
    times = np.asarray(times_s, dtype=np.float64).reshape(-1)
    first, last = stream.time_s[0], stream.time_s[-1]
    margin = 0.5 / stream.rate_hz
    if times.min() < first - margin or times.max() > last + margin:
        raise InputError(
            stream.source,
            f"asked for times {times.min():.3f}..{times.max():.3f} s but the watch recorded only "
            f"{first:.3f}..{last:.3f} s",
            "Start the watch recording before the camera and stop it after, or trim the video segment",
        )
    clamped = np.clip(times, first, last)
    rotations = Slerp(stream.time_s, stream.rotation)(clamped)

    def linear(values: np.ndarray) -> np.ndarray:
        return np.stack([np.interp(clamped, stream.time_s, column) for column in values.T], axis=1)

    return ImuStream(
        time_s=times,
        start_wall_time=stream.start_wall_time + timedelta(seconds=float(times[0] - first)),
        quat_xyzw=rotations.as_quat(),
        accel_ms2=linear(stream.accel_ms2),
        gravity=linear(stream.gravity),
        gyro_rads=linear(stream.gyro_rads),
        source=stream.source,
        warnings=stream.warnings + _gap_warnings(times, stream.gaps),
        gaps=stream.gaps,
    )


def _gap_warnings(times: np.ndarray, gaps: np.ndarray) -> list[str]:
    """Say when resampled values bridge a long gap, since they are guesses there."""
    inside = [(start, end) for start, end in gaps if np.any((times > start) & (times < end))]
    return [f"resampled values between {start:.3f} s and {end:.3f} s bridge a recording gap" for start, end in inside]


def smooth_acceleration(accel: np.ndarray, window: int = 7) -> np.ndarray:
    """Centred moving average (the paper's filter, applied alike to real and synthetic data).

    Near the ends the window shrinks symmetrically instead of padding, so the output keeps the
    input's length, is never shifted in time, and leaves a linear ramp unchanged.
    """
    if window < 1 or window % 2 == 0:
        raise ValueError(f"window must be a positive odd number, got {window}")
    values = np.asarray(accel, dtype=np.float64)
    count = len(values)
    index = np.arange(count)
    half = np.minimum(window // 2, np.minimum(index, count - 1 - index))
    sums = np.concatenate([np.zeros((1,) + values.shape[1:]), np.cumsum(values, axis=0)])
    width = (2 * half + 1).reshape((-1,) + (1,) * (values.ndim - 1))
    return (sums[index + half + 1] - sums[index - half]) / width


def save_imu_npz(path: str | os.PathLike, stream: ImuStream) -> None:
    arrays = {name: getattr(stream, name) for name in _ARRAYS}
    write_npz(
        path,
        **arrays,
        start_wall_time=np.array(stream.start_wall_time.isoformat()),
        source=np.array(stream.source),
        warnings=np.array(stream.warnings, dtype=str),
    )


def load_imu_npz(path: str | os.PathLike) -> ImuStream:
    try:
        with np.load(path, allow_pickle=False) as data:
            fields = {name: data[name] for name in _ARRAYS}
            wall = datetime.fromisoformat(str(data["start_wall_time"]))
            source, warnings = str(data["source"]), [str(text) for text in data["warnings"]]
    except (OSError, ValueError, KeyError) as exc:
        raise InputError(path, f"not a readable IMU stream ({exc})", "Re-run the watch import stage") from exc
    return ImuStream(start_wall_time=wall, source=source, warnings=warnings, **fields)
