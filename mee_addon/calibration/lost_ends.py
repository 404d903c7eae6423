"""The head through the frames lost at the end of the camera track, carried by the gyro.

Where tracking gives up before the video ends (a run towards a blank sky, the performer
turning to a plain wall as they finish), the head used to hold its last pose, so the body
stopped dead while the performer ran on: a run's last 0.8 s scored 97 cm off. For a short
while the camera's own sensors and the walk's momentum say more than that: the gyro, its
bias measured against the track beside the loss, turns the camera on; a head that was
walking (at least MIN_WALK_MS across the floor over its last second) goes on across the
floor at the velocity of its last step, at its last height. Beyond MAX_CARRY_S the last
carried pose is held, as both drift. A head that was not walking only turns: carrying a
bow's dip on at its speed sent the head through the floor (that take's MPJPE 14 -> 30 cm).
"""

from __future__ import annotations

import numpy as np

from ..camera_gyro import gyro_bias, gyro_covers, gyro_rotation
from ..capture.video import TelemetryStream
from .camera_alignment import CameraTrack
from .model_bridge import SPEED_WINDOW_S, mean_velocity

#: The longest stretch of lost frames at an end that is carried (seconds).
MAX_CARRY_S = 1.5
#: A head crossing the floor at least this fast over WALK_WINDOW_S is walking (m/s).
MIN_WALK_MS = 0.5
WALK_WINDOW_S = 1.0


def carry_lost_end(track: CameraTrack, times: np.ndarray, R_wc: np.ndarray, p_wc: np.ndarray,
                   gyro: TelemetryStream | None, up: np.ndarray, metres_per_unit: float,
                   ) -> tuple[np.ndarray, np.ndarray, dict | None]:
    """``R_wc``/``p_wc`` at ``times`` (what ``camera_alignment.track_at`` gives, ends held)
    with the frames after the last tracked one carried, and which ({"from_s", "to_s",
    "walking"}), or None where nothing was lost at the end or the gyro cannot carry it.
    ``up`` is the world's up in the track's coordinates, ``metres_per_unit`` their scale.
    Only the end: the video's start is the protocol's, long before the performance."""
    tracked = np.flatnonzero(track.tracked)
    if gyro is None or len(tracked) < 2:
        return R_wc, p_wc, None
    anchor = tracked[-1]
    t0 = track.time_s[anchor]
    lost = (times > t0) & (times <= t0 + MAX_CARRY_S)
    if not lost.any() or not gyro_covers(gyro, t0 - SPEED_WINDOW_S, times[lost][-1]):
        return R_wc, p_wc, None
    up = np.asarray(up, dtype=np.float64) / np.linalg.norm(up)
    velocity = mean_velocity(track.time_s[tracked], track.p_wc[tracked], t0 - SPEED_WINDOW_S, t0)
    gait = mean_velocity(track.time_s[tracked], track.p_wc[tracked], t0 - WALK_WINDOW_S, t0)
    if velocity is None or gait is None:
        return R_wc, p_wc, None
    across = lambda v: v - (v @ up) * up  # noqa: E731 - the floor's plane
    walking = bool(np.linalg.norm(across(gait)) * metres_per_unit >= MIN_WALK_MS)
    velocity = across(velocity) if walking else np.zeros(3)
    bias = gyro_bias(gyro, track.time_s[tracked], track.R_wc[tracked], t0)
    R_wc, p_wc = R_wc.copy(), p_wc.copy()
    R, previous_s = track.R_wc[anchor], t0
    for n in np.flatnonzero(lost):  # frame to frame: each stretch of the gyro is integrated once
        R, previous_s = R @ gyro_rotation(gyro, previous_s, times[n], bias), times[n]
        R_wc[n], p_wc[n] = R, track.p_wc[anchor] + velocity * (times[n] - t0)
    last = np.flatnonzero(lost)[-1]
    R_wc[last + 1:], p_wc[last + 1:] = R_wc[last], p_wc[last]
    return R_wc, p_wc, {"from_s": round(float(times[lost][0]), 3), "to_s": round(float(times[lost][-1]), 3), "walking": walking}
