"""Hand keypoints as Movie Clip tracks the animator can drag, and the optimised motion beside
the estimate.

Each hand's wrist and centre is one track on the head video's clip ("MEE Left Wrist", ...),
a marker on every video frame: enabled where ``keypoints.json`` has the point, disabled
(muted) where it has none, so an animator sees the gaps and can fill them. Video frame i is
clip frame i + 1, where the head camera keys it. Before F_opt runs again the markers are read
back (``save_corrections``) and whatever the animator moved, added or disabled reaches
``keypoints.json`` as source ``user`` (``mee_addon.keypoints.corrections``).
"""

from __future__ import annotations

from pathlib import Path

import bpy
import numpy as np

from ..mee_addon.keypoints.corrections import POINTS, apply_corrections
from ..mee_addon.keypoints.schema import SIDES, read_keypoints
from ..mee_addon.motion_io import load_motion
from ..mee_addon.take import Take
from .action import write_motion

TRACKS = {(side, point): f"MEE {side.title()} {point.title()}" for side in SIDES for point in POINTS}
ESTIMATED, OPTIMISED = "MEE_Estimated_Action", "MEE_Optimised"
PERFORMER = "MEE_Estimated"


def find_clip(folder: Path) -> bpy.types.MovieClip | None:
    """The Movie Clip of the take's video, if the file has one."""
    video = Take(folder).video_path.resolve()
    return next((c for c in bpy.data.movieclips if Path(bpy.path.abspath(c.filepath)).resolve() == video), None)


def head_clip(folder: Path) -> bpy.types.MovieClip:
    """The take's video as a Movie Clip, loaded if the file has none yet."""
    return find_clip(folder) or bpy.data.movieclips.load(str(Take(folder).video_path.resolve()))


def show_keypoints(folder: Path) -> bpy.types.MovieClip:
    """``keypoints.json`` as the clip's MEE tracks, replacing earlier ones."""
    keypoints = read_keypoints(folder / "keypoints.json")
    clip = head_clip(folder)
    tracks = clip.tracking.tracks
    for name in TRACKS.values():
        if (old := tracks.get(name)) is not None:
            tracks.remove(old)
    width, height = keypoints.image_size
    for (side, point), name in TRACKS.items():
        hand = keypoints.hands[side]
        pixels = hand.wrist if point == "wrist" else hand.centre
        track = tracks.new(name=name, frame=1)
        for frame in range(keypoints.frames):
            present = bool(hand.present[frame])
            u, v = pixels[frame] if present else (0.5 * width, 0.5 * height)  # a disabled marker mid-picture
            marker = track.markers.insert_frame(frame + 1, co=(u / width, 1.0 - v / height))
            marker.mute = not present
    return clip


def read_marks(clip: bpy.types.MovieClip, frames: int, size: tuple[int, int]) -> dict[tuple[str, str], np.ndarray] | None:
    """The MEE tracks' markers in pixels per video frame, NaN where disabled or absent; None
    when the clip has no MEE tracks (keypoints were never shown)."""
    width, height = size
    marks = {}
    for key, name in TRACKS.items():
        track = clip.tracking.tracks.get(name)
        if track is None:
            return None
        pixels = np.full((frames, 2), np.nan)
        for marker in track.markers:
            frame = marker.frame - 1
            if 0 <= frame < frames and not marker.mute:
                pixels[frame] = (marker.co[0] * width, (1.0 - marker.co[1]) * height)
        marks[key] = pixels
    return marks


def save_corrections(folder: Path) -> dict[str, int] | None:
    """Write the animator's marker changes into ``keypoints.json``; what changed, or None when
    there was nothing to read (no keypoints yet, or none shown in the clip)."""
    path = folder / "keypoints.json"
    if not path.exists():
        return None
    keypoints = read_keypoints(path)
    marks = read_marks(head_clip(folder), keypoints.frames, keypoints.image_size)
    if marks is None:
        return None
    corrected, counts = apply_corrections(keypoints, marks)
    if any(counts.values()):
        corrected.summary = {**corrected.summary, "corrections": counts}
        corrected.write(path)
    return counts


def show_optimised_motion(folder: Path) -> bpy.types.Object | None:
    """``motion_opt.npz`` as the action ``MEE_Optimised`` on the estimated performer, whose own
    action is kept (a fake user holds it) for ``use_motion`` to switch back to."""
    performer = bpy.data.objects.get(PERFORMER)
    if performer is None:
        return None
    if (estimated := bpy.data.actions.get(ESTIMATED)) is not None:
        estimated.use_fake_user = True
    if (old := bpy.data.actions.get(OPTIMISED)) is not None:
        bpy.data.actions.remove(old)
    write_motion(performer, load_motion(folder / "motion_opt.npz"), name=OPTIMISED)
    return performer


def use_motion(which: str) -> bool:
    """Put the estimate (``"estimated"``) or the optimised motion (``"optimised"``) on the performer."""
    performer = bpy.data.objects.get(PERFORMER)
    action = bpy.data.actions.get(ESTIMATED if which == "estimated" else OPTIMISED)
    if performer is None or action is None or performer.animation_data is None:
        return False
    performer.animation_data.action = action
    if hasattr(performer.animation_data, "action_suitable_slots") and action.slots:
        performer.animation_data.action_slot = action.slots[0]
    return True
