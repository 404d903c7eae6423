"""MEE engine: full-body motion from two smartwatches and a head-mounted camera.

The engine never imports bpy, so every stage runs the same in Blender's Python, in a child
job and in plain CPython (``python -m mee_addon``).

Conventions shared by every module, so that no stage has to guess:

- World frame: Z up, metres, seconds. The rest pose (T-pose) faces -Y; the performer's
  left is +X. This is Blender's frame, so results need no conversion on the way in.
- Quaternions are scalar-last ``(x, y, z, w)``, as in scipy and roma.
- A rotation ``R_ab`` maps coordinates in frame ``b`` to frame ``a`` (column vectors).
- Cameras follow OpenCV: +z looks forward, +y points down, +x right; ``R_wc`` and ``p_wc``
  are the camera-to-world rotation and the camera centre.
"""

__version__ = "0.1.0"
