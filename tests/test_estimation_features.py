"""F_est's data: the validation split rule, synthetic IMU, contact labels, input features, metrics."""

import math

import numpy as np
import pytest
import torch
from conftest import DEMO_BVH

from mee_addon import rotations as rot
from mee_addon import rotations_torch
from mee_addon.bvh import read_bvh
from mee_addon.errors import InputError
from mee_addon.estimation import dataset, features
from mee_addon.estimation.inputs import from_motion
from mee_addon.estimation.metrics import motion_metrics
from mee_addon.motion import Motion
from mee_addon.retarget import retarget


def test_validation_split_is_by_style_and_take_number():
    assert dataset.validation_set("bandai-namco-1/dataset-1_walk_happy_002.bvh") == "unseen_styles"
    assert dataset.validation_set("dataset-1_dash_chimpira_001.bvh") == "unseen_styles"
    assert dataset.validation_set("dataset-1_bow_musical_005.bvh") == "unseen_styles"
    assert dataset.validation_set("dataset-1_walk_normal_005.bvh") is None  # dataset 1 splits by style only
    assert dataset.validation_set("dataset-2_run_elderly_015.bvh") == "seen_styles"
    assert not dataset.is_validation("dataset-2_run_elderly_014.bvh")
    assert not dataset.is_validation("dataset-2_walk-turn-left_youthful_001.bvh")
    names = ["dataset-2_run_elderly_015.bvh", "dataset-1_walk_old_001.bvh", "dataset-1_walk_happy_001.bvh"]
    clips = dataset.MotionSet(names, np.array([0, 1, 2, 3]), np.zeros((3, 24, 3)), np.zeros((3, 3)),
                              np.zeros((3, 24, 4)), np.zeros((3, 2, 3)), np.zeros((3, 2), bool))
    training, validation = clips.split_validation()
    assert training.names == names[1:2] and list(validation) == ["unseen_styles", "seen_styles"]
    assert validation["unseen_styles"].names == names[2:] and validation["seen_styles"].names == names[:1]


def test_a_run_can_hold_out_fewer_styles_and_is_told_of_a_style_that_does_not_exist():
    """``train --unseen-styles happy`` trains on chimpira and musical, as the shipped model did."""
    names = ["dataset-1_walk_happy_001.bvh", "dataset-1_dash_chimpira_001.bvh", "dataset-2_run_elderly_015.bvh"]
    clips = dataset.MotionSet(names, np.arange(4), np.zeros((3, 24, 3)), np.zeros((3, 3)),
                              np.zeros((3, 24, 4)), np.zeros((3, 2, 3)), np.zeros((3, 2), bool))
    training, validation = clips.split_validation(("happy",))
    assert training.names == names[1:2] and validation["unseen_styles"].names == names[:1]
    assert dataset.clip_styles(validation["unseen_styles"].names) == ["happy"]
    with pytest.raises(InputError, match="no clips of the style.*happpy.*Name styles from: chimpira, happy"):
        clips.split_validation(("happpy",))


def test_wrist_acceleration_of_a_constant_acceleration_is_exact():
    t = np.arange(60) / 30.0
    positions = np.zeros((60, 24, 3))
    positions[:, dataset.WRISTS[0], 2] = 0.5 * 3.0 * t**2  # 3 m/s^2 up
    positions[:, dataset.WRISTS[1], 0] = -0.5 * 1.5 * t**2
    acc = dataset.wrist_acceleration(positions, 30.0)
    assert np.allclose(acc[:, 0], [0.0, 0.0, 3.0]) and np.allclose(acc[:, 1], [-1.5, 0.0, 0.0])


def test_contact_labels_follow_height_and_speed():
    frames = 60
    positions = np.zeros((frames, 24, 3))
    positions[..., 2] = 0.05
    left, right = dataset.FEET
    # The left foot swings up and forward in frames 20..39; the right slides fast at floor level.
    lift = np.sin(np.linspace(0, np.pi, 20))
    for j in left:
        positions[20:40, j, 2] += 0.2 * lift
        positions[20:40, j, 0] += np.linspace(0, 0.6, 20)
        positions[40:, j, 0] += 0.6
    for j in right:
        positions[:, j, 0] = np.arange(frames) * 0.05  # 1.5 m/s
    labels = dataset.contact_labels(positions, 30.0)
    assert labels[:18, 0].all() and not labels[24:36, 0].any() and labels[42:, 0].all()
    assert not labels[:, 1].any()


def _turned(motion: Motion, yaw: float, shift) -> Motion:
    turn = rot.axis_rotation_matrix("Z", yaw)
    quats = motion.local_rotations.copy()
    quats[:, 0] = rot.quat_multiply(rot.matrix_to_quat(turn), quats[:, 0])
    return Motion(motion.skeleton, motion.fps, motion.root_translation @ turn.T + shift, quats)


def _features(motion: Motion, dual: bool):
    s = from_motion(motion)
    window = slice(10, 50)
    tensors = [torch.from_numpy(a[window][None]).float() for a in (s.head_pos, s.head_rot, s.wrist_rot, s.wrist_acc)]
    return features.input_features(*tensors, dual=dual)


def test_heading_normalised_features_do_not_change_with_yaw_and_place():
    motion = retarget(read_bvh(DEMO_BVH))
    base, _ = _features(motion, dual=True)
    moved, frame = _features(_turned(motion, 2.0, [3.0, -1.5, 0.0]), dual=True)
    n = features.FEATURES_PER_REP
    assert base.shape == (1, 40, 2 * n)
    assert torch.allclose(base[..., :n], moved[..., :n], atol=1e-4)
    # The global half keeps the world's axes, so it sees the turn: that is its purpose.
    assert (base[..., n:] - moved[..., n:]).abs().max() > 0.5
    # Heights stay heights above the floor in both.
    assert torch.allclose(base[..., 0], moved[..., 0], atol=1e-5)
    assert torch.allclose(frame.origin[:, 2], torch.zeros(1))


def test_heading_of_a_head_looking_down_is_still_its_yaw():
    yaw, pitch = 0.7, math.radians(85.0)
    head = rot.axis_rotation_matrix("Z", yaw) @ rot.axis_rotation_matrix("X", -pitch)
    heading = features.heading_matrix(torch.from_numpy(head)[None]).numpy()[0]
    assert np.allclose(heading, rot.axis_rotation_matrix("Z", yaw), atol=1e-6)


def test_targets_decode_back_to_the_world():
    torch.manual_seed(0)
    b, w = 2, 40
    head_pos = torch.randn(b, w, 3)
    head_rot = features.heading_matrix(torch.linalg.qr(torch.randn(b, w, 3, 3))[0])
    frame = features.reference_frame(head_pos, head_rot)
    positions = torch.randn(b, w, 22, 3)
    local = torch.linalg.qr(torch.randn(b, w, 22, 3, 3))[0]
    local = local * torch.linalg.det(local)[..., None, None]  # proper rotations
    targets = features.targets_from_truth(frame, head_pos, positions, local, torch.zeros(b, w, 2))
    root, rotations = features.decode_world(frame, head_pos, targets.root, targets.rotations)
    assert torch.allclose(root, positions[..., 0, :], atol=1e-5)
    assert torch.allclose(rotations, local, atol=1e-5)


def test_metrics_of_an_offset_pose():
    truth = np.random.default_rng(0).normal(size=(30, 24, 3))
    shifted = truth + [0.0, 0.01, 0.0]
    m = motion_metrics(shifted, truth, 30.0)
    assert np.isclose(m["mpjpe_cm"], 1.0) and np.isclose(m["root_pe_cm"], 1.0)
    assert np.isclose(m["rmpjpe_cm"], 0.0, atol=1e-9) and np.isclose(m["mpjve_cms"], 0.0, atol=1e-9)
    assert m["frames"] == 30 and np.isclose(m["jitter"], m["jitter_gt"])
    bent = truth.copy()
    bent[:, 5] += [0.0, 0.0, 0.22]  # one joint of 22 off by 22 cm
    assert np.isclose(motion_metrics(bent, truth, 30.0)["rmpjpe_cm"], 1.0)


def _demo_set() -> dataset.MotionSet:
    motion = retarget(read_bvh(DEMO_BVH))
    arrays = dataset.clip_arrays(motion)
    return dataset.MotionSet(["demo"], np.array([0, motion.num_frames]), motion.skeleton.offsets[None].astype(np.float32),
                             arrays["root"], arrays["quats"], arrays["wrist_acc"], arrays["contacts"])


def test_training_targets_rebuild_the_augmented_pose():
    from mee_addon.estimation.model import ModelConfig
    from mee_addon.estimation.train import Recipe, predicted_positions, simulate, training_batch
    from mee_addon.estimation.windows import WindowSource

    source = WindowSource(_demo_set(), 40)
    starts = source.starts[::7]
    gen = torch.Generator().manual_seed(3)
    batch = training_batch(source, starts, gen, Recipe())
    feats, targets, truth, offsets = simulate(batch, ModelConfig(), gen)
    assert feats.shape == (len(starts), 40, 62) and torch.isfinite(feats).all()
    # The targets, fed back as if the network had output them, give the true joint positions
    # of the new performer (turned, mirrored or not, resized bone by bone) by forward kinematics.
    rebuilt = predicted_positions({"rot6d": rotations_torch.matrix_to_6d(targets.rotations), "root": targets.root}, offsets)
    assert torch.allclose(rebuilt, truth, atol=1e-4)
    scale = offsets[:, 4].norm(dim=-1) / source.gather(starts)["offsets"][:, 4].norm(dim=-1)  # thigh length
    assert ((scale > 0.85 * 1.45 / 1.5 - 1e-3) & (scale < 1.15 * 2.0 / 1.5 + 1e-3)).all() and scale.std() > 0.01
    ideal = simulate(source.gather(starts), ModelConfig(), None)[0]
    assert not torch.allclose(feats, ideal, atol=1e-2)


def test_a_waving_wrists_path_comes_back_from_its_acceleration_despite_a_bias():
    """``integrated``: a 10 cm wave at 1.5 Hz read by a watch with a 0.1 m/s² bias, integrated
    twice; what a quadratic in time cannot tell (start, speed, bias) is taken out of both."""
    t = torch.arange(40, dtype=torch.float64) / 30.0
    wave = 0.1 * torch.sin(2 * math.pi * 1.5 * t)
    acc = torch.zeros(1, 40, 2, 3, dtype=torch.float64)
    acc[0, :, 1, 2] = -(2 * math.pi * 1.5) ** 2 * wave + 0.1
    path = features.detrended_paths(acc)[0]
    basis = torch.stack([torch.ones(40), t, t * t], dim=1).double()
    truth = wave - basis @ torch.linalg.lstsq(basis, wave[:, None]).solution[:, 0]
    assert (path[:, 1, 2] - truth).abs().max() < 0.002 and truth.abs().max() > 0.08
    assert path[:, 0].abs().max() < 1e-9 and path[:, 1, :2].abs().max() < 1e-9


def test_the_integrated_paths_add_six_values_to_each_representation():
    motion = retarget(read_bvh(DEMO_BVH))
    s = from_motion(motion)
    tensors = [torch.from_numpy(a[10:50][None]).float() for a in (s.head_pos, s.head_rot, s.wrist_rot, s.wrist_acc)]
    plain, _ = features.input_features(*tensors, dual=True)
    more, _ = features.input_features(*tensors, dual=True, integrated=True)
    n, k = features.FEATURES_PER_REP, features.INTEGRATED_PER_REP
    assert more.shape == (1, 40, 2 * (n + k))
    assert torch.equal(more[..., :n], plain[..., :n]) and torch.equal(more[..., n + k:2 * n + k], plain[..., n:])
    assert more[..., n:n + k].abs().max() > 0.01  # the demo clip's wrists move
