"""Shared paths and clips for the tests."""

from __future__ import annotations

from pathlib import Path

import pytest

from mee_addon.bvh import read_bvh

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
BANDAI_DIR = Path(__file__).resolve().parent / "data" / "bandai"
DEMO_BVH = ROOT / "mee_addon" / "data" / "dataset-2_walk-turn-left_youthful_001.bvh"
BANDAI_CLIPS = [DEMO_BVH, *sorted(BANDAI_DIR.glob("*.bvh"))]


@pytest.fixture(scope="session")
def demo_clip():
    return read_bvh(DEMO_BVH)


@pytest.fixture(scope="session")
def blender():
    """The extension's Blender layer, loaded from this checkout into the bpy module."""
    from mee_addon.extension import blender_layer

    return blender_layer
