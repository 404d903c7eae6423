"""What a finished stage found, in one line: the panel's summary under each done step and the
``status`` command's ``result``.

Each line is read off the stage's record (``stage_<name>.json``'s summary), so it describes the
run that made the take's artefacts, not the settings of today. A record written by an older
version may lack a figure; its line then says what it can, and an empty line means nothing.
"""

from __future__ import annotations

from collections.abc import Callable


def _import(summary: dict) -> str:
    video, watches = summary["video"], sorted(summary["watches"])
    return (f"{video['duration_s']:.1f} s of video at {video['fps']:.2f} fps, "
            f"{' and '.join(watches)} watch{'es' if len(watches) > 1 else ''}")


def _slam(summary: dict) -> str:
    line = f"{100 * summary['registered_fraction']:.0f}% of frames tracked"
    lens = summary.get("lens", {})
    if "source" in lens:
        line += f", lens from {lens['source']} ({lens['hfov_deg']:.0f}° wide)"
    lost = summary.get("lost_spans", [])
    return line + (f", {len(lost)} lost span{'s' if len(lost) > 1 else ''}" if lost else "")


def _calibrate(summary: dict) -> str:
    findings = len(summary.get("findings", []))
    return f"the performance starts at {summary['performance_start_s']:.2f} s, " + (
        f"{findings} finding{'s' if findings > 1 else ''} to check" if findings else "protocol found as expected")


def _estimate(summary: dict) -> str:
    return f"{summary['frames']} frames, a performer {summary['performer_height_m']:.2f} m tall"


def _keypoints(summary: dict) -> str:
    shares = summary["share_with_keypoint"]
    return "a keypoint in " + ", ".join(f"{100 * share:.0f}% of frames for the {side} hand" for side, share in sorted(shares.items()))


def _optimise(summary: dict) -> str:
    if not summary.get("windows_with_cues"):
        return "no keypoints to follow: the motion is the estimate"
    return (f"wrists {summary['reprojection_px_start']:.0f} → {summary['reprojection_px_end']:.0f} px from the keypoints, "
            f"{summary['windows_with_cues']} of {summary['windows']} windows moved")


RESULT_LINES: dict[str, Callable[[dict], str]] = {"import": _import, "slam": _slam, "calibrate": _calibrate,
                                                 "estimate": _estimate, "keypoints": _keypoints, "optimise": _optimise}


def result_line(stage: str, summary: dict) -> str:
    """The one-line result of ``stage`` from its record's summary ("" where it holds too little)."""
    try:
        return RESULT_LINES[stage](summary)
    except (KeyError, TypeError, ValueError):  # a record from before the figure existed
        return ""
