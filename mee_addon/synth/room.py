"""A furnished, textured room for the synthetic head-camera video.

Structure from motion only works on what it can match, so every surface carries its own
random texture: colour noise over many octaves plus scattered shapes, never a periodic
pattern (a checkerboard would let SIFT match the wrong square). The room is convex and
closed, which lets the renderer skip occlusion between walls, and the furniture stays out of
the central square where the performer walks.

Each surface is a planar rectangle with a texture image and its mip pyramid; texel ``(i, j)``
(column, row) covers ``[i, i+1) x [j, j+1)`` of the texture's continuous grid, as pixels do
in the image (COLMAP's pixel-centre rule), so texture and image agree on where a texel sits.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Iterator
from dataclasses import dataclass, field

import cv2
import numpy as np

from .. import rotations as rot

ROOM_SIZE_M = (8.0, 7.0, 2.8)
FREE_HALF_M = 1.75  # furniture stays outside the square |x|, |y| < FREE_HALF_M
TEXEL_M = 0.01

# Draw classes, in the order the renderer paints them.
SHELL, DECAL, SOLID = 0, 1, 2

_WALL_GAP_M = 0.03  # furniture backs off the wall further than posters stand out of it
_POSTER_OFFSET_M = 0.005
_PIECE_GAP_M = 0.15
_MIN_MIP_TEXELS = 4
_SHAPES_PER_M2 = 40.0


@dataclass(frozen=True, eq=False)
class Surface:
    """A textured rectangle: ``origin`` is the corner of texel (0, 0); ``edge_u`` runs along
    the texture's columns and ``edge_v`` down its rows, both full-length vectors in metres.

    The visible side is ``edge_v x edge_u``: seen from there the texture reads like an image
    (u to the right, v down), the same handedness as an OpenCV camera.
    """

    name: str
    kind: int
    origin: np.ndarray
    edge_u: np.ndarray
    edge_v: np.ndarray
    mips: tuple[np.ndarray, ...]

    @functools.cached_property
    def normal(self) -> np.ndarray:
        n = np.cross(self.edge_v, self.edge_u)
        return n / np.linalg.norm(n)

    @property
    def corners(self) -> np.ndarray:
        o, u, v = self.origin, self.edge_u, self.edge_v
        return np.array([o, o + u, o + u + v, o + v])

    @functools.cached_property
    def texel_m(self) -> float:
        """Geometric mean texel size of level 0, which sets the mip level a view needs."""
        h, w = self.mips[0].shape[:2]
        return math.sqrt(np.linalg.norm(self.edge_u) / w * np.linalg.norm(self.edge_v) / h)


@dataclass(frozen=True, eq=False)
class Box:
    """An axis-aligned block of furniture, for collision checks and ground truth."""

    name: str
    lo: np.ndarray
    hi: np.ndarray


@dataclass(frozen=True, eq=False)
class Room:
    """The room a take is recorded in: shell surfaces first, then posters, then furniture.

    ``yaw`` turns the whole room about the vertical through the origin (radians), so a
    performance that travels far can be given clear floor without turning the performer;
    ``size`` and ``boxes`` are in the room's own, unturned axes.

    ``corners``, ``normals``, ``kinds``, ``origins`` and ``edges`` (S, 2, 3) stack the surfaces'
    geometry so the renderer can cull all of them per frame in a few array operations.
    """

    seed: int
    textured: bool
    size: np.ndarray
    surfaces: tuple[Surface, ...]
    boxes: tuple[Box, ...]
    yaw: float = 0.0
    corners: np.ndarray = field(init=False, repr=False)
    normals: np.ndarray = field(init=False, repr=False)
    kinds: np.ndarray = field(init=False, repr=False)
    origins: np.ndarray = field(init=False, repr=False)
    edges: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        stacked = {
            "corners": [s.corners for s in self.surfaces],
            "normals": [s.normal for s in self.surfaces],
            "kinds": [s.kind for s in self.surfaces],
            "origins": [s.origin for s in self.surfaces],
            "edges": [(s.edge_u, s.edge_v) for s in self.surfaces],
        }
        for name, values in stacked.items():
            object.__setattr__(self, name, np.array(values))

    @classmethod
    def generate(
        cls, seed: int, *, textured: bool = True, texel_m: float = TEXEL_M, size: tuple[float, float, float] = ROOM_SIZE_M
    ) -> Room:
        """The room of ``seed``; ``textured=False`` gives the same layout in flat colours,
        which structure from motion cannot track (for failure-path tests). ``size`` (x, y, z
        metres) grows the room for performances that travel far."""
        size = np.array(size, dtype=float)
        layout = np.random.default_rng([seed, 0])
        boxes = tuple(_furniture(layout, size))
        rects = [*_shell(size), *_posters(layout, size), *(face for box in boxes for face in _box_faces(box))]
        paint = np.random.default_rng([seed, 1])
        surfaces = tuple(
            Surface(name, kind, origin, u, v, _mip_pyramid(_paint(paint, u, v, kind, textured, texel_m)))
            for name, kind, origin, u, v in rects
        )
        return cls(seed, textured, size, surfaces, boxes)

    def turned(self, yaw: float) -> Room:
        """The same room with its ``yaw`` set: the surfaces turned, the textures reused."""
        turn = rot.axis_rotation_matrix("Z", yaw - self.yaw)
        surfaces = tuple(Surface(s.name, s.kind, turn @ s.origin, turn @ s.edge_u, turn @ s.edge_v, s.mips)
                         for s in self.surfaces)
        return Room(self.seed, self.textured, self.size, surfaces, self.boxes, yaw)

    def in_room_axes(self, xy: np.ndarray) -> np.ndarray:
        """World (x, y) points in the room's own axes, where ``size`` and ``boxes`` apply."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return xy @ np.array([[c, -s], [s, c]])

    @property
    def texture_bytes(self) -> int:
        return sum(level.nbytes for s in self.surfaces for level in s.mips)

    def cast(self, origins: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """First surface each ray meets from its visible side: index (-1 for none), distance
        along the ray in units of ``directions``, and texture coordinates in [0, 1]^2.

        An independent, per-ray answer to what the renderer draws, used to check it.
        """
        origins = np.broadcast_to(np.asarray(origins, float), np.shape(directions))
        directions = np.asarray(directions, float)
        out = [self._cast_chunk(o, d) for o, d in _chunks(origins, directions, 4096)]
        return tuple(np.concatenate(parts) for parts in zip(*out, strict=True))

    def _cast_chunk(self, o: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        origin, n = self.origins, self.normals
        facing = d @ n.T
        t = np.einsum("sk,sk->s", origin, n)[None] - o @ n.T
        with np.errstate(divide="ignore", invalid="ignore"):
            t = t / facing
        uv = [
            (o @ e.T - np.einsum("sk,sk->s", origin, e)[None] + t * (d @ e.T)) / np.einsum("sk,sk->s", e, e)[None]
            for e in (self.edges[:, 0], self.edges[:, 1])
        ]
        ok = (facing < 0) & (t > 0) & (uv[0] >= 0) & (uv[0] <= 1) & (uv[1] >= 0) & (uv[1] <= 1)
        t = np.where(ok, t, np.inf)
        best = np.argmin(t, axis=1)
        rows = np.arange(len(o))
        hit = np.isfinite(t[rows, best])
        index = np.where(hit, best, -1)
        coords = np.stack([uv[0][rows, best], uv[1][rows, best]], axis=1)
        return index, t[rows, best], coords


def _chunks(a: np.ndarray, b: np.ndarray, n: int) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    a, b = a.reshape(-1, 3), b.reshape(-1, 3)
    for start in range(0, len(a), n):
        yield a[start : start + n], b[start : start + n]


def _rect(name: str, kind: int, centre, normal, down, width: float, height: float) -> tuple:
    """A rectangle facing ``normal``, its texture rows running along ``down``."""
    centre, normal, down = (np.asarray(x, float) for x in (centre, normal, down))
    right = np.cross(normal, down)
    u, v = right * width, down * height
    return name, kind, centre - u / 2 - v / 2, u, v


def _shell(size: np.ndarray) -> list[tuple]:
    """Floor, ceiling and four walls, all facing inwards, floor at z = 0."""
    x, y, z = size / 2
    h = size[2]
    return [
        _rect("floor", SHELL, (0, 0, 0), (0, 0, 1), (0, -1, 0), size[0], size[1]),
        _rect("ceiling", SHELL, (0, 0, h), (0, 0, -1), (0, 1, 0), size[0], size[1]),
        _rect("wall+y", SHELL, (0, y, z), (0, -1, 0), (0, 0, -1), size[0], h),
        _rect("wall-y", SHELL, (0, -y, z), (0, 1, 0), (0, 0, -1), size[0], h),
        _rect("wall+x", SHELL, (x, 0, z), (-1, 0, 0), (0, 0, -1), size[1], h),
        _rect("wall-x", SHELL, (-x, 0, z), (1, 0, 0), (0, 0, -1), size[1], h),
    ]


def _walls(size: np.ndarray) -> list[tuple[np.ndarray, np.ndarray, float, float]]:
    """Each wall as (inward normal, unit vector along it, its length, distance from the centre)."""
    x, y = size[0] / 2, size[1] / 2
    return [
        (np.array([0.0, -1, 0]), np.array([1.0, 0, 0]), size[0], y),
        (np.array([0.0, 1, 0]), np.array([-1.0, 0, 0]), size[0], y),
        (np.array([-1.0, 0, 0]), np.array([0.0, -1, 0]), size[1], x),
        (np.array([1.0, 0, 0]), np.array([0.0, 1, 0]), size[1], x),
    ]


def _posters(rng: np.random.Generator, size: np.ndarray) -> list[tuple]:
    """Two or three pictures a wall, apart from each other, standing just off the wall."""
    out = []
    for w, (normal, along, length, dist) in enumerate(_walls(size)):
        taken: list[tuple[float, float]] = []
        for _ in range(int(rng.integers(2, 4))):
            width, height = rng.uniform(0.4, 1.2), rng.uniform(0.3, 0.9)
            for _ in range(50):
                pos = rng.uniform(-length / 2 + width / 2 + 0.1, length / 2 - width / 2 - 0.1)
                if all(abs(pos - p) > (width + q) / 2 + 0.1 for p, q in taken):
                    break
            else:
                continue
            taken.append((pos, width))
            centre_z = rng.uniform(0.6 + height / 2, size[2] - 0.2 - height / 2)
            centre = -normal * (dist - _POSTER_OFFSET_M) + along * pos + np.array([0, 0, centre_z])
            out.append(_rect(f"poster{w}.{len(taken)}", DECAL, centre, normal, (0, 0, -1), width, height))
    return out


# Each piece: name, width, depth, height ranges (m), and its blocks as fractions
# (x0, x1, y0, y1, z0, z1) of its width, depth (from the back) and height.
_PIECES = (
    ("sofa", (1.8, 2.2), (0.85, 0.95), (0.75, 0.85),
     ((0.1, 0.9, 0.0, 1.0, 0.0, 0.5), (0.1, 0.9, 0.0, 0.25, 0.5, 1.0), (0.0, 0.1, 0.0, 1.0, 0.0, 0.7),
      (0.9, 1.0, 0.0, 1.0, 0.0, 0.7))),
    ("table", (1.0, 1.6), (0.6, 0.9), (0.72, 0.76),
     ((0.0, 1.0, 0.0, 1.0, 0.95, 1.0), (0.05, 0.09, 0.1, 0.9, 0.0, 0.95), (0.91, 0.95, 0.1, 0.9, 0.0, 0.95))),
    ("table", (0.8, 1.2), (0.6, 0.8), (0.72, 0.76),
     ((0.0, 1.0, 0.0, 1.0, 0.95, 1.0), (0.05, 0.09, 0.1, 0.9, 0.0, 0.95), (0.91, 0.95, 0.1, 0.9, 0.0, 0.95))),
    ("shelf", (0.8, 1.2), (0.3, 0.4), (1.6, 2.2), ((0.0, 1.0, 0.0, 1.0, 0.0, 1.0),)),
    ("shelf", (0.6, 1.0), (0.3, 0.4), (1.4, 2.0), ((0.0, 1.0, 0.0, 1.0, 0.0, 1.0),)),
    ("cabinet", (0.6, 1.2), (0.4, 0.6), (0.7, 1.1), ((0.0, 1.0, 0.0, 1.0, 0.0, 1.0),)),
    ("cabinet", (0.6, 1.2), (0.4, 0.6), (0.7, 1.1), ((0.0, 1.0, 0.0, 1.0, 0.0, 1.0),)),
    ("cabinet", (0.4, 0.8), (0.4, 0.6), (0.5, 0.9), ((0.0, 1.0, 0.0, 1.0, 0.0, 1.0),)),
    ("crate", (0.3, 0.6), (0.3, 0.6), (0.3, 0.6), ((0.0, 1.0, 0.0, 1.0, 0.0, 1.0),)),
    ("crate", (0.3, 0.6), (0.3, 0.6), (0.3, 0.6), ((0.0, 1.0, 0.0, 1.0, 0.0, 1.0),)),
    ("lamp", (0.25, 0.3), (0.25, 0.3), (1.5, 1.8), ((0.0, 1.0, 0.0, 1.0, 0.0, 1.0),)),
)


def _furniture(rng: np.random.Generator, size: np.ndarray) -> list[Box]:
    """Pieces backed against the walls where they fit, none in the performer's square."""
    boxes: list[Box] = []
    footprints: list[tuple[np.ndarray, np.ndarray]] = []
    walls = _walls(size)
    for name, *dims, blocks in _PIECES:
        w, d, h = (rng.uniform(*r) for r in dims)
        for _ in range(200):
            normal, along, length, dist = walls[int(rng.integers(len(walls)))]
            pos = rng.uniform(-length / 2, length / 2)
            back = -normal * (dist - _WALL_GAP_M) + along * pos
            corners = np.array([back + along * sx * w / 2 + normal * sy * d for sx in (-1, 1) for sy in (0, 1)])
            lo, hi = corners[:, :2].min(0), corners[:, :2].max(0)
            if _fits(lo, hi, size, footprints):
                break
        else:
            continue
        footprints.append((lo, hi))
        for k, (x0, x1, y0, y1, z0, z1) in enumerate(blocks):
            pts = np.array([back + along * (x - 0.5) * w + normal * y * d for x in (x0, x1) for y in (y0, y1)])
            boxes.append(Box(f"{name}{len(footprints)}.{k}", np.r_[pts[:, :2].min(0), z0 * h],
                             np.r_[pts[:, :2].max(0), z1 * h]))
    return boxes


def _fits(lo: np.ndarray, hi: np.ndarray, size: np.ndarray, taken: list[tuple[np.ndarray, np.ndarray]]) -> bool:
    inside = np.all(lo >= -size[:2] / 2 + 0.01) and np.all(hi <= size[:2] / 2 - 0.01)
    clear = np.any(lo >= FREE_HALF_M) or np.any(hi <= -FREE_HALF_M)
    apart = all(np.any(lo > other_hi + _PIECE_GAP_M) or np.any(hi < other_lo - _PIECE_GAP_M)
                for other_lo, other_hi in taken)
    return bool(inside and clear and apart)


def _box_faces(box: Box) -> list[tuple]:
    """The six outward faces; the renderer culls the ones facing away."""
    centre, ext = (box.lo + box.hi) / 2, box.hi - box.lo
    out = []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            normal = np.zeros(3)
            normal[axis] = sign
            down = np.array([0.0, -sign, 0.0]) if axis == 2 else np.array([0.0, 0.0, -1.0])
            right = np.cross(normal, down)
            width, height = np.abs(right) @ ext, np.abs(down) @ ext
            out.append(_rect(f"{box.name}:{'-+'[sign > 0]}{'xyz'[axis]}", SOLID, centre + normal * ext[axis] / 2,
                             normal, down, width, height))
    return out


def _paint(rng: np.random.Generator, u: np.ndarray, v: np.ndarray, kind: int, textured: bool,
           texel_m: float) -> np.ndarray:
    """A surface's own texture at ``texel_m``; one flat colour when not ``textured``."""
    if not textured:
        return np.full((1, 1, 3), rng.integers(60, 200, 3), np.uint8)
    w = max(2, math.ceil(np.linalg.norm(u) / texel_m))
    h = max(2, math.ceil(np.linalg.norm(v) / texel_m))
    image = _colour_noise(rng, h, w, contrast=70.0 if kind == DECAL else 55.0)
    _scatter_shapes(rng, image, texel_m, density=3.0 if kind == DECAL else 1.0)
    return image


def _colour_noise(rng: np.random.Generator, h: int, w: int, contrast: float) -> np.ndarray:
    """Smooth random noise summed over octaves from 2 texels to a few metres, mixed into a
    surface-specific palette so no two surfaces share colours or structure."""
    acc = np.zeros((h, w, 3), np.float32)
    cell = 2
    while cell <= 4 * max(h, w) and cell <= 512:
        gh, gw = h // cell + 2, w // cell + 2
        grid = rng.standard_normal((gh, gw, 3)).astype(np.float32)
        up = cv2.resize(grid, (gw * cell, gh * cell), interpolation=cv2.INTER_CUBIC)
        dy, dx = rng.integers(0, cell, 2)
        acc += cell**0.35 * up[dy : dy + h, dx : dx + w]
        cell *= 2
    acc /= acc.reshape(-1, 3).std(0) + 1e-6
    mix = rng.normal(0.0, 1.0, (3, 3)) * 0.5 + np.eye(3)
    base = rng.uniform(70, 185, 3)
    return np.clip(base + contrast * (acc @ mix.T.astype(np.float32)), 0, 255).astype(np.uint8)


def _scatter_shapes(rng: np.random.Generator, image: np.ndarray, texel_m: float, density: float) -> None:
    """Blobs, bars, strokes and triangles of random colours and sizes from 2 to 40 cm: sharp
    corners and edges at every scale for the feature detector."""
    h, w = image.shape[:2]
    count = int(_SHAPES_PER_M2 * density * h * w * texel_m**2) + 1
    for _ in range(count):
        colour = tuple(int(c) for c in rng.integers(0, 256, 3))
        size = math.exp(rng.uniform(math.log(0.02), math.log(0.4))) / texel_m
        cx, cy = rng.uniform(0, w), rng.uniform(0, h)
        angle = rng.uniform(0, math.pi)
        shape = rng.integers(4)
        if shape == 0:
            axes = (max(1, int(size / 2)), max(1, int(size * rng.uniform(0.2, 0.5))))
            cv2.ellipse(image, (int(cx), int(cy)), axes, math.degrees(angle), 0, 360, colour, -1, cv2.LINE_AA)
        elif shape == 1:
            box = ((cx, cy), (size, size * rng.uniform(0.2, 1.0)), math.degrees(angle))
            cv2.fillConvexPoly(image, cv2.boxPoints(box).astype(np.int32), colour, cv2.LINE_AA)
        elif shape == 2:
            ends = np.array([cx, cy]) + size / 2 * np.array([math.cos(angle), math.sin(angle)]) * [[-1], [1]]
            cv2.line(image, *(tuple(int(c) for c in e) for e in ends), colour, int(rng.integers(1, 4)), cv2.LINE_AA)
        else:
            pts = np.array([cx, cy]) + rng.uniform(-size / 2, size / 2, (3, 2))
            cv2.fillConvexPoly(image, pts.astype(np.int32), colour, cv2.LINE_AA)


def _mip_pyramid(level0: np.ndarray) -> tuple[np.ndarray, ...]:
    """Box-filtered halvings: INTER_AREA keeps each coarse texel centred on the fine texels it
    averages, so the renderer's texel-centre mapping holds at every level."""
    levels = [level0]
    while min(levels[-1].shape[:2]) >= 2 * _MIN_MIP_TEXELS:
        h, w = levels[-1].shape[:2]
        levels.append(cv2.resize(levels[-1], ((w + 1) // 2, (h + 1) // 2), interpolation=cv2.INTER_AREA))
    return tuple(levels)
