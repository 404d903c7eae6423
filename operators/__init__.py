"""Operators: thin wrappers that call the engine and write its results into Blender data."""

import bpy

from .bone_map import MEE_OT_edit_bone_map
from .calibration_overrides import MEE_OT_set_segment, MEE_OT_swap_watches
from .check_engine import MEE_OT_check_engine
from .compare_motion import MEE_OT_use_motion
from .export_performer import MEE_OT_export_performer
from .import_bvh import MEE_OT_import_bvh
from .import_take import MEE_OT_cancel_job, MEE_OT_import_take
from .install_torch import MEE_OT_cancel_torch_install, MEE_OT_install_torch
from .retarget import MEE_OT_retarget
from .run_stage import MEE_OT_run_all, MEE_OT_run_stage
from .take_settings import MEE_OT_take_settings

CLASSES = (
    MEE_OT_import_bvh, MEE_OT_export_performer, MEE_OT_import_take, MEE_OT_cancel_job, MEE_OT_run_stage,
    MEE_OT_set_segment, MEE_OT_swap_watches, MEE_OT_check_engine, MEE_OT_use_motion, MEE_OT_run_all,
    MEE_OT_take_settings, MEE_OT_retarget, MEE_OT_edit_bone_map, MEE_OT_install_torch, MEE_OT_cancel_torch_install,
)

register, unregister = bpy.utils.register_classes_factory(CLASSES)
