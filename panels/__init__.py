"""Sidebar UI: View3D > Sidebar > MEE."""

import bpy

from .main_panel import MEE_PT_main
from .take_panel import MEE_PT_take

CLASSES = (MEE_PT_main, MEE_PT_take)


def register() -> None:
    for cls in CLASSES:
        bpy.utils.register_class(cls)


def unregister() -> None:
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
