"""The animator's path through the extension as Blender shows it: every operator in a menu
(where F3 search finds it) with a tooltip, and the steps after the stages, Retarget and
Export, with their states."""

import importlib

import bpy
import pytest
from conftest import DEMO_BVH


def _module(extension, name):
    return importlib.import_module(f"{extension.__name__}.{name}")


def test_every_operator_an_animator_starts_is_in_a_menu_with_a_tooltip(extension):
    menus = _module(extension, "panels.menus")
    operators = _module(extension, "operators")
    idnames = {cls.bl_idname for cls in operators.CLASSES}
    assert set(menus.MOCAP_MENU) | set(menus.NOT_IN_MENUS) == idnames
    for cls in operators.CLASSES:
        group, name = cls.bl_idname.split(".")
        description = getattr(getattr(bpy.ops, group), name).get_rna_type().description
        assert len(description) > 20 and "INTERNAL" not in getattr(cls, "bl_options", set()), cls.bl_idname
    for menu, draw in menus.HOOKS:
        assert draw in getattr(bpy.types, menu)._dyn_ui_initialize(), menu
    assert hasattr(bpy.types, "MEE_MT_mocap")


def test_retarget_and_export_wait_for_motion_then_say_what_was_exported(extension, tmp_path):
    panel = _module(extension, "panels.take_panel")
    bpy.ops.wm.read_homefile(use_empty=True)
    assert [icon for _, icon in panel.delivery_lines(bpy.context.scene)] == ["LOCKED", "LOCKED"]
    bpy.ops.mee.import_bvh(filepath=str(DEMO_BVH))
    (retarget, _), (export, icon) = panel.delivery_lines(bpy.context.scene)
    assert retarget.startswith("Retarget: select your character's armature") and icon == "PLAY"
    assert bpy.ops.mee.export_performer(filepath=str(tmp_path / "walk.fbx"), file_format="fbx", preset="unity") == {"FINISHED"}
    text, icon = panel.delivery_lines(bpy.context.scene)[1]
    assert text.startswith("Export: walk.fbx (Unity, ") and icon == "CHECKMARK"


def test_install_pytorch_waits_for_online_access_unless_the_wheels_are_local(extension, monkeypatch, tmp_path):
    """Blender's online access is off in the bpy module, as a new install's is until the user allows it."""
    install = _module(extension, "operators.install_torch")
    monkeypatch.delenv("MEE_TORCH_INDEX", raising=False)
    assert not bpy.app.online_access and install.needs_online_access()
    with pytest.raises(RuntimeError, match="Allow online access"):
        bpy.ops.mee.install_torch()
    monkeypatch.setenv("MEE_TORCH_INDEX", str(tmp_path))
    assert not install.needs_online_access() and bpy.ops.mee.install_torch.poll()


def test_take_settings_go_into_take_json_and_the_stages_that_read_it_are_out_of_date(extension, short_take, operators_engine,
                                                                                      tmp_path):
    import json
    import shutil

    from mee_addon.stages.status import stage_state
    from mee_addon.take import read_take_spec

    take = tmp_path / "take"
    shutil.copytree(short_take["dir"], take)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    assert bpy.ops.mee.import_take(directory=str(take)) == {"FINISHED"}  # the import stage runs
    assert stage_state(take, "import").state == "done"
    lens = tmp_path / "lens.json"
    lens.write_text(json.dumps({"model": "fisheye", "fx": 290, "fy": 290, "cx": 320, "cy": 180, "dist": [0.05, 0.07, -0.11, 0.05]}))
    assert bpy.ops.mee.take_settings(board_height_m=0.72, lens_file=str(lens)) == {"FINISHED"}
    spec = read_take_spec(take)
    assert spec.board.height_m == 0.72 and spec.camera_intrinsics["model"] == "fisheye"
    assert spec.hand_detector == "skin_colour"  # not passed, so left as the take had it
    assert stage_state(take, "import").state == "out_of_date"
    before = (take / "take.json").read_text()
    broken = tmp_path / "broken.json"
    broken.write_text("{")
    with pytest.raises(RuntimeError, match=r"take.json was left as it was: .*broken\.json.* is not a readable JSON lens"):
        bpy.ops.mee.take_settings(lens_file=str(broken))
    assert (take / "take.json").read_text() == before
    assert bpy.ops.mee.take_settings(lens_source="find") == {"FINISHED"}
    assert read_take_spec(take).camera_intrinsics is None and read_take_spec(take).board.height_m == 0.72
    assert bpy.ops.mee.take_settings(hold_planted_feet=False) == {"FINISHED"}  # a skate: feet that slide on purpose
    assert read_take_spec(take).hold_planted_feet is False and read_take_spec(take).board.height_m == 0.72
    assert bpy.ops.mee.take_settings(readout_ms=18.5) == {"FINISHED"}  # the camera's rolling shutter, known
    assert read_take_spec(take).camera_readout_ms == 18.5 and read_take_spec(take).hold_planted_feet is False
    assert bpy.ops.mee.take_settings(readout_source="read") == {"FINISHED"}
    assert read_take_spec(take).camera_readout_ms is None
