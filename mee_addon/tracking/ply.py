"""The sparse point cloud as a binary PLY, readable by Blender, MeshLab and CloudCompare."""

from __future__ import annotations

import os

import numpy as np

from .. import atomic

_VERTEX = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("red", "u1"), ("green", "u1"), ("blue", "u1"),
                    ("segment", "<i2")])
_HEADER = ("ply\nformat binary_little_endian 1.0\ncomment MEE camera tracking, map coordinates\n"
           "element vertex {count}\nproperty float x\nproperty float y\nproperty float z\n"
           "property uchar red\nproperty uchar green\nproperty uchar blue\nproperty short segment\nend_header\n")


def write_ply(path: str | os.PathLike, xyz: np.ndarray, rgb: np.ndarray, segment: np.ndarray) -> None:
    """Points with colours and the trajectory segment (model) whose coordinates they are in."""
    vertex = np.empty(len(xyz), dtype=_VERTEX)
    vertex["x"], vertex["y"], vertex["z"] = np.asarray(xyz, float).T
    vertex["red"], vertex["green"], vertex["blue"] = np.asarray(rgb).astype(np.uint8).T
    vertex["segment"] = segment
    atomic.write_bytes(path, _HEADER.format(count=len(xyz)).encode("ascii") + vertex.tobytes())


def read_ply(path: str | os.PathLike) -> np.ndarray:
    """The vertices ``write_ply`` wrote, as a structured array."""
    with open(path, "rb") as file:
        data = file.read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    count = int(next(line.split()[2] for line in data[:end].decode("ascii").splitlines() if line.startswith("element vertex")))
    return np.frombuffer(data, dtype=_VERTEX, count=count, offset=end)
