"""``optimise``: F_opt, the estimate refined in the motion manifold to meet the hand keypoints.

Reads ``motion_est.npz`` and ``contacts_est.npz`` (the estimate stage), ``keypoints.json`` (the
keypoints stage, with the animator's corrections as source ``user``) and the camera
(``camera.npz``, ``calibration.json``), and ``third_person.npz`` when another camera's pose
estimator watched the take (``optimisation.third_person``). Writes ``motion_opt.npz`` beside the estimate, which
stays as it was; windows without keypoints keep the estimate exactly. A take at another frame
rate than 30 fps is optimised on a 30 fps clock (``optimisation.model_clock``).
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..keypoints.head_view import read_head_view
from ..keypoints.schema import read_keypoints
from ..motion_io import load_motion, save_motion
from .stage import StageRun


def run(run: StageRun) -> dict:
    run.report(0.0, "reading the estimate, the keypoints and the camera")
    from ..optimisation.cues import wrist_cues  # torch: imported only when the stage runs
    from ..optimisation.manifold_checkpoint import load_manifold
    from ..optimisation.model_clock import refine_at_any_rate

    motion = load_motion(run.take.path("motion_est.npz"))
    contacts_path = run.take.path("contacts_est.npz")
    try:
        with np.load(contacts_path) as data:
            contact_prob = np.asarray(data["contact_prob"], dtype=np.float64)
    except (OSError, KeyError, ValueError) as exc:
        raise InputError(contacts_path, f"is not readable ({exc})", "Run the estimate stage again") from exc
    if contact_prob.shape != (motion.num_frames, 2):
        raise InputError(contacts_path, f"has contacts for {len(contact_prob)} frames, the motion {motion.num_frames}",
                         "Run the estimate stage again")
    keypoints = read_keypoints(run.take.path("keypoints.json"))
    cues = wrist_cues(keypoints, read_head_view(run.folder), motion.num_frames)
    third = None
    if run.take.has("third_person.npz"):
        from ..optimisation.third_person import read_third_person

        # The user's file, not an artefact of a stage: noted as read, like the video.
        third = read_third_person(run.use(run.take.path("third_person.npz")), motion.num_frames, motion.fps,
                                  motion.joint_positions())
    model, info = load_manifold()
    result = refine_at_any_rate(model, motion, contact_prob, cues, report=lambda f, m: run.report(0.05 + 0.9 * f, m),
                                third=third)
    if result.summary["diverged_windows"]:
        run.warn(f"{len(result.summary['diverged_windows'])} window(s) did not converge and keep the estimate "
                 f"(first frames {result.summary['diverged_windows'][:5]}); check the keypoints there")
    save_motion(run.output("motion_opt.npz"), result.applied(motion))
    return {"frames": motion.num_frames, "cue_frames": int(cues.frames_with_cue.sum()),
            "third_person_frames": 0 if third is None else int(third.frames_with_cue.sum()), **result.summary,
            "manifold_val_mpjpe_cm": info.get("best_val_mpjpe_cm")}
