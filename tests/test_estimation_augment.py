"""F_est's training windows as new performers (mirror, bones, speed) and the watches' errors."""

import math

import pytest
import torch

from mee_addon.estimation.mirror import MIRROR, reflect_rotations
from mee_addon.estimation.train import SensorNoise, _dropouts, _tracking_errors, recipe_with, watch_errors
from mee_addon.estimation.windows import MARGIN, POSE_JITTER_DEG, SEGMENTS, MotionAugment, WindowSource, body_scales
from mee_addon.skeleton import SMPL_JOINTS

AS_RECORDED = MotionAugment(0.0, 0.0, (1.5, 1.5), (1.0, 1.0))


@pytest.fixture(scope="module")
def source(demo_motion_set) -> WindowSource:
    return WindowSource(demo_motion_set[0], 40)


def _starts(source: WindowSource) -> torch.Tensor:
    """Windows with room for their filters' margins inside the clip (at its ends, frames are held)."""
    return source.starts[MARGIN:-MARGIN:15]


def test_a_window_left_as_recorded_is_the_recorded_one(source):
    """Forward kinematics and accelerations redone per batch agree with the dataset's own."""
    recorded = source.gather(_starts(source))
    redone = source.augmented(_starts(source), torch.Generator().manual_seed(0), AS_RECORDED)
    for key in ("pos", "glob", "local", "contacts", "offsets"):
        assert torch.allclose(redone[key], recorded[key], atol=1e-5), key
    assert torch.allclose(redone["acc"], recorded["acc"], atol=1e-3)  # m/s^2


def test_the_mirror_image_exchanges_left_and_right(source):
    recorded = source.gather(_starts(source))
    mirrored = source.augmented(_starts(source), torch.Generator().manual_seed(0), MotionAugment(1.0, 0.0, (1.5, 1.5), (1.0, 1.0)))
    flip = torch.tensor([-1.0, 1.0, 1.0])
    left_wrist, right_wrist = SMPL_JOINTS.index("left_wrist"), SMPL_JOINTS.index("right_wrist")
    assert MIRROR[left_wrist] == right_wrist and MIRROR[0] == 0
    assert torch.allclose(mirrored["pos"], (recorded["pos"] * flip)[:, :, MIRROR[:22]], atol=1e-5)
    # The left watch now reports the right wrist's acceleration, reflected.
    assert torch.allclose(mirrored["acc"][:, :, 0], recorded["acc"][:, :, 1] * flip, atol=1e-3)
    assert torch.equal(mirrored["contacts"], recorded["contacts"].flip(-1))
    assert mirrored["mirrored"].all()


def _degrees_between_means(a: torch.Tensor, b: torch.Tensor) -> float:
    """The angle between the chordal means of two sets of rotations (N, 3, 3)."""
    def mean(r):
        u, _, vh = torch.linalg.svd(r.double().mean(0))
        return u @ vh
    cos = ((mean(a).T @ mean(b)).trace() - 1) / 2
    return float(torch.rad2deg(torch.arccos(cos.clamp(-1, 1))))


def test_the_mirror_image_keeps_the_rig_s_twists(source):
    """The archive's rig turns the spine's first joint about 90 degrees and the collars about
    their bones, unlike on the two sides; a mirror image's rotations follow the same rig (as a
    left-handed performer's would), not the reflection of the other side's twist."""
    starts = _starts(source)
    recorded = source.gather(starts)
    mirrored = source.augmented(starts, torch.Generator().manual_seed(0), MotionAugment(1.0, 0.0, (1.5, 1.5), (1.0, 1.0)))
    for name in ("spine1", "left_collar", "left_elbow"):
        j = SMPL_JOINTS.index(name)
        plain = reflect_rotations(recorded["local"][:, :, MIRROR[j]]).reshape(-1, 3, 3)
        assert _degrees_between_means(plain, recorded["local"][:, :, j].reshape(-1, 3, 3)) > 45, name
        assert _degrees_between_means(mirrored["local"][:, :, j].reshape(-1, 3, 3),
                                      recorded["local"][:, :, j].reshape(-1, 3, 3)) < 15, name
    # The left watch reads the right wrist's rotation reflected, turned by the rig's wrist twist.
    twist = source.twists[SMPL_JOINTS.index("left_wrist")]
    assert torch.allclose(mirrored["glob"][:, :, 1], reflect_rotations(recorded["glob"][:, :, 2]) @ twist, atol=1e-4)


def test_a_taller_performer_is_the_recorded_one_scaled_feet_on_the_floor(source):
    """Stature alone scales every position, the hips' height and travel included; bones of their
    own lengths keep the feet on the floor as the performer's were."""
    recorded = source.gather(_starts(source))
    tall = source.augmented(_starts(source), torch.Generator().manual_seed(0), MotionAugment(0.0, 0.0, (2.0, 2.0), (1.0, 1.0)))
    assert torch.allclose(tall["pos"], recorded["pos"] * 2.0 / 1.5, atol=1e-5)
    varied = source.augmented(_starts(source), torch.Generator().manual_seed(5), MotionAugment(0.0, 0.15, (1.45, 2.0), (1.0, 1.0)))
    feet = [SMPL_JOINTS.index(n) for n in ("left_ankle", "right_ankle", "left_foot", "right_foot")]
    legs = varied["offsets"][:, 4:8:3].norm(dim=-1).sum(-1) / recorded["offsets"][:, 4:8:3].norm(dim=-1).sum(-1)
    lowest = varied["pos"][:, :, feet, 2].amin(dim=(1, 2))
    assert torch.allclose(lowest, recorded["pos"][:, :, feet, 2].amin(dim=(1, 2)) * legs, atol=0.03)


def test_a_jittered_pose_turns_the_upper_body_and_leaves_the_legs_and_feet_as_recorded(source):
    """The new pose must reach the watches (the wrists move, their accelerations change) and stay
    within each joint's stated turn, while the feet stay where the clip planted them."""
    recorded = source.gather(_starts(source))
    jittered = source.augmented(_starts(source), torch.Generator().manual_seed(3),
                                MotionAugment(0.0, 0.0, (1.5, 1.5), (1.0, 1.0), pose_jitter=1.0))
    legs = [SMPL_JOINTS.index(n) for n in ("pelvis", "left_hip", "right_hip", "left_knee", "right_knee",
                                           "left_ankle", "right_ankle", "left_foot", "right_foot")]
    assert torch.allclose(jittered["pos"][:, :, legs], recorded["pos"][:, :, legs], atol=1e-5)
    assert torch.equal(jittered["contacts"], recorded["contacts"])
    wrists = [SMPL_JOINTS.index("left_wrist"), SMPL_JOINTS.index("right_wrist")]
    moved = (jittered["pos"][:, :, wrists] - recorded["pos"][:, :, wrists]).norm(dim=-1)
    assert moved.mean() > 0.05 and moved.max() < 0.8  # metres: a different arm pose, not a different body
    assert (jittered["acc"] - recorded["acc"]).norm(dim=-1).mean() > 0.05  # m/s^2, derived anew
    for name, limit in POSE_JITTER_DEG.items():
        j = SMPL_JOINTS.index(name)
        relative = recorded["local"][:, :, j].transpose(-1, -2) @ jittered["local"][:, :, j]
        angle = torch.rad2deg(torch.arccos(((relative.diagonal(dim1=-2, dim2=-1).sum(-1) - 1) / 2).clamp(-1, 1)))
        assert angle.max() <= limit + 0.1 and angle.max() > 0.3 * limit, name
    none = source.augmented(_starts(source), torch.Generator().manual_seed(3),
                            MotionAugment(0.0, 0.0, (1.5, 1.5), (1.0, 1.0), pose_jitter=0.0))
    assert torch.allclose(none["local"], recorded["local"], atol=1e-5)


def test_bodies_vary_bone_by_bone_within_the_stated_range():
    aug = MotionAugment()
    scales = body_scales(4000, torch.Generator().manual_seed(1), aug)[..., 0]
    low, high = 0.85 * 1.45 / 1.5, 1.15 * 2.0 / 1.5
    assert scales.min() > low - 1e-4 and scales.max() < high + 1e-4
    for left, right in (("left_knee", "right_knee"), ("left_wrist", "right_wrist")):
        assert torch.equal(scales[:, SMPL_JOINTS.index(left)], scales[:, SMPL_JOINTS.index(right)])
    thigh, forearm = scales[:, SMPL_JOINTS.index("left_knee")], scales[:, SMPL_JOINTS.index("left_wrist")]
    ratio = thigh / forearm  # the same stature, different proportions
    assert ratio.min() < 0.8 and ratio.max() > 1.25 and len(SEGMENTS) == 11


def test_a_faster_performance_covers_more_of_the_clip(source):
    starts = _starts(source)
    recorded = source.gather(starts + 0)
    fast = source.augmented(starts, torch.Generator().manual_seed(0), MotionAugment(0.0, 0.0, (1.5, 1.5), (1.25, 1.25)))
    assert torch.allclose(fast["speed"], torch.full((len(starts),), 1.25))
    # Frame 4 of the fast window is recorded frame 5; frame 1 lies a quarter past recorded frame 1.
    assert torch.allclose(fast["pos"][:, 4], recorded["pos"][:, 5], atol=1e-5)
    between = 0.75 * recorded["pos"][:, 1, 0] + 0.25 * recorded["pos"][:, 2, 0]
    assert torch.allclose(fast["pos"][:, 1, 0], between, atol=1e-5)  # the root, interpolated


def test_a_tilted_watch_reports_gravity_it_should_have_removed():
    b, w = 2000, 40
    still = torch.eye(3).expand(b, w, 2, 3, 3)
    noise = SensorNoise(0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.0, (2, 10), 0.0, 0.0)
    rot, acc = watch_errors(still, torch.zeros(b, w, 2, 3), noise, torch.Generator().manual_seed(2))
    tilt = torch.rad2deg(torch.arccos(rot[..., 2, 2].clamp(max=1.0)))
    leak = acc.norm(dim=-1)
    assert torch.allclose(leak, 2 * 9.81 * torch.sin(torch.deg2rad(tilt) / 2), atol=1e-3)  # gravity turned by the tilt
    assert 1.0 < float(tilt.mean()) < 2.5  # an RMS of 2 degrees about horizontal axes


def test_a_dropped_run_of_samples_repeats_the_last_one():
    b, w = 500, 40
    acc = torch.arange(w, dtype=torch.float32)[None, :, None, None].expand(b, w, 2, 3).contiguous()
    rot = torch.eye(3).expand(b, w, 2, 3, 3).contiguous()
    _, held = _dropouts(rot, acc, SensorNoise(dropout_probability=0.5), torch.Generator().manual_seed(4))
    frames = held[..., 0]
    repeats = (torch.diff(frames, dim=1) == 0).sum(1)  # per window and watch
    dropped = repeats > 0
    assert abs(float(dropped.float().mean()) - 0.5) < 0.05
    assert int(repeats.max()) <= 10 and int(repeats[dropped].min()) >= 1
    assert (torch.diff(frames, dim=1) >= 0).all()  # never from the future


def test_a_slam_like_head_drifts_across_a_window_and_stands_off_the_floor():
    gen = torch.Generator().manual_seed(5)
    assert not _tracking_errors(torch.Size((50, 40, 3)), SensorNoise(), gen).any()  # off by default
    err = _tracking_errors(torch.Size((4000, 40, 3)), SensorNoise().slam_head(), gen)
    across = 100 * (err[:, -1, :2] - err[:, 0, :2]).norm(dim=-1)  # cm, first frame to last
    assert 3.0 < float(across.median()) < 5.0  # the 1.3-5.9 cm tracking drifts within a window
    height = 100 * err[:, :, 2].mean(1).abs()
    assert 2.5 < float(height.median()) < 4.5
    steps = 100 * torch.diff(err, dim=1).norm(dim=-1)
    assert 0.3 < float(steps.median()) < 1.5  # frame-to-frame noise of up to 1.3 cm
    assert float(err[:, :, :2].mean(1).abs().max()) < 0.02  # no horizontal offset: drift through the centre


def test_an_unknown_augmentation_is_named():
    with pytest.raises(ValueError, match="unknown augmentations \\['flip'\\]"):
        recipe_with({"flip"})
    first = recipe_with(set())
    assert first.motion == MotionAugment.none() and first.sensors == SensorNoise.ideal_watches()
    assert math.isclose(first.motion.stature_m[0], 0.85 * 1.5)
