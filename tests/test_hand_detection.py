"""MediaPipe Hands as the sync's hand detector, on a real head camera's frame with a real hand
in it, on a synthetic room with none, and the take.json choice between it and skin colour."""

from __future__ import annotations

import subprocess
import sys

import cv2
import numpy as np
import pytest
from conftest import ROOT

from mee_addon import rotations as rot
from mee_addon.calibration.detector_choice import make_detector
from mee_addon.calibration.mediapipe_detector import MediaPipeHandDetector
from mee_addon.capture.video import read_frame
from mee_addon.errors import InputError
from mee_addon.synth.render import intrinsics, render_frame
from mee_addon.synth.room import Room

ARIA = ROOT / "tests" / "fixtures" / "aria-fisheye-walk.mp4"


@pytest.fixture(scope="module")
def first_aria_frame() -> np.ndarray:
    """A hand raised into the lower left corner of a head-worn fisheye camera, fingers up."""
    return read_frame(ARIA, 0)


def test_the_real_hand_in_a_head_cameras_corner_is_seen(first_aria_frame):
    hands = MediaPipeHandDetector().detect(first_aria_frame)
    assert len(hands) == 1
    assert hands[0].score == 1.0 and 0.005 < hands[0].area < 0.03  # fingers in the corner of a wide view


def test_a_hand_nearer_the_camera_has_a_larger_area(first_aria_frame):
    """The same hand twice as near: the lower left quarter blown up to the whole frame."""
    height, width = first_aria_frame.shape[:2]
    nearer = cv2.resize(first_aria_frame[height // 2:, :width // 2], (width, height), interpolation=cv2.INTER_LINEAR)
    (far,) = MediaPipeHandDetector().detect(first_aria_frame)
    (near,) = MediaPipeHandDetector().detect(nearer)
    assert near.area == pytest.approx(4 * far.area, rel=0.35)


def test_a_synthetic_room_without_arms_holds_no_hands():
    size = (640, 360)
    R_wc = rot.axis_rotation_matrix("X", np.radians(-100.0))  # looking level along +y, a little down
    frame = render_frame(Room.generate(2), intrinsics(size, 92.0), R_wc, np.array([0.0, 0.0, 1.6]), size)
    assert frame.std() > 10  # a textured room, not a blank frame
    assert MediaPipeHandDetector().detect(frame) == []


def test_without_mediapipe_the_take_is_told_how_to_install_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "mediapipe", None)  # what an import of an absent package meets
    with pytest.raises(InputError) as caught:
        make_detector("mediapipe", "take/take.json")
    message = str(caught.value)
    assert message.startswith("take/take.json: asks for the hand detector 'mediapipe'")
    assert "pip install --no-deps mediapipe==0.10.14" in message and "protobuf==4.25.9" in message
    assert '"hand_detector": "skin_colour"' in message


def test_the_skin_colour_detector_never_loads_mediapipe():
    code = ("import sys; from mee_addon.calibration.detector_choice import make_detector; "
            "d = make_detector('skin_colour'); print(d.name, 'mediapipe' in sys.modules)")
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["skin", "colour", "False"]


def test_the_real_hands_wrist_and_centre_are_given_in_the_frames_pixels(first_aria_frame):
    """The raised hand in the lower left corner: its wrist below its centre (fingers up), both in
    that corner, and labelled as the wearer's hand (MediaPipe's selfie labels turned round)."""
    height, width = first_aria_frame.shape[:2]
    (hand,) = MediaPipeHandDetector().keypoints(first_aria_frame)
    assert hand.wrist[0] < width / 2 and hand.wrist[1] > height / 2
    assert hand.centre[1] < hand.wrist[1] and np.linalg.norm(hand.centre - hand.wrist) < 0.2 * width
    assert hand.handedness in ("left", "right") and 0.0 < hand.score <= 1.0
