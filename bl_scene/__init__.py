"""Blender data from engine results: armatures, actions, body meshes and exports.

The only package besides operators and panels that imports bpy. The engine hands it a
``Motion``; this layer decides how that looks in a .blend file and what pipelines receive.
"""
