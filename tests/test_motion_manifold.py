"""The motion manifold shipped with the extension: small, documented, and it reproduces motion
it never saw; windows in their own frame and back are exact."""

from pathlib import Path

import numpy as np
import torch
from safetensors import safe_open

from mee_addon.bvh import read_bvh
from mee_addon.estimation.dataset import contact_labels, is_validation
from mee_addon.optimisation.manifold import WINDOW, Windows, to_windows, to_world
from mee_addon.optimisation.manifold_checkpoint import DEFAULT_MANIFOLD, load_manifold
from mee_addon.retarget import retarget
from mee_addon.rotations import quat_to_matrix

DATA = Path(__file__).parent / "data" / "bandai"
UNSEEN = DATA / "dataset-2_walk-turn-left_active_005.bvh"


def _windows(path: Path, count: int = 4):
    motion = retarget(read_bvh(path))
    starts = np.linspace(0, motion.num_frames - WINDOW, count).astype(int)
    idx = starts[:, None] + np.arange(WINDOW)
    root = torch.tensor(motion.root_translation[idx], dtype=torch.float32)
    local = torch.tensor(quat_to_matrix(motion.local_rotations[:, :22])[idx], dtype=torch.float32)
    contacts = torch.tensor(contact_labels(motion.joint_positions(), motion.fps)[idx], dtype=torch.float32)
    offsets = torch.tensor(motion.skeleton.offsets[:22], dtype=torch.float32).expand(count, 22, 3)
    return root, local, contacts, offsets


def test_the_shipped_manifold_is_small_float16_and_carries_its_recipe_and_figures():
    assert DEFAULT_MANIFOLD.stat().st_size < 10 * 2**20
    with safe_open(str(DEFAULT_MANIFOLD), framework="pt") as handle:
        dtypes = {handle.get_tensor(k).dtype for k in handle.keys()}
    assert dtypes == {torch.float16}
    model, info = load_manifold()
    assert next(model.parameters()).dtype == torch.float32
    assert info["recipe"]["steps"] > 0 and info["train_seconds"] < 60 * 60 and info["best_val_mpjpe_cm"] > 0
    assert (DEFAULT_MANIFOLD.parent / "README.md").read_text().count("manifold.safetensors") >= 1


def test_windows_go_into_their_own_frame_and_back_exactly():
    root, local, contacts, _ = _windows(DATA / "dataset-1_walk_happy_002.bvh")
    windows, frame = to_windows(root, local, contacts)
    # The root at the centre frame sits at the frame's origin (only its height is kept).
    assert torch.allclose(windows.root[:, WINDOW // 2, :2], torch.zeros(len(root), 2), atol=1e-5)
    back_root, back_rot = to_world(windows, frame)
    assert torch.allclose(back_root, root, atol=1e-5) and torch.allclose(back_rot, local, atol=1e-5)
    again = Windows.from_channels(windows.channels())
    assert torch.allclose(again.rotations, windows.rotations, atol=1e-5)


def test_the_manifold_reproduces_a_clip_it_never_saw():
    assert is_validation(UNSEEN.name)
    model, _ = load_manifold()
    root, local, contacts, offsets = _windows(UNSEEN)
    windows, _ = to_windows(root, local, contacts)
    with torch.no_grad():
        out = model.decode(model.encode(windows))
    error = (out.positions(offsets) - windows.positions(offsets)).norm(dim=-1).mean()
    # 3.0-3.4 cm on this clip's windows (the validation split's mean: 1.76 cm).
    assert float(error) < 0.045, f"reconstruction error {100 * float(error):.1f} cm"
    assert ((out.contacts > 0.5) == (windows.contacts > 0.5)).float().mean() > 0.9
