"""Sidebar UI: View3D > Sidebar > MEE, the menus, and the keypoint overlay in the viewport."""

import bpy

from . import keypoint_overlay, menus
from .main_panel import MEE_PT_main
from .take_panel import MEE_PT_take

CLASSES = (MEE_PT_main, MEE_PT_take)

_register_classes, _unregister_classes = bpy.utils.register_classes_factory(CLASSES)


def register() -> None:
    _register_classes()
    menus.register()
    keypoint_overlay.register()


def unregister() -> None:
    keypoint_overlay.unregister()
    menus.unregister()
    _unregister_classes()
