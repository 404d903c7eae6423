"""The rotation conversions the models need, on torch tensors, through roma.

Kept apart from ``rotations`` so that code running in Blender never imports torch. The
6D layout matches ``rotations.matrix_to_6d`` (first column, then second column), so a
model's output and the numpy side agree without reshuffling.
"""

from __future__ import annotations

import roma
import torch


def sixd_to_matrix(d6: torch.Tensor) -> torch.Tensor:
    columns = d6.reshape(d6.shape[:-1] + (2, 3)).transpose(-1, -2)
    return roma.special_gramschmidt(columns)


def matrix_to_6d(m: torch.Tensor) -> torch.Tensor:
    return m[..., :, :2].transpose(-1, -2).reshape(m.shape[:-2] + (6,))


def quat_to_matrix(q: torch.Tensor) -> torch.Tensor:
    return roma.unitquat_to_rotmat(q)


def matrix_to_quat(m: torch.Tensor) -> torch.Tensor:
    return roma.rotmat_to_unitquat(m)


def axis_angle_to_matrix(rotvec: torch.Tensor) -> torch.Tensor:
    return roma.rotvec_to_rotmat(rotvec)


def matrix_to_axis_angle(m: torch.Tensor) -> torch.Tensor:
    return roma.rotmat_to_rotvec(m)


def nearest_rotation(m: torch.Tensor) -> torch.Tensor:
    """The rotation closest to each 3x3 matrix (a mean of rotations, say), in the Frobenius norm."""
    return roma.special_procrustes(m)


def quat_slerp(a: torch.Tensor, b: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    """Per-element slerp; roma's ``unitquat_slerp`` broadcasts ``t`` as a separate leading axis."""
    dot = (a * b).sum(-1, keepdim=True)
    b = torch.where(dot < 0, -b, b)
    rel = roma.quat_product(roma.quat_conjugation(a), b)
    step = roma.rotvec_to_unitquat(roma.unitquat_to_rotvec(rel) * t[..., None])
    return roma.quat_product(a, step)
