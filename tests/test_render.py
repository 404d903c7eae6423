"""The synthetic head camera: exact pinhole pictures of a textured room that pycolmap can track.

Every check compares the renderer (homographies, polygon masks, depth buffer) with an
independent per-ray answer from ``Room.cast`` or with structure from motion itself.
"""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
import pycolmap
import pytest
from scipy.ndimage import maximum_filter, minimum_filter
from scipy.spatial.transform import Rotation

from mee_addon.errors import OutputError
from mee_addon.synth.render import Capsule, intrinsics, label_frame, render_frame, render_video
from mee_addon.synth.room import FREE_HALF_M, Room
from mee_addon.synth.scene import SOLID

SIZE = (320, 180)
K = intrinsics(SIZE, 90.0)


def look(yaw_deg: float, pitch_deg: float) -> np.ndarray:
    """R_wc of a level camera facing heading ``yaw_deg`` (0 = +y, 90 = -x), tilted up by ``pitch_deg``."""
    yaw, pitch = np.radians([yaw_deg, pitch_deg])
    forward = np.array([-np.sin(yaw) * np.cos(pitch), np.cos(yaw) * np.cos(pitch), np.sin(pitch)])
    right = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    return np.column_stack([right, np.cross(forward, right), forward])


def pixel_rays(R_wc: np.ndarray, K: np.ndarray, size: tuple[int, int], offset: float) -> np.ndarray:
    """World direction through the point (u + offset, v + offset) of every pixel, row-major."""
    u, v = np.meshgrid(np.arange(size[0]) + offset, np.arange(size[1]) + offset)
    return np.stack([u, v, np.ones_like(u)], -1).reshape(-1, 3) @ np.linalg.inv(K).T @ R_wc.T


def bilinear(texture: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Texture colour at index coordinates (x, y), texel centres on integers, edges clamped."""
    h, w = texture.shape[:2]
    x, y = np.clip(x, 0, w - 1), np.clip(y, 0, h - 1)
    x0, y0 = np.minimum(x.astype(int), max(w - 2, 0)), np.minimum(y.astype(int), max(h - 2, 0))
    x1, y1 = np.minimum(x0 + 1, w - 1), np.minimum(y0 + 1, h - 1)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    t = texture.astype(float)
    return (t[y0, x0] * (1 - fx) + t[y0, x1] * fx) * (1 - fy) + (t[y1, x0] * (1 - fx) + t[y1, x1] * fx) * fy


def expected_colours(room: Room, R_wc: np.ndarray, p_wc: np.ndarray, offset: float) -> tuple[np.ndarray, np.ndarray]:
    """Surface index and level-0 texture colour the ray through each pixel's ``offset`` point meets."""
    index, _, uv = room.cast(p_wc, pixel_rays(R_wc, K, SIZE, offset))
    colour = np.zeros((len(index), 3))
    for s in np.unique(index[index >= 0]):
        hit = index == s
        texture = room.surfaces[s].mips[0]
        h, w = texture.shape[:2]
        colour[hit] = bilinear(texture, uv[hit, 0] * w - 0.5, uv[hit, 1] * h - 0.5)
    return index, colour


def magnified(room: Room, R_wc: np.ndarray, p_wc: np.ndarray) -> np.ndarray:
    """Pixels whose one-pixel steps move less than 0.7 texel of their surface: drawn from mip level 0."""
    index, _, uv = room.cast(p_wc, pixel_rays(R_wc, K, SIZE, 0.5))
    steps = [room.cast(p_wc, pixel_rays(R_wc, K, SIZE, 0.5) + R_wc @ np.linalg.inv(K) @ e)[2] for e in np.eye(3)[:2]]
    texels = np.array([s.mips[0].shape[1::-1] for s in room.surfaces])[index]
    return np.all([np.abs((step - uv) * texels).max(axis=1) < 0.7 for step in steps], axis=0)


def colour_errors(room: Room, R_wc: np.ndarray, p_wc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-channel-max colour error of the rendering at magnified pixels, against the texture seen
    through the pixel centres (COLMAP's rule) and through the integer corners (the wrong rule)."""
    image = render_frame(room, K, R_wc, p_wc, SIZE).reshape(-1, 3).astype(float)
    index, right = expected_colours(room, R_wc, p_wc, 0.5)
    _, wrong = expected_colours(room, R_wc, p_wc, 0.0)
    keep = magnified(room, R_wc, p_wc) & (index >= 0)
    assert keep.sum() > 5000
    return np.abs(image - right)[keep].max(axis=1), np.abs(image - wrong)[keep].max(axis=1)


@pytest.fixture(scope="module")
def room() -> Room:
    return Room.generate(3)


POSES = [(20, -20, (0.0, 0.0, 1.6)), (200, -35, (1.0, 1.0, 1.6)), (120, -10, (-1.0, 0.5, 1.7))]


@pytest.mark.parametrize("yaw, pitch, p", POSES)
def test_pixels_show_the_texture_their_centre_ray_meets(yaw, pitch, p):
    # Coarse texels so that most pixels of a 320x180 view sample mip level 0.
    room = Room.generate(3, texel_m=0.03)
    right, wrong = colour_errors(room, look(yaw, pitch), np.array(p))
    assert right.mean() < 1.0 and right.max() <= 8  # bilinear weights are quantised to 1/32 texel
    assert wrong.mean() > 5 * right.mean()  # a half-pixel shift of the convention would show


def test_labels_match_the_surfaces_each_ray_meets_first(room):
    for yaw, pitch, p in POSES:
        R_wc, p_wc = look(yaw, pitch), np.array(p)
        labels = label_frame(room, K, R_wc, p_wc, SIZE)
        cast, _, _ = room.cast(p_wc, pixel_rays(R_wc, K, SIZE, 0.5))
        assert (labels >= 0).all()
        assert (labels.reshape(-1) == cast).mean() > 0.9995
        assert np.isin(np.unique(labels), np.flatnonzero(room.kinds == SOLID)).any()  # furniture in view


NEAR_WALL = [
    ("along the wall", look(-5.0, -5.0), np.array([3.97, 0.0, 1.5])),
    ("into the corner", look(-45.0, 10.0), np.array([3.95, 3.45, 2.75])),
    ("down at the floor", look(180.0, -89.0), np.array([0.0, 0.0, 0.04])),
]


@pytest.mark.parametrize("name, R_wc, p_wc", NEAR_WALL, ids=[n for n, *_ in NEAR_WALL])
def test_near_surfaces_render_without_mirrored_geometry(room, name, R_wc, p_wc):
    # The walls behind the camera map into the image through the inverse homography; only the
    # near-plane clip keeps them out. In a closed room every ray meets exactly one first surface.
    labels = label_frame(room, K, R_wc, p_wc, SIZE)
    cast, _, _ = room.cast(p_wc, pixel_rays(R_wc, K, SIZE, 0.5))
    assert (cast >= 0).all()
    assert (labels >= 0).all()
    assert (labels.reshape(-1) == cast).mean() > 0.9995
    right, _ = colour_errors(room, R_wc, p_wc)
    assert right.max() <= 8


def test_mip_levels_bring_the_picture_closer_to_a_supersampled_one(room):
    # Texels smaller than a pixel alias unless prefiltered. The truth: 4x4 supersampling of the
    # level-0 textures, which under the pixel-centre rule averages exactly each pixel's square.
    level0 = Room(room.seed, room.textured, room.size,
                  tuple(dataclasses.replace(s, mips=s.mips[:1]) for s in room.surfaces), room.boxes)
    fine_K, fine_size = np.diag([4.0, 4.0, 1.0]) @ K, (SIZE[0] * 4, SIZE[1] * 4)
    for yaw, pitch, p in POSES:
        R_wc, p_wc = look(yaw, pitch), np.array(p)
        fine = render_frame(level0, fine_K, R_wc, p_wc, fine_size)
        truth = cv2.resize(fine, SIZE, interpolation=cv2.INTER_AREA).astype(float)
        prefiltered = np.abs(render_frame(room, K, R_wc, p_wc, SIZE) - truth).mean()
        raw = np.abs(render_frame(level0, K, R_wc, p_wc, SIZE) - truth).mean()
        assert prefiltered < 0.85 * raw and prefiltered < 4.0


def test_same_seed_and_pose_render_identically():
    R_wc, p_wc = look(30, -20), np.array([0.3, -0.2, 1.6])
    first = render_frame(Room.generate(5), K, R_wc, p_wc, SIZE)
    again = render_frame(Room.generate(5), K, R_wc, p_wc, SIZE)
    other = render_frame(Room.generate(6), K, R_wc, p_wc, SIZE)
    assert np.array_equal(first, again)
    assert np.abs(first.astype(int) - other).mean() > 20


def test_room_layout_leaves_the_performer_room(room):
    assert len(room.boxes) >= 12
    assert [s.name for s in room.surfaces[:6]] == ["floor", "ceiling", "wall+y", "wall-y", "wall+x", "wall-x"]
    for box in room.boxes:
        assert (box.lo[:2] >= -room.size[:2] / 2).all() and (box.hi[:2] <= room.size[:2] / 2).all()
        assert 0 <= box.lo[2] < box.hi[2] <= room.size[2]
        assert (box.lo[:2] >= FREE_HALF_M).any() or (box.hi[:2] <= -FREE_HALF_M).any()
    assert room.texture_bytes < 300e6


def test_flat_room_gives_the_feature_detector_nothing():
    R_wc, p_wc = look(10, -20), np.array([0.0, 0.0, 1.6])
    sift = cv2.SIFT_create()
    textured = sift.detect(render_frame(Room.generate(2), K, R_wc, p_wc, SIZE), None)
    flat_room = Room.generate(2, textured=False)
    flat = sift.detect(render_frame(flat_room, K, R_wc, p_wc, SIZE), None)
    assert [b.lo.tolist() for b in flat_room.boxes] == [b.lo.tolist() for b in Room.generate(2).boxes]
    # A room textured like a real one holds a hundred or two features in a view (confetti: 300+);
    # untextured, only the furniture's outlines are left (141 and 63 measured).
    assert len(textured) > 100 and len(flat) < len(textured) / 2


def capsule_rays(capsule: Capsule, R_wc: np.ndarray, p_wc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Which pixel rays pass within the capsule's radius of its axis, and how far along the ray
    they pass closest, by dense sampling of the axis: an answer independent of the renderer's."""
    rays = pixel_rays(R_wc, K, SIZE, 0.5)
    rays /= np.linalg.norm(rays, axis=1, keepdims=True)
    points = capsule.a - p_wc + np.linspace(0, 1, 600)[:, None] * (capsule.b - capsule.a)
    along = np.clip(rays @ points.T, 0, None)  # (pixels, samples)
    gap = np.sqrt(np.maximum((points**2).sum(1) - along**2, 0))
    nearest = gap.argmin(axis=1)
    rows = np.arange(len(rays))
    covered = gap[rows, nearest] <= capsule.radius
    return covered.reshape(SIZE[::-1]), along[rows, nearest].reshape(SIZE[::-1])


def test_an_arm_occludes_exactly_the_pixels_it_covers(room):
    R_wc, p_wc = look(0, -30), np.array([0.2, 0.0, 1.6])
    arm = Capsule(p_wc + R_wc @ [0.05, 0.12, 0.3], p_wc + R_wc @ [0.2, 0.02, 0.55], 0.04)
    bare = render_frame(room, K, R_wc, p_wc, SIZE)
    dressed = render_frame(room, K, R_wc, p_wc, SIZE, arms=[arm])
    changed = (bare != dressed).any(axis=2)
    covered, _ = capsule_rays(arm, R_wc, p_wc)
    assert covered.sum() > 1000
    edge = maximum_filter(covered, 3) != minimum_filter(covered, 3)
    assert not (changed != covered)[~edge].any()
    assert (changed == covered).mean() > 0.999
    shade = dressed[covered].astype(float)
    assert (shade[:, 2] > shade[:, 0]).mean() > 0.95  # skin: more red than blue, lit and shaded


def test_furniture_in_front_hides_an_arm_behind_it(room):
    box = max(room.boxes, key=lambda b: (b.hi - b.lo).prod())
    centre = (box.lo + box.hi) / 2
    p_wc = np.array([np.clip(centre[0], -1.5, 1.5), np.clip(centre[1], -1.5, 1.5), 1.6])
    to_box = centre - p_wc
    R_wc = look(np.degrees(np.arctan2(-to_box[0], to_box[1])),
                np.degrees(np.arctan2(to_box[2], np.linalg.norm(to_box[:2]))))
    # A bar through the box, longer than the box, so that it pokes out on both sides.
    across = R_wc[:, 0] * np.linalg.norm(box.hi - box.lo)
    arm = Capsule(centre - across, centre + across, 0.05)
    bare = render_frame(room, K, R_wc, p_wc, SIZE)
    changed = (bare != render_frame(room, K, R_wc, p_wc, SIZE, arms=[arm])).any(axis=2)
    covered, arm_range = capsule_rays(arm, R_wc, p_wc)
    rays = pixel_rays(R_wc, K, SIZE, 0.5)
    _, room_range, _ = room.cast(p_wc, rays / np.linalg.norm(rays, axis=1, keepdims=True))
    room_range = room_range.reshape(SIZE[::-1])
    hidden = covered & (room_range < arm_range - arm.radius - 0.02)
    shown = covered & (room_range > arm_range + arm.radius + 0.02)
    assert hidden.sum() > 300 and shown.sum() > 300
    assert not changed[hidden].any()
    assert changed[shown].all()


def test_video_holds_every_frame_and_appears_whole(room, tmp_path):
    size = (160, 96)
    k = intrinsics(size, 90.0)
    poses = [look(yaw, -15) for yaw in np.linspace(0, 30, 9)]
    centres = [np.array([0.0, 0.0, 1.6])] * len(poses)
    seen = []
    out = tmp_path / "head.mp4"
    assert render_video(room, k, poses, centres, size, out, fps=30, progress=lambda f, m: seen.append(f)) == 9
    assert seen == pytest.approx([i / 9 for i in range(1, 10)])
    capture = cv2.VideoCapture(str(out))
    frames = []
    ok, frame = capture.read()
    while ok:
        frames.append(frame)
        ok, frame = capture.read()
    capture.release()
    assert len(frames) == 9 and frames[0].shape == (96, 160, 3)
    first = render_frame(room, k, poses[0], centres[0], size)
    assert cv2.PSNR(first, frames[0]) > 18
    assert sorted(p.name for p in tmp_path.iterdir()) == ["head.mp4"]


def test_cancelled_video_leaves_nothing(room, tmp_path):
    def cancel(fraction, message):
        if fraction >= 0.5:
            raise KeyboardInterrupt

    out = tmp_path / "head.mp4"
    with pytest.raises(KeyboardInterrupt):
        render_video(room, K, [look(0, 0)] * 6, [np.array([0, 0, 1.6])] * 6, SIZE, out, progress=cancel)
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ValueError):
        render_video(room, K, [look(0, 0)] * 2, [np.zeros(3)], SIZE, out)
    (tmp_path / "a_file").write_text("")
    with pytest.raises(OutputError):
        render_video(room, K, [look(0, 0)], [np.zeros(3)], SIZE, tmp_path / "a_file" / "head.mp4")


def similarity(source: np.ndarray, target: np.ndarray):
    """Scale, rotation and shift best mapping ``source`` points onto ``target`` (Umeyama)."""
    mu_s, mu_t = source.mean(axis=0), target.mean(axis=0)
    a, b = source - mu_s, target - mu_t
    u, d, vt = np.linalg.svd(b.T @ a / len(a))
    sign = np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt))])
    rotation = u @ sign @ vt
    scale = np.trace(np.diag(d) @ sign) / a.var(axis=0).sum()
    return scale, Rotation.from_matrix(rotation), mu_t - scale * rotation @ mu_s


def test_pycolmap_recovers_the_head_motion(room, tmp_path):
    size = (640, 360)
    k = intrinsics(size, 90.0)
    s = np.linspace(0.0, 1.0, 24)
    centres = np.stack([-0.5 + s, 0.15 * np.sin(np.pi * s), 1.6 + 0.05 * np.sin(2 * np.pi * s)], axis=1)
    rotations = [look(yaw, -12.0) for yaw in 10.0 - 20.0 * s]
    images = tmp_path / "images"
    images.mkdir()
    for i, (R_wc, p_wc) in enumerate(zip(rotations, centres, strict=True)):
        cv2.imwrite(str(images / f"{i:03d}.png"), render_frame(room, k, R_wc, p_wc, size))

    database = tmp_path / "database.db"
    pycolmap.set_random_seed(0)  # RANSAC's draws: unseeded, the error wandered 1.6-2.8 cm between runs
    reader = pycolmap.ImageReaderOptions(camera_model="PINHOLE",
                                         camera_params=",".join(str(v) for v in k[[0, 1, 0, 1], [0, 1, 2, 2]]))
    extraction = pycolmap.FeatureExtractionOptions()
    extraction.sift.max_num_features = 2048
    extraction.sift.first_octave = 0
    extraction.num_threads = 1
    pycolmap.extract_features(database, images, camera_mode=pycolmap.CameraMode.SINGLE, reader_options=reader,
                              extraction_options=extraction, device=pycolmap.Device.cpu)
    matching = pycolmap.FeatureMatchingOptions()
    matching.num_threads = 1
    pycolmap.match_sequential(database, pairing_options=pycolmap.SequentialPairingOptions(overlap=8),
                              matching_options=matching, device=pycolmap.Device.cpu)
    options = pycolmap.IncrementalPipelineOptions()
    options.num_threads = 1  # with the seed and one thread at each step, the same model every run
    options.ba_refine_focal_length = False
    options.ba_refine_principal_point = False
    options.ba_refine_extra_params = False
    models = pycolmap.incremental_mapping(database, images, tmp_path, options=options)
    model = max(models.values(), key=lambda m: m.num_reg_images())
    assert model.num_reg_images() == 24

    solved = sorted(model.images.values(), key=lambda im: im.name)
    R_wc_solved = [im.cam_from_world().rotation.matrix().T for im in solved]
    centres_solved = np.array([im.projection_center() for im in solved])
    scale, rotation, shift = similarity(centres_solved, centres)
    position_err = np.linalg.norm(scale * rotation.apply(centres_solved) + shift - centres, axis=1)
    # Orientation error after the one rotation that best aligns the two gauges' orientations.
    gauge = Rotation.from_matrix([R @ Rs.T for R, Rs in zip(rotations, R_wc_solved, strict=True)]).mean()
    rotation_err = np.degrees([(Rotation.from_matrix(R).inv() * gauge * Rotation.from_matrix(Rs)).magnitude()
                               for R, Rs in zip(rotations, R_wc_solved, strict=True)])
    print(f"pycolmap: median position error {np.median(position_err) * 100:.2f} cm, "
          f"median rotation error {np.median(rotation_err):.3f} deg")
    assert np.median(position_err) < 0.02
    assert np.median(rotation_err) < 0.5
