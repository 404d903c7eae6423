"""``keypoints``: each hand's wrist in every frame of the head camera's video, for F_opt.

Reads the video, ``camera.npz`` with ``calibration.json`` (where the picture was taken from)
and ``motion_est.npz`` (where F_est put the wrists, which tells the two hands apart). The
detector follows take.json's ``hand_detector``: MediaPipe Hands on real footage; on a synthetic
take (``skin_colour``, the renderer's hands) the simulated detector of
``keypoints.simulated``, which spoils the true wrists at stated rates. Writes
``keypoints.json`` (``keypoints.schema``). Running it again replaces keypoints the animator
corrected; Blender keeps those in the Movie Clip's tracks and writes them back before F_opt.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..keypoints.head_view import read_head_view
from ..keypoints.schema import SIDES, Keypoints
from ..keypoints.track import track_hands
from ..motion_io import load_motion
from ..skeleton import WRISTS
from ..take import TAKE_FILE
from .stage import StageRun


def _detector(run: StageRun, frames: int):
    """``detect(frame, bgr)`` for the take's detector, and its name."""
    take = run.take
    if take.spec.hand_detector == "skin_colour":
        from ..keypoints.simulated import simulated_detections

        gt = take.path("gt.npz")
        if not gt.exists():
            raise InputError(take.path(TAKE_FILE), "asks for the synthetic renderer's hands (hand_detector skin_colour) "
                             "but the take has no gt.npz to simulate keypoints from",
                             "Set \"hand_detector\": \"mediapipe\" for real footage")
        seed = take.spec.extra.get("seed", 0)  # synth writes the take's seed; a hand-made take may not
        seed = seed if isinstance(seed, int) else 0
        found, simulation = simulated_detections(run.use(gt), seed)
        if len(found) < frames:
            raise InputError(gt, f"covers {len(found)} frames, the video {frames}", "Make the take again with synth")
        return (lambda index, _bgr: found[index]), "simulated (ground truth spoiled at stated rates)", simulation
    from ..calibration.mediapipe_detector import MediaPipeHandDetector

    detector = MediaPipeHandDetector(str(take.path(TAKE_FILE)))
    return (lambda _index, bgr: detector.keypoints(bgr)), detector.name, None


def run(run: StageRun) -> dict:
    run.report(0.0, "reading the camera and the estimate")
    view = read_head_view(run.folder)
    motion = load_motion(run.take.path("motion_est.npz"))
    frames = min(len(view.seen), motion.num_frames)
    joints = motion.joint_positions()[:frames]
    predicted = {}
    for side, j in zip(SIDES, WRISTS, strict=True):
        uv = view.project(joints[:, j][:, None])[:frames, 0]  # NaN where no camera was solved
        uv[view.seen[:frames] & ~np.isfinite(uv).all(axis=1)] = np.inf  # solved, but behind the camera
        predicted[side] = uv
    detect, name, simulation = _detector(run, frames)
    size = (view.lens.width, view.lens.height)
    hands, summary = track_hands(run.use(run.take.video_path), frames, size, detect, predicted, run.report)
    if simulation is not None:
        summary["simulation"] = simulation
    keypoints = Keypoints(frames, motion.fps, size, name, hands, summary)
    keypoints.write(run.output("keypoints.json"))
    seen = {side: round(float(hands[side].present.mean()), 3) for side in hands}
    for side, share in seen.items():
        if share == 0.0:
            run.warn(f"no {side} hand was found in any frame: F_opt leaves that arm as estimated")
    return {"frames": frames, "detector": name, "share_with_keypoint": seen, **summary}
