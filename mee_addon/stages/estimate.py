"""``estimate``: F_est on a take's calibrated sensors, with the floor level update.

Reads ``calibrated.npz`` (the calibration stage: wrist rotations and accelerations, head
poses, on the video's frames) and, when camera tracking has run, ``points.ply`` with the
SLAM-to-world transform in ``calibration.json``. F_est runs once on a flat floor; the floor
update (supplement 4.2) then follows the feet it found, and if the floor moved anywhere F_est
runs again with heights measured from that floor. F_est works on a 30 fps clock; a take filmed
at another rate is read on it and the result put back on the video's frames. Writes
``motion_est.npz`` (the motion on the body F_est learned, scaled to the performer's standing
head height) and ``contacts_est.npz`` (foot contact probabilities and the floor height per frame).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..artefacts import CalibrationSummary, read_calibration
from ..estimation.floor import update_floor
from ..estimation.frame_rate import to_model_clock, to_video_frames
from ..estimation.inputs import read_calibrated
from ..motion_io import save_motion
from ..skeleton import SMPL_JOINTS
from ..tracking.ply import read_ply
from .stage import StageRun

TOES = [SMPL_JOINTS.index("left_foot"), SMPL_JOINTS.index("right_foot")]
#: The protocol's segments in which the performer stands with the camera on the head, the
#: first found used: the stillness (10 s, after the camera is back on the head), else the
#: T-pose (3.5 s, at the very start, where SLAM is likeliest to have lost the head). In the
#: rest of the protocol the camera lies on the board, a table's height below, or is carried there.
STANDING_SEGMENTS = ("still", "tpose")


def standing_frames(calibration: CalibrationSummary | None, times: np.ndarray, performance_start: int) -> np.ndarray:
    """The frames whose head heights give the performer's stature: those of the first standing
    segment calibration found, else every frame before the performance.

    The median of every frame before the performance counted the board placements too; on a
    street take whose first 9 seconds SLAM had lost, more than half of those frames held the
    head at the board's height, and the performer came out 0.75 m tall."""
    standing = np.zeros(len(times), dtype=bool)
    segments = calibration.segments if calibration is not None else {}
    found = next((segments[name] for name in STANDING_SEGMENTS if name in segments), None)
    if found is not None:
        standing = (times >= found.start_s) & (times <= found.end_s)
    standing[performance_start:] = False
    return np.flatnonzero(standing) if standing.any() else np.arange(max(performance_start, 1))


def world_points(folder: Path) -> np.ndarray | None:
    """The SLAM point cloud in the world frame, when tracking and camera alignment both ran.

    Points come in the coordinates of the SLAM model that mapped them. Those of the model the
    camera alignment fitted are kept, and those of models calibration joined to it, moved into
    its coordinates first; any other model's would land anywhere. A calibration from before
    it named its model keeps the largest model's, the one it most likely fitted.
    """
    calibration = read_calibration(folder)
    ply = folder / "points.ply"
    if calibration is None or calibration.world_from_slam is None or not ply.exists():
        return None
    vertices = read_ply(ply)
    if not len(vertices):
        return None
    xyz = np.stack([vertices["x"], vertices["y"], vertices["z"]], axis=-1).astype(np.float64)
    parts = calibration.aligned_models(vertices["segment"], np.ones(len(xyz), dtype=bool))
    points = np.concatenate([into_model.points(xyz[mask]) for mask, into_model in parts])
    return calibration.world_from_slam.points(points) if len(points) else None


def run(run: StageRun) -> dict:
    run.report(0.0, "reading the calibrated sensors")
    video_inputs, times, video_performance_start = read_calibrated(run.take.path("calibrated.npz"))
    from ..estimation.infer import Estimator  # torch: imported only when the stage runs

    inputs, model_times = to_model_clock(video_inputs, times)
    performance_start = int(np.searchsorted(model_times, times[video_performance_start] - 1e-9))
    estimator = Estimator()
    standing = standing_frames(read_calibration(run.folder), model_times, performance_start)
    skeleton = estimator.performer(inputs.head_pos[standing, 2])
    toes_m = estimator.standing_toes_m(skeleton)
    run.report(0.2, "estimating the motion")
    estimate = estimator.estimate(inputs)
    points = world_points(run.folder)
    # The feet's heights as F_est put them, before they are held and put down on this floor.
    sole = estimate.motion(skeleton, inputs.fps, feet_locked=False).joint_positions()[:, TOES] - [0.0, 0.0, toes_m]
    # The floor follows the feet during the performance; the protocol happens at the board, on the floor.
    floor = np.zeros(inputs.num_frames)
    floor[performance_start:] = update_floor(sole[performance_start:], estimate.contact_prob[performance_start:], points)
    if np.any(floor != 0.0):
        run.report(0.6, "estimating again on the updated floor")
        estimate = estimator.estimate(inputs, floor)
    floor_updates = int(np.count_nonzero(np.diff(floor)))  # on F_est's clock, where each is one step
    estimate, floor = to_video_frames(estimate, floor, model_times, times, video_inputs)
    hold_feet = run.take.spec.hold_planted_feet
    motion = estimate.motion(skeleton, video_inputs.fps, feet_locked=hold_feet, toes_z=floor + toes_m)
    save_motion(run.output("motion_est.npz"), motion)
    run.write_npz("contacts_est.npz", time_s=times, contact_prob=estimate.contact_prob, floor_m=floor)
    return {"frames": motion.num_frames, "performer_height_m": round(skeleton.stature(), 3),
            "floor_updates": floor_updates, "point_cloud": points is not None, "weights": Path(estimator.path).name,
            "planted_feet_held": hold_feet,
            "estimated_at_fps": inputs.fps}
