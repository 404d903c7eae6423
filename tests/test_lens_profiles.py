"""The GoPro lens table: the camera and digital lens read from the file, and the lens they give."""

from __future__ import annotations

import struct

import cv2
import numpy as np
import pytest

from mee_addon.capture.device_info import DeviceInfo, read_device
from mee_addon.lens_profiles import HERO6_WIDE, HERO9_WIDE, camera_name, profile_for
from mee_addon.synth.gpmf_writer import StreamData, container, klv, payloads, text
from mee_addon.synth.mp4_telemetry import add_telemetry

KARMA = "tests/fixtures/gopro-karma.mp4"
ARIA = "tests/fixtures/aria-fisheye-walk.mp4"


def _gopro_file(path, device: str, settings: list[bytes]) -> None:
    """Two frames of video with a gpmd track whose device is ``device`` and udta/GPMF ``settings``."""
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 30.0, (64, 36))
    for _ in range(2):
        writer.write(np.zeros((36, 64, 3), np.uint8))
    writer.release()
    accl = StreamData("ACCL", "Accelerometer", np.zeros((4, 3)), units="m/s²")
    add_telemetry(path, payloads([accl], [[2, 2]], device=device), [1001, 1001], b"".join(settings))


def test_the_karma_clip_is_a_hero5_black_in_its_default_wide_lens():
    device = read_device(KARMA)
    assert device == DeviceInfo(name="Camera", firmware="HD5.02.02.00.00")  # a HERO5 names itself "Camera"
    match = profile_for(device, 854, 480)
    assert match.camera == "HERO5 Black" and match.lens_mode == "W"
    assert match.lens == HERO6_WIDE.lens(854, 480) and match.lens.model == "fisheye"
    assert any("default, Wide" in a for a in match.assumed) and any("calibrated camera" in a for a in match.assumed)
    assert 116 < match.lens.hfov_deg() < 120  # GoPro's Wide 16:9: about 118 degrees


def test_a_file_that_is_no_gopro_has_no_profile():
    device = read_device(ARIA)
    assert device == DeviceInfo() and device.to_json() == {}
    assert profile_for(device, 2560, 1920) is None


def test_hero8_and_later_settings_name_the_model_lens_and_field_of_view(tmp_path):
    video = tmp_path / "gx.mp4"
    global_settings = container("DEVC", [text("DVNM", "Global Settings"), text("MINF", "HERO11 Black"),
                                         text("FMWR", "H22.01.01.09.23"), text("EISA", "HS AutoBoost")])
    lens_settings = container("DEVC", [text("DVNM", "Large FOV"), klv("ZFOV", "f", 4, 1, struct.pack(">f", 141.09)),
                                       text("VFOV", "H")])
    _gopro_file(video, "HERO11 Black", [global_settings, lens_settings])
    device = read_device(video)
    assert device.name == "HERO11 Black" and device.model == "HERO11 Black" and device.firmware == "H22.01.01.09.23"
    assert device.lens_mode == "H" and device.diagonal_fov_deg == pytest.approx(141.09, abs=1e-4)
    assert device.stabilisation == "HS AutoBoost"
    match = profile_for(device, 848, 480)
    assert match.lens_mode == "H" and match.lens.dist == HERO9_WIDE.dist
    assert match.lens.diagonal_fov_deg() == pytest.approx(141.09, abs=0.01)
    assert "ZFOV" in match.source and any("HyperView" in a for a in match.assumed)


def test_a_max_in_hero_mode_is_known_by_its_device_name(tmp_path):
    video = tmp_path / "gh.mp4"
    _gopro_file(video, "GoPro Max", [])
    match = profile_for(read_device(video), 848, 480)
    assert match.camera == "GoPro Max" and match.lens == HERO9_WIDE.lens(848, 480)
    assert any("calibrated camera" in a for a in match.assumed)  # no calibration of the MAX itself


@pytest.mark.parametrize("device, camera", [
    (DeviceInfo(name="HERO7 Black"), "HERO7 Black"), (DeviceInfo(name="Hero7 Black"), "HERO7 Black"),
    (DeviceInfo(name="GoPro Max"), "GoPro Max"), (DeviceInfo(model="HERO11 Black", name="Global Settings"), "HERO11 Black"),
    (DeviceInfo(name="Camera", firmware="HD5.02.02.00.00"), "HERO5 Black"),
    (DeviceInfo(name="Camera", firmware="H19.03.02.00.00"), "GoPro Max"),
    (DeviceInfo(name="Camera"), None), (DeviceInfo(name="DJI Osmo Action"), None),
])
def test_camera_names(device, camera):
    assert camera_name(device) == camera


def test_linear_is_a_pinhole_of_the_files_field_of_view_and_needs_it():
    linear = profile_for(DeviceInfo(model="HERO9 Black", lens_mode="L", diagonal_fov_deg=95.0), 1920, 1080)
    assert linear.lens.model == "pinhole" and linear.assumed == []
    assert linear.lens.diagonal_fov_deg() == pytest.approx(95.0, abs=1e-6)
    assert profile_for(DeviceInfo(model="HERO9 Black", lens_mode="L"), 1920, 1080) is None
    assert profile_for(DeviceInfo(model="HERO9 Black", lens_mode="S"), 1920, 1080) is None


def test_a_wide_profile_is_the_same_lens_at_every_resolution_and_aspect():
    small, large = HERO9_WIDE.lens(960, 540), HERO9_WIDE.lens(3840, 2160)
    assert small.hfov_deg() == pytest.approx(large.hfov_deg()) and small.fx == pytest.approx(435.45)
    four_three = HERO9_WIDE.lens(1920, 1440)  # 4:3 Wide uses the same sensor width: taller, same horizontal view
    assert four_three.hfov_deg() == pytest.approx(small.hfov_deg()) and four_three.cy == 720.0


def test_a_synthetic_wide_camera_names_its_model_and_is_one_unit_of_it(tmp_path):
    """Synthetic Wide takes are filmed as a real GoPro is: the file names a HERO10 Black, which
    the table serves with the HERO9's calibration, while the camera's own lens is a unit of
    the model, a little off that calibration."""
    from mee_addon.synth import stabilise
    from mee_addon.synth.lenses import GOPRO_MODEL, PINHOLE, WIDE, unit_lens

    units = [unit_lens("wide", seed) for seed in range(40)]
    focal = np.array([unit.fx / WIDE.fx for unit in units])
    assert 0.005 < focal.std() < 0.015 and np.abs(focal - 1.0).max() <= 0.02 + 1e-9
    assert 0.5 < np.std([unit.hfov_deg() for unit in units]) < 3.0  # degrees either side of the model's 118.7
    assert unit_lens("wide", 7) == unit_lens("wide", 7) and unit_lens("pinhole", 7) == PINHOLE
    video = tmp_path / "head.mp4"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"mp4v"), 30.0, (64, 36))
    for _ in range(30):
        writer.write(np.zeros((36, 64, 3), np.uint8))
    writer.release()
    still = np.broadcast_to(np.eye(3), (30, 3, 3)).copy()
    stabilise.write_telemetry(video, "hypersmooth-off", still, still.copy(), 30.0, device=GOPRO_MODEL)
    match = profile_for(read_device(video), 640, 360)
    assert match.camera == GOPRO_MODEL and match.lens == HERO9_WIDE.lens(640, 360) != units[7].scaled(640, 360)
