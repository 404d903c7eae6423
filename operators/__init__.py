"""Operators: thin wrappers that call the engine and write its results into Blender data."""

import bpy

from .export_performer import MEE_OT_export_performer
from .import_bvh import MEE_OT_import_bvh
from .import_take import MEE_OT_cancel_job, MEE_OT_import_take

CLASSES = (MEE_OT_import_bvh, MEE_OT_export_performer, MEE_OT_import_take, MEE_OT_cancel_job)

register, unregister = bpy.utils.register_classes_factory(CLASSES)
