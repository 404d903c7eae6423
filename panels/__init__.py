"""Sidebar UI: View3D > Sidebar > MEE."""

import bpy

from .main_panel import MEE_PT_main
from .take_panel import MEE_PT_take

CLASSES = (MEE_PT_main, MEE_PT_take)

register, unregister = bpy.utils.register_classes_factory(CLASSES)
