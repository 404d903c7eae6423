"""A plain skinned body so the armature reads as a person in the viewport and in exports.

Each bone gets an eight-sided tapered tube from head to tail (a sphere for the head),
bound rigidly to that bone; crude at the joints, but it shows the pose at a glance and
gives FBX, glTF and USD a skinned mesh to carry, which is what pipelines check first.
"""

from __future__ import annotations

import bpy
import numpy as np

from ..mee_addon.skeleton import Skeleton

# Tube radius at a bone's head, as a fraction of stature; the tail is 80 % of it.
_RADIUS = {
    "pelvis": 0.085, "spine1": 0.08, "spine2": 0.082, "spine3": 0.085, "neck": 0.03,
    "collar": 0.03, "shoulder": 0.03, "elbow": 0.024, "wrist": 0.018, "hand": 0.014,
    "hip": 0.05, "knee": 0.036, "ankle": 0.024, "foot": 0.018,
}
_SIDES = 8


def _radius(name: str, height: float) -> float:
    key = name.split("_", 1)[-1]
    return _RADIUS.get(key, 0.03) * height


def _tube(head: np.ndarray, tail: np.ndarray, r0: float, r1: float) -> tuple[np.ndarray, list[tuple[int, ...]]]:
    axis = tail - head
    length = np.linalg.norm(axis)
    axis = axis / length if length > 1e-9 else np.array([0.0, 0.0, 1.0])
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(axis, helper)
    u /= np.linalg.norm(u)
    v = np.cross(axis, u)
    angles = np.linspace(0, 2 * np.pi, _SIDES, endpoint=False)
    ring = np.cos(angles)[:, None] * u + np.sin(angles)[:, None] * v
    verts = np.concatenate([head + r0 * ring, tail + r1 * ring, [head, tail]])
    faces = [(i, (i + 1) % _SIDES, _SIDES + (i + 1) % _SIDES, _SIDES + i) for i in range(_SIDES)]
    faces += [(2 * _SIDES, (i + 1) % _SIDES, i) for i in range(_SIDES)]
    faces += [(2 * _SIDES + 1, _SIDES + i, _SIDES + (i + 1) % _SIDES) for i in range(_SIDES)]
    return verts, faces


def _sphere(centre: np.ndarray, radius: float) -> tuple[np.ndarray, list[tuple[int, ...]]]:
    rings, segs = 6, _SIDES
    verts = [centre + [0, 0, -radius]]
    for i in range(1, rings):
        phi = np.pi * i / rings - np.pi / 2
        for k in range(segs):
            th = 2 * np.pi * k / segs
            verts.append(centre + radius * np.array([np.cos(phi) * np.cos(th), np.cos(phi) * np.sin(th), np.sin(phi)]))
    verts.append(centre + [0, 0, radius])
    faces = [(0, 1 + (k + 1) % segs, 1 + k) for k in range(segs)]
    for i in range(rings - 2):
        a, b = 1 + i * segs, 1 + (i + 1) * segs
        faces += [(a + k, a + (k + 1) % segs, b + (k + 1) % segs, b + k) for k in range(segs)]
    top, last = len(verts) - 1, 1 + (rings - 2) * segs
    faces += [(top, last + k, last + (k + 1) % segs) for k in range(segs)]
    return np.array(verts), faces


def build_body_mesh(armature: bpy.types.Object, skeleton: Skeleton) -> bpy.types.Object:
    """A mesh object parented to ``armature`` with one vertex group a bone and an Armature modifier."""
    height = skeleton.stature()
    parts = []
    for name in skeleton.names:
        bone = armature.data.bones[name]
        head, tail = np.array(bone.head_local), np.array(bone.tail_local)
        if name == "head":
            verts, faces = _sphere(head + (tail - head) * 0.6, 0.06 * height)
        else:
            r = _radius(name, height)
            verts, faces = _tube(head, tail, r, 0.8 * r)
        parts.append((name, verts, faces))
    all_verts, all_faces, groups, start = [], [], {}, 0
    for name, verts, faces in parts:
        all_verts.append(verts)
        all_faces += [tuple(i + start for i in f) for f in faces]
        groups[name] = range(start, start + len(verts))
        start += len(verts)
    mesh = bpy.data.meshes.new(f"{armature.name}_Body")
    mesh.from_pydata(np.concatenate(all_verts).tolist(), [], all_faces)
    mesh.update()
    body = bpy.data.objects.new(f"{armature.name}_Body", mesh)
    bpy.context.scene.collection.objects.link(body)
    for name, indices in groups.items():
        body.vertex_groups.new(name=name).add(list(indices), 1.0, "REPLACE")
    body.parent = armature
    body.modifiers.new("Armature", "ARMATURE").object = armature
    return body
