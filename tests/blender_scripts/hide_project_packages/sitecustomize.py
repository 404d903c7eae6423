"""On PYTHONPATH: this Python as a stock Blender sees it. The project environment's capture
packages (scipy, OpenCV, pycolmap, matplotlib and what it imports, torch ...) disappear, while
numpy and the bpy module stay, as Blender ships them; a copy installed anywhere else, such as
the extension's bundled wheels, still imports. The environment's site-packages is swapped on
sys.path for a folder of links to everything in it but those packages, so a lookup finds
nothing rather than failing loudly, exactly as on a stock Blender. Children that inherit
PYTHONPATH hide the same packages.
"""

import atexit
import os
import re
import shutil
import sys
import sysconfig
import tempfile

HIDDEN = {
    "scipy", "cv2", "opencv_contrib_python_headless", "pycolmap", "matplotlib", "mpl_toolkits", "pylab", "torch",
    "torchgen", "functorch", "safetensors", "roma", "pil", "pillow", "kiwisolver", "contourpy", "fonttools", "cycler",
    "pyparsing", "dateutil", "python_dateutil", "tzdata", "six", "skimage", "scikit_image", "mediapipe",
}


def _hidden(entry: str) -> bool:
    return re.split(r"[-.]", entry)[0].lower() in HIDDEN


def _view_of(site_packages: str) -> str:
    scratch = tempfile.mkdtemp(prefix="stock-blender-")
    atexit.register(shutil.rmtree, scratch, ignore_errors=True)
    view = os.path.join(scratch, "site-packages")
    os.mkdir(view)
    for entry in os.listdir(site_packages):
        if not _hidden(entry):
            os.symlink(os.path.join(site_packages, entry), os.path.join(view, entry))
    return view


_project = os.path.realpath(sysconfig.get_paths()["purelib"])
sys.path[:] = [_view_of(p) if os.path.realpath(p) == _project else p for p in sys.path]
