"""The user mistakes the protocol invites, each caught with a message that says what to redo.

Missing segments stop the stage (nothing can be calibrated without them); the rest are
findings written to calibration.json and shown in the panel, because the result may still be
usable, or one switch away from it (``--swap-watches``).
"""

from __future__ import annotations

import numpy as np

from ..artefacts import Finding
from ..capture.imu_stream import ImuStream
from ..errors import InputError
from .imu_calibration import WatchCalibration
from .segment_ranges import Segment
from .segments import BoardSearch
from .time_sync import ClockSync

#: Two still parts of the board segment whose attitudes differ this much: a watch was moved.
BOARD_MOVED_DEG = 2.0
SYNC_RESIDUAL_WARN_S = 1.0 / 30.0
#: The swing and gyro syncs of a watch that carried the camera further apart than this: one is wrong.
SYNC_METHODS_WARN_S = 0.020
#: Placements fitting this many times better in another order, and more than 2 cm off in the
#: protocol's, were put down out of order.
ORDER_MARGIN = 4.0
ORDER_MIN_ERROR_M = 0.02
#: The aligned camera's vertical further than this from its own gravity sensor (GRAV): the
#: board was not level, or a placement was off (degrees).
GRAVITY_WARN_DEG = 2.0

REDO = {
    "board": "lay both watches face up on the board, aligned with its axes, untouched for 3 s at the start",
    "tpose": "after strapping the watches on, stand in a T-pose facing along the board's -y axis for 3 s",
    "mark": "put the camera on each of the four board marks in turn (1 and 2 on the y axis, then 3 and 4 on x), 2 s each",
    "still": "put the camera back on your head and stand still for 10 s",
    "swing": "after standing still, swing both arms up towards the camera and down three times",
}


def missing_segment(where: str, name: str, searched: str) -> InputError:
    """The stage cannot go on: the segment is neither in the signals nor set by hand."""
    kind = "mark" if name.startswith("mark") else name
    return InputError(where, f"no {name} segment found ({searched})",
                      f"Record the protocol again ({REDO[kind]}), or give its time range in video "
                      f"seconds with --segment {name}=START:END")


def watches_swapped(left: WatchCalibration, right: WatchCalibration, files: tuple[str, str]) -> list[Finding]:
    """In the T-pose a watch's x axis runs along the forearm towards the hand: towards +X on
    the left arm, -X on the right. Both the wrong way round means the files are swapped."""
    left_x, right_x = left.R_wrist_device[0, 0], right.R_wrist_device[0, 0]
    if left_x < 0 < right_x:
        return [Finding("watches_swapped", "error",
                        f"{files[0]} looks like the right wrist's and {files[1]} like the left's (in the T-pose each "
                        "watch's x axis points along the other arm): run calibrate again with --swap-watches "
                        "(or set \"swap_watches\": true in take.json), or wear the watches on the wrists their files name")]
    return []


def board_moved(stream: ImuStream, clock_offset_s: float, search: BoardSearch, side: str) -> list[Finding]:
    """A nudge splits the board's stillness into parts with different attitudes; the longest
    part was used, so any other part that disagrees with it casts doubt on it."""
    video_t = stream.time_s - clock_offset_s

    def attitude(span: tuple[float, float]):
        chosen = (video_t >= span[0]) & (video_t <= span[1])
        return stream.rotation[chosen].mean() if chosen.sum() >= 3 else None

    used = search.segment
    reference = attitude((used.start, used.end))
    angles = {span: np.degrees((reference.inv() * other).magnitude()) for span in search.still_parts
              if reference is not None and (other := attitude(span)) is not None}
    if not angles or max(angles.values()) < BOARD_MOVED_DEG:
        return []
    span = max(angles, key=angles.get)
    return [Finding("board_moved", "error",
                    f"the {side} watch ({stream.source}) lay {angles[span]:.1f} degrees differently on the board at "
                    f"{span[0]:.1f}-{span[1]:.1f} s of the video than at {used.start:.1f}-{used.end:.1f} s, which the "
                    f"calibration used: it was moved. If it was not aligned with the board then, {REDO['board']} and "
                    "record again, or set --segment board=START:END to a time both watches lay aligned")]


def placement_order(order: tuple[int, ...], protocol: tuple[int, ...], best_cost: float, protocol_cost: float) -> list[Finding]:
    """The placements fit the board best with the marks in ``order``, where the protocol says
    ``protocol`` (the marks whose placements were tracked, in the protocol's order)."""
    if order == protocol or protocol_cost < ORDER_MARGIN * best_cost or protocol_cost < ORDER_MIN_ERROR_M**2:
        return []
    said = ", ".join(str(mark + 1) for mark in order)
    expected = ", ".join(str(mark + 1) for mark in protocol)
    return [Finding("placements_out_of_order", "warning",
                    f"the camera placements fit the board only in the order of marks {said} "
                    f"({np.sqrt(protocol_cost) * 100:.0f} cm off in the order {expected}, {np.sqrt(best_cost) * 100:.1f} cm in "
                    f"this one); that order was used. If it is wrong, {REDO['mark']} and record again")]


def untracked_placements(missing: list[int]) -> list[Finding]:
    """Marks whose placement SLAM did not track: the board was aligned by the others."""
    if not missing:
        return []
    said = " and ".join(f"mark {mark + 1}" for mark in missing)
    return [Finding("placement_untracked", "warning",
                    f"the camera was not tracked while it lay on {said}; the board was aligned by the other marks, "
                    f"less surely. If the head looks off, {REDO['mark']}, or set the placement by hand with "
                    f"--segment mark_{missing[0] + 1}=START:END")]


def sync_quality(sync: ClockSync, side: str, swings_expected: int) -> list[Finding]:
    found = []
    if len(sync.video_tops_s) < swings_expected:
        found.append(Finding("few_swings", "warning",
                             f"only {len(sync.video_tops_s)} of {swings_expected} arm swings matched on the {side} watch; "
                             f"the sync is less certain. Next time, {REDO['swing']}"))
    if sync.residual_s > SYNC_RESIDUAL_WARN_S:
        found.append(Finding("sync_residual", "warning",
                             f"the {side} watch's swings disagree with the video by {sync.residual_s * 1000:.0f} ms (RMS); "
                             f"check the swing segment ({REDO['swing']}) or set it with --segment swing=START:END"))
    return found


def sync_methods_disagree(side: str, swing_minus_gyro_s: float) -> list[Finding]:
    """The arm swings and the carried camera's rotation put the watch's clock this far apart."""
    if abs(swing_minus_gyro_s) <= SYNC_METHODS_WARN_S:
        return []
    return [Finding("sync_methods_disagree", "warning",
                    f"the {side} watch's clock by the arm swings is {1000 * swing_minus_gyro_s:+.0f} ms from its clock by the "
                    "rotation it shared with the camera while carrying it to the marks; the better-measured one was used. "
                    f"Check the sync plot; if the swings look wrong, {REDO['swing']}, or set --segment swing=START:END")]


def camera_coverage(aligned: np.ndarray) -> list[Finding]:
    """``aligned``: per performance frame, whether the camera pose is in the aligned SLAM model."""
    share = float(np.mean(aligned)) if len(aligned) else 1.0
    if share >= 0.95:
        return []
    return [Finding("camera_track_split", "warning",
                    f"only {100 * share:.0f}% of the performance has camera poses in the SLAM model that the board "
                    "placements align; the head poses of the other frames are held from their neighbours (for up to "
                    "1.5 s after tracking ends, carried on by the camera's gyro at the last step's velocity). "
                    "Run SLAM again (more texture in view, slower head turns), or keep the performance in view of the "
                    "room seen during the protocol")]


def joined_models(bridges: list[dict]) -> list[Finding]:
    """``bridges``: ``model_bridge.Bridge.to_json`` of each SLAM model joined to the aligned one."""
    joined = [b for b in bridges if b["joined"]]
    if not joined:
        return []
    spans = ", ".join(f"{b['first_s']:.1f}-{b['last_s']:.1f} s (gap {b['gap_s']:.2f} s, {b['speed_ms']:.1f} m/s)" for b in joined)
    return [Finding("camera_track_joined", "warning",
                    f"camera tracking lost the board's map and restarted; the frames at {spans} were joined to it by "
                    "the camera's gyro and the head keeping its speed across the gap. Their head positions drift "
                    "by as much as the speed changed there: check the walk's path in the viewport")]


def track_jumps(jumps: list[dict]) -> list[Finding]:
    """``jumps``: ``track_jumps.Jump.to_json`` of each run of frames the aligned track moved impossibly fast in."""
    said = {
        "interpolated": lambda j: "the track came back where the walk would be, so only the frames between were dropped "
                                  "(the head interpolated across them)",
        "returned": lambda j: (f"the track came back where the walk was at {j['back_to_s']:.2f} s, before an earlier jump, so "
                               "the frames between were dropped (the head interpolated across them)"),
        "joined": lambda j: (f"the track {j['moved_side']} it went on elsewhere and was joined back by the camera's gyro and "
                             "the walk's speed: check the head's path there in the viewport"),
        "kept": lambda j: (f"the track {j['moved_side']} it went on elsewhere and could not be joined back ({j['reason']}), so "
                           "it was kept as tracked: the head may be off by metres there. Run SLAM again, or check the path "
                           "in the viewport"),
        "dropped": lambda j: f"the frames {j['moved_side']} it were dropped with it ({j['reason']})",
    }
    return [Finding("camera_track_jumped", "warning",
                    f"camera tracking jumped further than a head moves ({j['fastest_ms']:.0f} m/s) between {j['from_s']:.2f} "
                    f"and {j['to_s']:.2f} s; {said[j['outcome']](j)}") for j in jumps]


def lost_end_carried(carried: dict | None, video_end_s: float) -> list[Finding]:
    """``carried``: ``lost_ends.carry_lost_end``'s record of the frames after the track's last."""
    if carried is None:
        return []
    held = f", then held to the end ({video_end_s:.1f} s)" if video_end_s > carried["to_s"] + 1e-6 else ""
    return [Finding("camera_track_ended", "warning",
                    f"camera tracking ended at {carried['from_s']:.1f} s; the head was carried on to {carried['to_s']:.1f} s "
                    f"by the camera's gyro{' and its last step across the floor' if carried['walking'] else ', in place'}"
                    f"{held}. Its path there is a guess: check it in the viewport, or end the take where the camera still "
                    "sees texture")]


def watch_samples_missing(side: str, unmeasured: np.ndarray, held: np.ndarray, times: np.ndarray) -> list[Finding]:
    """One finding per watch naming the runs of frames whose acceleration it did not measure
    (``unmeasured``, (T,) at the video's ``times``) inside its recording: runs that reach the frames
    beyond it (``held``) or the video's ends are the recording's ends, which every take has."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], unmeasured.astype(np.int8), [0]])))
    outside = np.concatenate([[True], held, [True]])  # the video's ends count as beyond the recording
    runs = [(first, last) for first, last in zip(edges[::2], edges[1::2], strict=True)
            if not (outside[first] or outside[last + 1])]
    if not runs:
        return []
    named = ", ".join(f"{times[first]:.2f}-{times[last - 1]:.2f} s (frames {first}-{last - 1})" for first, last in runs[:5])
    more = f" and {len(runs) - 5} more" if len(runs) > 5 else ""
    seconds = sum(last - first for first, last in runs) * float(np.median(np.diff(times)))
    return [Finding("watch_samples_missing", "warning",
                    f"the {side} watch's acceleration is missing for {seconds:.1f} s in all: {named}{more}. It sent no "
                    "new samples there (a Bluetooth dropout or a gap in its recording), so the wrist there follows "
                    "the estimate without it; check it in the viewport")]


def low_confidence(segments: dict[str, Segment], threshold: float = 0.5) -> list[Finding]:
    return [Finding("low_confidence", "warning",
                    f"the {name} segment ({s.start:.1f}-{s.end:.1f} s) was found with confidence {s.confidence:.2f}; "
                    f"check it in the plot and set it with --segment {name}=START:END if it is wrong")
            for name, s in segments.items() if s.source == "detected" and s.confidence < threshold]


def vertical_against_gravity(R_wc: np.ndarray, grav_cv: np.ndarray, usable: np.ndarray) -> tuple[dict, list[Finding]]:
    """How far the aligned world's down (-z, seen from the camera) is from GRAV.

    ``R_wc`` are the aligned body orientations, ``grav_cv`` the camera's gravity directions in
    OpenCV camera axes. GoPro does not document whether GRAV points down or up, so the sign the
    data agrees with is used and reported.
    """
    seen_down = np.einsum("tji,j->ti", R_wc[usable], [0.0, 0.0, -1.0])
    cos = np.clip(np.sum(seen_down * grav_cv[usable], axis=1), -1.0, 1.0)
    sign = 1.0 if np.median(cos) >= 0 else -1.0
    angles = np.degrees(np.arccos(np.clip(sign * cos, -1.0, 1.0)))
    median = float(np.median(angles))
    summary = {"median_deg": round(median, 3), "p90_deg": round(float(np.percentile(angles, 90)), 3),
               "frames": int(usable.sum()), "grav_points": "down" if sign > 0 else "up"}
    findings = []
    if median > GRAVITY_WARN_DEG:
        findings.append(Finding("vertical_disagrees_with_grav", "warning",
                                f"the camera alignment's vertical is {median:.1f} degrees from the camera's gravity sensor "
                                f"(GRAV, median over {summary['frames']} frames): check that the board was level and that "
                                "the camera lay flat on each mark, then calibrate again"))
    return summary, findings
