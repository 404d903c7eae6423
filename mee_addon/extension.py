"""Reaching the extension's Blender layer (``bl_scene``) from the engine's command line.

The engine itself never imports bpy. Only the ``export`` and keyframe ``bench`` commands
need Blender data, and they get it through here: inside Blender the layer is a sibling
package of the engine (``bl_ext.<repo>.<id>.bl_scene``); from a checkout, the repository
root is loaded as a package so the layer's relative imports resolve. Neither path edits
``sys.path``, which extensions must not do.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys
from pathlib import Path
from types import ModuleType

from .errors import OutputError

CHECKOUT_PACKAGE = "mee_blender"


class _EngineAlias(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Makes ``mee_blender.mee_addon.*`` the very modules already loaded as ``mee_addon.*``.

    Without it the layer's relative imports would load a second copy of the engine, whose
    exceptions and types the first copy would not recognise.
    """

    def __init__(self, alias: str, engine: str) -> None:
        self.alias, self.engine = alias, engine

    def find_spec(self, fullname, path=None, target=None):
        if fullname == self.alias or fullname.startswith(self.alias + "."):
            return importlib.util.spec_from_loader(fullname, self)
        return None

    def create_module(self, spec):
        return importlib.import_module(self.engine + spec.name[len(self.alias) :])

    def exec_module(self, module) -> None:
        """Already executed under its engine name."""


def _load_checkout_package() -> None:
    engine = __package__ or "mee_addon"
    sys.meta_path.insert(0, _EngineAlias(f"{CHECKOUT_PACKAGE}.mee_addon", engine))
    root = Path(__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location(CHECKOUT_PACKAGE, root / "__init__.py", submodule_search_locations=[str(root)])
    package = importlib.util.module_from_spec(spec)
    sys.modules[CHECKOUT_PACKAGE] = package
    spec.loader.exec_module(package)


def blender_layer(module: str) -> ModuleType:
    """The module ``bl_scene.<module>`` of this extension, with bpy loaded."""
    if importlib.util.find_spec("bpy") is None:
        raise OutputError(
            "this command needs Blender: run it as 'blender -b --command mee ...' or in the project's"
            " environment (make setup installs the bpy module)"
        )
    parent = (__package__ or "").rpartition(".")[0]
    if parent:
        return importlib.import_module(f"{parent}.bl_scene.{module}")
    if CHECKOUT_PACKAGE not in sys.modules:
        _load_checkout_package()
    return importlib.import_module(f"{CHECKOUT_PACKAGE}.bl_scene.{module}")
