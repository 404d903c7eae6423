"""On PYTHONPATH, makes this Python one like Blender's own: numpy, and none of the packages
the capture pipeline adds (importing them fails as it would there)."""

import sys

for _name in ("scipy", "cv2", "pycolmap", "torch", "matplotlib", "safetensors", "roma"):
    sys.modules[_name] = None
