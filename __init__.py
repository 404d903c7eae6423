"""MEE Mocap: full-body animation from two smartwatches and a head-mounted camera.

The Blender extension's entry point. It registers the operators, the sidebar panel and the
``mee`` command (``blender -b --command mee ...``), which runs the same command line as
``python -m mee_addon`` inside Blender.
"""

import bpy

from . import operators, panels, preferences
from .operators import torch_location

_cli_handle = None


def _run_cli(argv: list[str]) -> int:
    from .mee_addon.cli import main

    return main(argv)


def register() -> None:
    global _cli_handle
    torch_location.use_installed()
    torch_location.use_skipped_wheels()
    preferences.register()
    operators.register()
    panels.register()
    _cli_handle = bpy.utils.register_cli_command("mee", _run_cli)


def unregister() -> None:
    global _cli_handle
    if _cli_handle is not None:
        bpy.utils.unregister_cli_command(_cli_handle)
        _cli_handle = None
    panels.unregister()
    operators.unregister()
    preferences.unregister()
