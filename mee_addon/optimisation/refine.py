"""F_opt: Adam on the manifold's latents until the wrists meet the keypoints' rays.

The take is cut into 80-frame windows, half overlapping. A window with cues is encoded, and
its latent moved; the motion is the estimate plus what the decoder's output moved by,
``estimate + decode(z) - decode(z0)``, so the autoencoder's own reconstruction error never
reaches the result and a window left alone is the estimate exactly. The loss of a window:

- reprojection: the angle between each wrist's direction from the camera and its keypoint's
  ray, in pixels at the lens's focal length, under a Cauchy loss of scale ``robust_px`` (a
  false detection pulls little), weighted by confidence (user markers ``USER_WEIGHT`` more);
- contact: foot joints' speed where F_est saw the foot planted (no skating);
- closeness: joints' mean distance from the estimate, which fits the watches; the head's
  distance from it on its own, heavier, since the camera measured where the head is;
- third person (φ_T, when another camera's pose estimate is given): each joint's position
  relative to the pelvis against that camera's, under a Cauchy loss of ``third_person_m``;
- regulariser: the latent's squared distance from where it started.

Windows are blended with the estimate's weights sin^2 (they sum to one at every frame), so no
seam shows where an optimised stretch meets one left alone, and the blended change is smoothed
over a few frames: the decoder's output, moved far from where it started, jitters from frame to
frame by more than the motion does (on a take whose hands are held in view, the body's jitter
seven times the truth's), and none of that is what the keypoints asked for. A window whose reprojection got
worse, whose motion went non-finite or moved a joint more than ``max_change_m`` stays at the
estimate and is reported.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np
import torch
from scipy.ndimage import gaussian_filter1d

from .. import rotations_torch as rt
from ..estimation.infer import window_starts, window_weights
from ..estimation.kinematics import forward_kinematics
from ..motion import Motion
from ..rotations import axis_angle_to_quat, quat_multiply, quat_to_matrix
from ..skeleton import SMPL_JOINTS, WRISTS
from .cues import WristCues
from .manifold import BODY_PARENTS, MotionManifold, to_windows, to_world
from .third_person import ThirdPersonCues

BODY = len(BODY_PARENTS)
HANDS = [SMPL_JOINTS.index("left_hand"), SMPL_JOINTS.index("right_hand")]
HEAD = SMPL_JOINTS.index("head")
FEET = [SMPL_JOINTS.index(n) for n in ("left_ankle", "right_ankle", "left_foot", "right_foot")]


@dataclass(frozen=True)
class RefineSettings:
    steps: int = 150
    #: The paper's 7e-4 suits its latent's scale; this manifold's latents need 40x larger steps
    #: to reach a wrist 40 cm off within the steps (tuned on validation takes).
    lr: float = 0.03
    reprojection: float = 0.8
    contact: float = 5.0
    closeness: float = 1.0
    #: The head stays where the camera measured it (the estimate follows the head exactly).
    head: float = 10.0
    regulariser: float = 0.1
    #: Cauchy scale as an angle (radians): about 10 pixels at a 640-pixel-wide Wide lens's focal length.
    robust_rad: float = 0.035
    #: The scale starts this many times wider and narrows to ``robust_rad`` over the steps
    #: (graduated non-convexity): a wrist hundreds of pixels off still feels its keypoint.
    robust_start: float = 10.0
    #: Weight of the third-person cues (φ_T), and their Cauchy scale (metres).
    third_person: float = 5.0
    third_person_m: float = 0.05
    #: The change is smoothed over time by a Gaussian of this many frames (standard deviation): what
    #: the decoder's output moved by jitters from frame to frame wherever the latent moved far. On
    #: five validation takes with hands in view the body's jitter was 155 m/s³ unsmoothed, 30.9 at
    #: 1 frame, 22.9 at 2 and 22.6 at 3 (the truth's 25.4, the estimate's 23.3), the wrists where seen
    #: 7.99 / 7.98 / 7.98 / 7.99 cm (docs/f-opt.md).
    change_smooth_frames: float = 2.0
    min_cue_frames: int = 5
    max_change_m: float = 1.5

    def to_json(self) -> dict:
        return asdict(self)


@dataclass
class RefineResult:
    """What F_opt moved each frame by: the root (T, 3, metres) and each body joint's local
    rotation, left-multiplied (T, 22, 3, axis-angle); zero where it left the estimate alone."""

    root: np.ndarray
    rotation: np.ndarray
    summary: dict

    def applied(self, motion: Motion) -> Motion:
        quats = motion.local_rotations.copy()
        quats[:, :BODY] = quat_multiply(axis_angle_to_quat(self.rotation), quats[:, :BODY])
        return Motion(motion.skeleton, motion.fps, motion.root_translation + self.root, quats)


def _third_person_loss(pos: torch.Tensor, relative: torch.Tensor, weight: torch.Tensor, scale_m: float) -> torch.Tensor:
    """Cauchy loss of pelvis-relative joints against the other camera's, per window (B,)."""
    distance = ((pos - pos[:, :, :1]) - relative).norm(dim=-1) / scale_m
    return (torch.log1p(distance**2) * weight).sum((1, 2)) / weight.sum((1, 2)).clamp_min(1e-6)


def _window_losses(pos: torch.Tensor, points: torch.Tensor, est_pos: torch.Tensor, z: torch.Tensor, z0: torch.Tensor,
                   rays: torch.Tensor, weight: torch.Tensor, R_wc: torch.Tensor, p_wc: torch.Tensor, planted: torch.Tensor,
                   fps: float, robust_rad: float) -> dict[str, torch.Tensor]:
    """Each loss per window (B,); ``points`` (B, W, 4, 3) are the cues' points (``cues.POINTS``)."""
    cam = ((points - p_wc[:, :, None])[..., None, :] @ R_wc[:, :, None]).squeeze(-2)  # R^T (p - c)
    direction = cam / cam.norm(dim=-1, keepdim=True).clamp_min(1e-6)
    r = (direction - rays).norm(dim=-1) / robust_rad
    reprojection = (torch.log1p(r**2) * weight).sum((1, 2)) / weight.sum((1, 2)).clamp_min(1e-6)
    speed = (pos[:, 1:, FEET] - pos[:, :-1, FEET]).norm(dim=-1) * fps
    contact = (speed * planted[:, 1:]).sum((1, 2)) / planted[:, 1:].sum((1, 2)).clamp_min(1.0)
    closeness = (pos - est_pos).norm(dim=-1).mean((1, 2))
    head = (pos[:, :, HEAD] - est_pos[:, :, HEAD]).norm(dim=-1).mean(1)
    regulariser = ((z - z0) ** 2).mean((1, 2))
    return {"reprojection": reprojection, "contact": contact, "closeness": closeness, "head": head, "regulariser": regulariser}


def refine_motion(model: MotionManifold, motion: Motion, contact_prob: np.ndarray, cues: WristCues,
                  settings: RefineSettings | None = None,
                  report: Callable[[float, str], None] = lambda *_: None, third: ThirdPersonCues | None = None) -> RefineResult:
    """How to move ``motion`` (the estimate, on the manifold's 30 fps clock) where ``cues`` (the
    head camera's keypoints) or ``third`` (another camera's 3D joints) have weight."""
    settings = settings or RefineSettings()
    frames, window = motion.num_frames, model.cfg.window
    starts = window_starts(frames, window, 2)
    index = np.clip(starts[:, None] + np.arange(window), 0, frames - 1)
    inside = (starts[:, None] + np.arange(window) >= 0) & (starts[:, None] + np.arange(window) < frames)
    with_cue = cues.frames_with_cue | (third.frames_with_cue if third is not None else False)
    cue_frames = with_cue[index] & inside
    chosen = np.flatnonzero(cue_frames.sum(1) >= settings.min_cue_frames)
    summary: dict = {"windows": len(starts), "windows_with_cues": len(chosen), "settings": settings.to_json()}
    if not len(chosen):
        summary.update(diverged_windows=[], steps=0)
        return RefineResult(np.zeros((frames, 3)), np.zeros((frames, BODY, 3)), summary)
    idx = index[chosen]
    f32 = torch.float32
    offsets = torch.tensor(motion.skeleton.offsets[:BODY], dtype=f32).expand(len(chosen), BODY, 3)
    local = torch.tensor(quat_to_matrix(motion.local_rotations[:, :BODY]), dtype=f32)[idx]
    root = torch.tensor(motion.root_translation, dtype=f32)[idx]
    planted = torch.tensor(np.repeat(contact_prob > 0.5, 2, axis=1), dtype=f32)[idx]
    rays, weight = torch.tensor(cues.rays, dtype=f32)[idx], torch.tensor(cues.weight, dtype=f32)[idx]
    frames_in = torch.tensor(inside[chosen])[..., None]  # (B, W, 1): window frames within the take
    weight = weight * frames_in
    R_wc, p_wc = torch.tensor(cues.R_wc, dtype=f32)[idx], torch.tensor(cues.p_wc, dtype=f32)[idx]
    if third is not None:
        third_rel = torch.tensor(third.relative, dtype=f32)[idx]
        third_weight = torch.tensor(third.weight, dtype=f32)[idx] * frames_in
    with torch.no_grad():
        windows, frame = to_windows(root, local, planted[..., :2].clone())
        z0 = model.encode(windows)
        root0, rot0 = to_world(model.decode(z0), frame)
        est_pos, est_glob = forward_kinematics(BODY_PARENTS, offsets[:, None], root, local)

    hand_offsets = torch.tensor(motion.skeleton.offsets[HANDS], dtype=f32)  # (2, 3), from each wrist

    def cue_points(pos: torch.Tensor, glob: torch.Tensor) -> torch.Tensor:
        """Wrists and hand centres (B, W, 4, 3): a centre halfway from the wrist to the hand joint."""
        centres = pos[:, :, list(WRISTS)] + 0.5 * (glob[:, :, list(WRISTS)] @ hand_offsets[..., None])[..., 0]
        return torch.cat([pos[:, :, list(WRISTS)], centres], dim=2)

    def compose(z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        root_d, rot_d = to_world(model.decode(z), frame)
        new_root = root + root_d - root0
        new_rot = rot_d @ rot0.transpose(-1, -2) @ local
        pos, glob = forward_kinematics(BODY_PARENTS, offsets[:, None], new_root, new_rot)
        return new_root, new_rot, pos, cue_points(pos, glob)

    def losses(z: torch.Tensor, pos: torch.Tensor, points: torch.Tensor, widen: float = 1.0) -> dict[str, torch.Tensor]:
        parts = _window_losses(pos, points, est_pos, z, z0, rays, weight, R_wc, p_wc, planted, motion.fps, settings.robust_rad * widen)
        parts["third_person"] = (_third_person_loss(pos, third_rel, third_weight, settings.third_person_m * widen)
                                 if third is not None else torch.zeros_like(parts["reprojection"]))
        return parts

    with torch.no_grad():
        start_losses = losses(z0, est_pos, cue_points(est_pos, est_glob))
    z = z0.clone().requires_grad_(True)
    opt = torch.optim.Adam([z], lr=settings.lr)
    terms = ("reprojection", "third_person", "contact", "closeness", "head", "regulariser")
    for step in range(settings.steps):
        _, _, pos, points = compose(z)
        parts = losses(z, pos, points, settings.robust_start ** (1.0 - step / max(settings.steps - 1, 1)))
        total = sum(getattr(settings, k) * parts[k] for k in terms).sum()
        opt.zero_grad(set_to_none=True)
        total.backward()
        opt.step()
        if step % 25 == 0:
            report(step / settings.steps, f"optimising {len(chosen)} windows: step {step} of {settings.steps}")
    with torch.no_grad():
        new_root, new_rot, pos, points = compose(z)
        end_losses = losses(z, pos, points)
    change = torch.where(frames_in, (pos - est_pos).norm(dim=-1), 0.0).amax((1, 2))
    fit_start = start_losses["reprojection"] + start_losses["third_person"]
    worse = end_losses["reprojection"] + end_losses["third_person"] > 1.05 * fit_start + 1e-3  # a window already met may wobble
    bad = ~torch.isfinite(pos).all(-1).all(-1).all(-1) | worse | (change > settings.max_change_m)
    delta_root = torch.where(bad[:, None, None], 0.0, new_root - root).double().numpy()
    delta_rot = rt.matrix_to_axis_angle(new_rot @ local.transpose(-1, -2))
    delta_rot = torch.where(bad[:, None, None, None], 0.0, delta_rot).double().numpy()
    root_change, rotation_change = _blend(frames, starts[chosen], delta_root, delta_rot, window)
    if settings.change_smooth_frames > 0:
        root_change, rotation_change = (gaussian_filter1d(a, settings.change_smooth_frames, axis=0, mode="nearest")
                                        for a in (root_change, rotation_change))
    summary.update(
        steps=settings.steps, diverged_windows=[int(starts[chosen][k]) for k in np.flatnonzero(bad.numpy())],
        reprojection_px_start=_median_px(start_losses["reprojection"], settings, cues.focal_px),
        reprojection_px_end=_median_px(end_losses["reprojection"], settings, cues.focal_px),
        max_joint_change_m=round(float(change.max()), 4))
    return RefineResult(root_change, rotation_change, summary)


def _median_px(loss: torch.Tensor, s: RefineSettings, focal: float) -> float:
    """The Cauchy loss's median over windows turned back into the residual (pixels) that gives it."""
    return round(float(s.robust_rad * focal * torch.sqrt(torch.expm1(loss.median()))), 2)


def _blend(frames: int, starts: np.ndarray, delta_root: np.ndarray, delta_rot: np.ndarray,
           window: int) -> tuple[np.ndarray, np.ndarray]:
    """Each optimised window's change weighted sin^2 over the window, summed per frame."""
    w = window_weights(window)
    acc_root, acc_rot = np.zeros((frames, 3)), np.zeros((frames, BODY, 3))
    for start, d_root, d_rot in zip(starts, delta_root, delta_rot, strict=True):
        k = np.arange(window)
        keep = (start + k >= 0) & (start + k < frames)
        acc_root[start + k[keep]] += w[keep, None] * d_root[keep]
        acc_rot[start + k[keep]] += w[keep, None, None] * d_rot[keep]
    return acc_root, acc_rot
