"""What F_est reads: the head's pose and both wrists' rotation and acceleration, per frame.

Two sources give the same arrays: a take's calibration stage (``calibrated.npz``) and a
motion capture clip, whose ideal sensors are derived here exactly as the training data's
(forward kinematics; supplement equation 3 with n = 4 and the window-7 average).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..motion import Motion
from ..skeleton import SMPL_JOINTS
from .dataset import WRISTS, wrist_acceleration

HEAD = SMPL_JOINTS.index("head")
CALIBRATED_KEYS = ("time_s", "wrist_rot", "wrist_acc", "head_rot", "head_pos", "performance_start")


@dataclass(frozen=True)
class SensorInputs:
    fps: float
    head_pos: np.ndarray  # (T, 3) head joint, world, metres
    head_rot: np.ndarray  # (T, 3, 3) head joint rotation, world
    wrist_rot: np.ndarray  # (T, 2, 3, 3) wrist joint rotations [left, right], world
    wrist_acc: np.ndarray  # (T, 2, 3) wrist accelerations, world, m/s^2, as equation 3 and the window-7 average derive them
    #: (T, 2) bool: frames whose acceleration a watch measured (calibration's ``wrist_acc_measured``;
    #: None: all of them, as a clip's ideal sensors and calibrations from before it).
    wrist_acc_measured: np.ndarray | None = None

    @property
    def num_frames(self) -> int:
        return len(self.head_pos)

    def slice(self, start: int, stop: int | None = None) -> SensorInputs:
        measured = None if self.wrist_acc_measured is None else self.wrist_acc_measured[start:stop]
        return SensorInputs(self.fps, self.head_pos[start:stop], self.head_rot[start:stop],
                            self.wrist_rot[start:stop], self.wrist_acc[start:stop], measured)


def from_motion(motion: Motion) -> SensorInputs:
    """The ideal sensors of a motion: its head joint and its wrists, as training saw them."""
    pos, rot = motion.global_transforms()
    return SensorInputs(motion.fps, pos[:, HEAD], rot[:, HEAD], rot[:, list(WRISTS)], wrist_acceleration(pos, motion.fps))


def read_calibrated(path: str | os.PathLike) -> tuple[SensorInputs, np.ndarray, int]:
    """Inputs, frame times and the performance's first frame from a take's ``calibrated.npz``."""
    path = Path(path)
    if not path.exists():
        raise InputError(path, "not found: motion estimation reads the calibrated sensors",
                         "Run the calibration stage first: python -m mee_addon run TAKE --stage calibrate")
    with np.load(path) as data:
        missing = [k for k in CALIBRATED_KEYS if k not in data]
        if missing:
            raise InputError(path, f"lacks {missing} (head poses come from the camera alignment)",
                             "Run the SLAM stage, then calibrate again: python -m mee_addon run TAKE --stage slam calibrate")
        arrays = {k: np.asarray(data[k], dtype=np.float64) for k in CALIBRATED_KEYS}
        measured = np.asarray(data["wrist_acc_measured"], dtype=bool) if "wrist_acc_measured" in data else None
    times = arrays["time_s"]
    if len(times) < 2:
        raise InputError(path, "holds fewer than two frames", "Re-run the calibration stage on a longer video")
    if measured is not None and measured.shape != (len(times), 2):
        raise InputError(path, f"holds wrist_acc_measured of shape {measured.shape}, not one mark per frame and watch "
                               f"({len(times)}, 2)", "Run the calibration stage again: python -m mee_addon run TAKE --stage calibrate")
    fps = float(1.0 / np.median(np.diff(times)))
    inputs = SensorInputs(fps, arrays["head_pos"], arrays["head_rot"], arrays["wrist_rot"], arrays["wrist_acc"], measured)
    return inputs, times, int(arrays["performance_start"])
