"""Third-person cues (φ_T): 3D joints from a pose estimator watching the performer from another
camera, on that camera's own clock.

``third_person.npz`` in the take (schema in ``docs/third-person-cues.md``):

- ``joint_names`` (J,): SMPL-like joint names (``skeleton.SMPL_JOINTS``), any subset;
- ``positions`` (M, J, 3): metres, in that camera's own axes, any origin;
- ``time_s`` (M,): seconds on that camera's clock;
- ``offset_s`` (): that clock minus the head video's (a cue at ``time_s`` belongs to video time
  ``time_s - offset_s``);
- ``confidence`` (M, J), optional: 0 to 1 (default 1).

Pose estimators place a body badly in depth but shape it well, so only each joint's position
relative to the pelvis is used, and the other camera need not be calibrated: its rotation into
the world is the one that best maps the cues onto the estimate over the whole take (a camera
on a tripod; Kabsch, weighted). Cues land on the video frame nearest their time, when within
half a frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..rotations import kabsch
from ..skeleton import SMPL_JOINTS

BODY = 22
PELVIS = 0


@dataclass(frozen=True)
class ThirdPersonCues:
    """Per video frame and body joint: the pelvis-relative position in world axes, and its weight."""

    relative: np.ndarray  # (N, 22, 3)
    weight: np.ndarray  # (N, 22)
    camera_R: np.ndarray  # (3, 3) the other camera's axes to the world's, as fitted

    @property
    def frames_with_cue(self) -> np.ndarray:
        return (self.weight > 0).any(axis=1)


def read_third_person(path: Path, frames: int, fps: float, estimate_positions: np.ndarray) -> ThirdPersonCues:
    """The cues of ``path`` on ``frames`` video frames at ``fps``, turned into the world's axes by
    the fit against ``estimate_positions`` (N, >=22, 3)."""
    try:
        with np.load(path, allow_pickle=False) as data:
            names = [str(n) for n in data["joint_names"]]
            positions = np.asarray(data["positions"], dtype=float)
            times = np.asarray(data["time_s"], dtype=float)
            offset = float(data["offset_s"])
            confidence = np.asarray(data["confidence"], dtype=float) if "confidence" in data else np.ones(positions.shape[:2])
    except (OSError, KeyError, ValueError, TypeError) as exc:
        raise InputError(path, f"is not a third-person cue file ({exc})", "See docs/third-person-cues.md for its arrays") from exc
    unknown = [n for n in names if n not in SMPL_JOINTS[:BODY]]
    if unknown or "pelvis" not in names:
        raise InputError(path, f"joint_names must be SMPL-like body joints and include the pelvis (unknown: {unknown})",
                         "Name the joints as mee_addon.skeleton.SMPL_JOINTS does")
    if positions.shape != (len(times), len(names), 3) or confidence.shape != positions.shape[:2] or not np.isfinite(positions).all():
        raise InputError(path, f"positions must be ({len(times)}, {len(names)}, 3) finite metres with a confidence per joint",
                         "One row of joints per entry of time_s")
    columns = [SMPL_JOINTS.index(n) for n in names]
    relative = np.zeros((frames, BODY, 3))
    weight = np.zeros((frames, BODY))
    frame = np.round((times - offset) * fps).astype(int)
    near = (np.abs((times - offset) * fps - frame) <= 0.5) & (frame >= 0) & (frame < frames)
    cue = positions - positions[:, [names.index("pelvis")]]
    relative[frame[near][:, None], columns] = cue[near]
    weight[frame[near][:, None], columns] = np.clip(confidence[near], 0.0, 1.0)
    estimate = np.asarray(estimate_positions)[:frames, :BODY] - np.asarray(estimate_positions)[:frames, [PELVIS]]
    used = weight > 0
    if used.sum() < 3:
        raise InputError(path, f"has no cue within the video's {frames} frames (offset_s {offset:+.3f} s)",
                         "Check offset_s: the other camera's clock minus the head video's")
    R = kabsch(relative[used], estimate[used], weights=weight[used])
    return ThirdPersonCues(relative @ R.T, weight, R)
