"""A short F_est training run on the demo clip: what the checkpoint records and how it infers."""

import json

import numpy as np
import pytest
import torch

from mee_addon.estimation.infer import Estimator
from mee_addon.estimation.inputs import from_motion
from mee_addon.estimation.model import FEst, ModelConfig
from mee_addon.estimation.train import last_checkpoint_path, recipe_with, train


@pytest.fixture(scope="module")
def trained(tmp_path_factory, demo_motion_set) -> tuple:
    clips, _ = demo_motion_set
    out = tmp_path_factory.mktemp("fest") / "fest.safetensors"
    cfg = ModelConfig(width=32, heads=2, layers=1, feedforward=64, dropout=0.2, input_dropout=0.3)
    recipe = recipe_with({"body", "speed"}, steps=4, batch=8, warmup=1, weight_decay=0.02, velocity_weight=1.0,
                         protocol_sessions=2)
    summary = train(clips, {"unseen_styles": clips}, str(out), cfg, recipe, minutes=5.0, log=lambda _: None)
    return out, summary


def test_the_summary_records_the_regularisation_and_the_loss_weights(trained):
    """A rerun from the file's metadata needs the dropout, the weight decay, the velocity weight and the
    protocol sessions it ran with."""
    out, summary = trained
    assert json.loads(summary["config"])["dropout"] == 0.2 and json.loads(summary["config"])["input_dropout"] == 0.3
    assert summary["recipe"]["weight_decay"] == 0.02
    assert summary["loss_weights"]["vel"] == 1.0 and summary["loss_weights"]["pos"] == 5.0
    assert summary["steps_run"] == 4
    assert summary["recipe"]["protocol_sessions"] == 2 and summary["train_clips"] == 3  # the demo clip and two sessions
    assert out.exists() and last_checkpoint_path(out).exists()


def test_a_model_trained_with_dropout_estimates_the_same_motion_twice(trained, demo_motion_set):
    """Dropout regularises training only: the loaded estimator is deterministic."""
    out, _ = trained
    _, motion = demo_motion_set
    estimator = Estimator(out)
    assert estimator.model.cfg.dropout == 0.2 and estimator.model.cfg.input_dropout == 0.3
    inputs = from_motion(motion).slice(0, 80)
    first, second = estimator.estimate(inputs), estimator.estimate(inputs)
    np.testing.assert_array_equal(first.rotations, second.rotations)
    np.testing.assert_array_equal(first.root, second.root)


def test_checkpoints_made_before_dropout_load_without_it():
    """The shipped weights' config has no dropout field: it reads as none."""
    cfg = ModelConfig.from_json(json.dumps({"window": 40, "width": 128, "heads": 4, "layers": 3, "feedforward": 256,
                                            "dual": True, "two_stage": True}))
    assert cfg.dropout == 0.0 and cfg.input_dropout == 0.0


def test_input_dropout_hides_its_share_of_the_inputs_while_training_and_none_at_inference():
    """Each frame's each feature is hidden on its own, as its training mean (0 once standardised)."""
    cfg = ModelConfig(width=32, heads=2, layers=1, feedforward=64, input_dropout=0.25)
    model = FEst(cfg)
    seen: list[torch.Tensor] = []
    model.ee_in.register_forward_pre_hook(lambda _module, args: seen.append(args[0]))
    features = torch.rand(16, cfg.window, cfg.input_dim) + 1.0  # never 0 after the identity standardisation
    model.train()
    model(features)
    hidden = seen[-1] == 0.0
    assert 0.23 < float(hidden.float().mean()) < 0.27
    assert hidden.any(dim=2).float().mean() > 0.99 and not hidden.all(dim=2).any()  # features hidden one by one
    model.eval()
    model(features)
    assert not (seen[-1] == 0.0).any()


@pytest.mark.parametrize("option", ["--input-dropout", "--dropout"])
def test_train_refuses_a_dropout_of_one_or_more_before_reading_the_archive(tmp_path, option):
    import subprocess
    import sys

    out = tmp_path / "fest.safetensors"
    done = subprocess.run([sys.executable, "-m", "mee_addon", "train", "--out", str(out), option, "1.0"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert f"{option}: '1.0' is not a share" in done.stderr and not out.exists()


def test_train_refuses_a_negative_count_of_protocol_sessions_before_reading_the_archive(tmp_path):
    import subprocess
    import sys

    out = tmp_path / "fest.safetensors"
    done = subprocess.run([sys.executable, "-m", "mee_addon", "train", "--out", str(out), "--protocol-sessions", "-2"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert "--protocol-sessions: '-2' is not a count" in done.stderr and not out.exists()


@pytest.mark.parametrize("width", ["130", "0", "wide"])
def test_train_refuses_a_width_the_attention_heads_cannot_share_before_reading_the_archive(tmp_path, width):
    import subprocess
    import sys

    out = tmp_path / "fest.safetensors"
    done = subprocess.run([sys.executable, "-m", "mee_addon", "train", "--out", str(out), "--width", width],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert f"--width: '{width}' is not a width: it must be a positive multiple of 4" in done.stderr and not out.exists()
