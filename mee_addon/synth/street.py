"""An outdoor street for the synthetic head camera, laid out along the performance's path.

Real footage walking along a sidewalk broke camera tracking where the rooms never did: a
facade close by on one side, parked cars, bushes and trees on the other, open sky above and
asphalt below, most of it with little to match. This scene has those in their real sizes.

In the street's own axes (x along the street, the way the performance travels; y across
it; z up): the path and the calibration table lie on sidewalk A, between the facades of row
A (y below the path) and the kerb; past the kerb a parking lane with cars and trees, two
traffic lanes, another parking lane, sidewalk B with lamp posts and trees, the facades of
row B. Rows of buildings close the street some way behind and far ahead. Around it all a
sky box: a hazy skyline at its foot, clear sky above (``textures.sky``: no detail at all),
asphalt underfoot. The sun lights each face by its angle and casts every box's shadow on
the ground.

The renderer draws the sky box as the convex shell (its floor in pieces, paving and road
near the path), and everything standing as depth-tested boxes (``scene``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np

from .. import rotations as rot
from ..errors import InputError
from . import textures as tex
from .scene import BOTTOM_FACE, SHELL, SIDE_FACES, TOP_FACE, Box, Rect, Scene, Surface, box_faces, in_axes, rect

#: Sidewalk A reaches this far (metres) either side of the path.
CLEAR_M = 1.0
HEDGE_DEPTH_M = 0.7
PARKING_M = 2.2
LANES_M = 7.0
SIDEWALK_B_M = 3.2
BEHIND_M, AHEAD_M = 25.0, 60.0
SKY_MARGIN_M, SKY_HEIGHT_M = 150.0, 90.0
#: The most a performance may travel along and across a street (metres).
MAX_SPAN_M = (300.0, 40.0)
#: Whatever stands at body height keeps this far (metres) from the path.
OBSTACLE_GAP_M = 0.5
NEAR_TEXEL_M, FAR_TEXEL_M = 0.02, 0.04
SHADOW_DEPTH = 0.5
_NO_PARKING_M = 4.5  # either side of the board

Painter = Callable[[int, int, float], np.ndarray]


@dataclass(frozen=True, eq=False)
class Street(Scene):
    """The street of ``seed`` laid along a path: ``surfaces`` in the world; ``boxes`` in the
    street's own axes, which ``yaw`` (radians from world +X) and ``centre`` (world x, y) place."""

    seed: int
    surfaces: tuple[Surface, ...]
    boxes: tuple[Box, ...]
    yaw: float
    centre: np.ndarray
    luminance = 40.0  # daylight: a GoPro outdoors shoots at a few thousandths of a second

    def in_street_axes(self, xy: np.ndarray) -> np.ndarray:
        """World (x, y) points in the street's axes, where ``boxes`` apply."""
        return in_axes(xy, self.yaw, self.centre)

    @classmethod
    def lay_out(cls, seed: int, path_xy: np.ndarray, source: str | None = None) -> Street:
        """The street of ``seed`` along ``path_xy`` (world x, y of everywhere the performer and
        the calibration table stand): its axis the path's main direction, oriented the way the
        path travels, sidewalk A wide enough for all of it. ``source`` names the clip in the
        error raised for a path too long or too wide for a street."""
        path_xy = np.asarray(path_xy, float)
        rng = np.random.default_rng([seed, 3])
        centre = path_xy.mean(axis=0)
        _, _, vt = np.linalg.svd(path_xy - centre, full_matrices=False)
        along = vt[0] if (path_xy[-1] - path_xy[0]) @ vt[0] >= 0 else -vt[0]
        yaw = math.atan2(along[1], along[0])
        flipped = rng.random() < 0.5  # facades of row A on the path's left or its right
        if flipped:  # turned round: the walk then travels towards the street's -x
            yaw += math.pi
        local = in_axes(path_xy, yaw, centre)
        span = np.ptp(local, axis=0)
        if span[0] > MAX_SPAN_M[0] or span[1] > MAX_SPAN_M[1]:
            raise InputError(source, f"the clip travels {span[0]:.0f} m along and {span[1]:.0f} m across its main "
                             f"direction, more than a synthetic street of {MAX_SPAN_M[0]:.0f} m x {MAX_SPAN_M[1]:.0f} m holds",
                             "Use a shorter clip, or cut it with a BVH editor")
        plan = _Plan(rng, local, float(in_axes(np.zeros(2), yaw, centre)[0]), flipped)
        _check_clear(plan.boxes, local)
        turn = rot.axis_rotation_matrix("Z", yaw)
        shift = np.r_[centre, 0.0]
        surfaces = tuple(s.moved(turn, shift) for s in plan.surfaces())
        return cls(seed, surfaces, tuple(plan.boxes), yaw, centre)


def _check_clear(boxes: list[Box], local: np.ndarray) -> None:
    """The plan's own promise, checked: nothing below head height within OBSTACLE_GAP_M of the
    path (``local``, in the street's axes). The plan widens sidewalk A to hold the whole path,
    so no clip can break it (walks in circles up to 12 m across were tried); a failure is a
    fault in the plan, not in the user's clip, hence no InputError."""
    for box in boxes:
        if box.lo[2] > 2.2:
            continue
        outside = np.maximum(np.maximum(box.lo[:2] - local, local - box.hi[:2]), 0.0)
        if np.linalg.norm(outside, axis=1).min() < OBSTACLE_GAP_M:
            raise RuntimeError(f"the street's {box.name} stands in the performer's way")


class _Plan:
    """The street's objects in its own axes, each face with the painter of its texture."""

    def __init__(self, rng: np.random.Generator, local: np.ndarray, board_x: float, flipped: bool) -> None:
        self.rng = rng
        self.board_x = board_x
        elevation = rng.uniform(35.0, 55.0)
        azimuth = rng.uniform(0.0, 360.0)
        e, a = np.radians([elevation, azimuth])
        self.sun = np.array([math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)])
        lo, hi = local.min(axis=0), local.max(axis=0)
        self.facade_a = lo[1] - CLEAR_M - HEDGE_DEPTH_M
        self.kerb = hi[1] + CLEAR_M
        self.lanes = (self.kerb + PARKING_M, self.kerb + PARKING_M + LANES_M)
        self.sidewalk_b = self.lanes[1] + PARKING_M
        self.facade_b = self.sidewalk_b + SIDEWALK_B_M
        behind, ahead = (AHEAD_M, BEHIND_M) if flipped else (BEHIND_M, AHEAD_M)
        self.x0, self.x1 = lo[0] - behind, hi[0] + ahead
        self.boxes: list[Box] = []
        self.faces: list[tuple[Rect, float, Painter]] = []
        self._buildings()
        self._parked_and_planted()

    # --- layout -------------------------------------------------------------------------

    def _add(self, box: Box, faces, texel: float, painter: Painter) -> None:
        self.boxes.append(box)
        for face in box_faces(box, faces):
            self.faces.append((face, texel, painter))

    def _buildings(self) -> None:
        rng = self.rng
        for row, front, facing in (("a", self.facade_a, 1.0), ("b", self.facade_b, -1.0)):
            x = self.x0 - 5.0
            while x < self.x1 + 6.0:  # up to the row across the street ahead
                width, height, depth = min(rng.uniform(8, 18), self.x1 + 12.0 - x), rng.uniform(6, 20), rng.uniform(8, 14)
                setback = 0.0 if row == "a" else rng.uniform(0.0, 1.0)
                y_front = front - facing * setback
                y_back = y_front - facing * depth
                box = Box(f"building_{row}{len(self.boxes)}", np.array([x, min(y_front, y_back), 0.0]),
                          np.array([x + width, max(y_front, y_back), height]))
                style = _facade_style(rng, residential=row == "a")
                self._add(box, [(1, facing)], NEAR_TEXEL_M if row == "a" else FAR_TEXEL_M,
                          lambda h, w, t, s=style: _facade(self.rng, h, w, t, s))
                self._add_wall_ends(box, style)
                if style["ground"] == "windows" and width > 4.0:
                    self._hedge(x + 1.0, x + width - 1.0)
                x += width + (rng.uniform(2.0, 5.0) if rng.random() < 0.3 else 0.0)
        span = (self.facade_a - 20.0, self.facade_b + 20.0)
        for name, x, facing in (("behind", self.x0 - 12.0, 1.0), ("ahead", self.x1 + 12.0, -1.0)):
            y = span[0]
            while y < span[1]:
                width, height = rng.uniform(10, 25), rng.uniform(8, 30)
                box = Box(f"{name}{len(self.boxes)}", np.array([min(x, x - facing * 12), y, 0.0]),
                          np.array([max(x, x - facing * 12), y + width, height]))
                style = _facade_style(rng, residential=False)
                self._add(box, [(0, facing)], FAR_TEXEL_M, lambda h, w, t, s=style: _facade(self.rng, h, w, t, s))
                y += width + rng.uniform(0.0, 6.0)

    def _add_wall_ends(self, box: Box, style: dict) -> None:
        """The building's two ends, seen in the gaps between buildings: plain wall."""
        for face in box_faces(box, [(0, -1.0), (0, 1.0)]):
            self.faces.append((face, FAR_TEXEL_M, lambda h, w, t, s=style: _wall(self.rng, h, w, t, s)))

    def _hedge(self, x0: float, x1: float) -> None:
        height = self.rng.uniform(0.7, 1.3)
        box = Box(f"hedge{len(self.boxes)}", np.array([x0, self.facade_a, 0.0]),
                  np.array([x1, self.facade_a + HEDGE_DEPTH_M - 0.1, height]))
        colour = self.rng.uniform([30, 80, 45], [55, 115, 70])
        self._add(box, [*SIDE_FACES, TOP_FACE], NEAR_TEXEL_M, lambda h, w, t, c=colour: tex.foliage(self.rng, h, w, t, c))

    def _parked_and_planted(self) -> None:
        """Cars along both parking lanes, trees in some of the gaps, none parked in front of
        the board (the view across the street while the camera lies on the marks), lamp posts."""
        rng = self.rng
        for lane, tree_y in ((self.kerb, self.kerb + 0.7), (self.lanes[1], self.sidewalk_b + 0.7)):
            x = self.x0 + 3.0
            while x < self.x1 - 6.0:
                if lane == self.kerb and abs(x + 2.5 - self.board_x) < _NO_PARKING_M:
                    x = self.board_x + _NO_PARKING_M - 2.0
                    continue
                if rng.random() < 0.25:
                    gap = rng.uniform(3.5, 6.0)
                    self._tree(x + gap / 2, tree_y)
                    x += gap
                    continue
                length = rng.uniform(4.2, 4.8)
                self._car(x, lane + PARKING_M / 2, length)
                x += length + rng.uniform(0.6, 1.6)
        for x in np.arange(self.x0 + rng.uniform(0, 10), self.x1, rng.uniform(18, 26)):
            box = Box(f"lamp{len(self.boxes)}", np.array([x, self.sidewalk_b + 0.3, 0.0]),
                      np.array([x + 0.14, self.sidewalk_b + 0.44, 5.5]))
            self._add(box, SIDE_FACES, FAR_TEXEL_M, lambda h, w, t: tex.paint(self.rng, h, w, t, (62, 66, 64), 0.05, 0.03))

    def _tree(self, x: float, y: float) -> None:
        rng = self.rng
        trunk_h, crown = rng.uniform(2.5, 3.2), rng.uniform(2.4, 3.6)
        trunk = Box(f"trunk{len(self.boxes)}", np.array([x - 0.15, y - 0.15, 0.0]), np.array([x + 0.15, y + 0.15, trunk_h]))
        bark = rng.uniform([45, 55, 60], [70, 80, 85])
        self._add(trunk, SIDE_FACES, FAR_TEXEL_M,
                  lambda h, w, t, c=bark: tex.tinted(tex.tiled(self.rng, "gravel", h, w, t, turn=True), c, 0.6))
        top = Box(f"crown{len(self.boxes)}", np.array([x - crown / 2, y - crown / 2, trunk_h]),
                  np.array([x + crown / 2, y + crown / 2, trunk_h + rng.uniform(2.5, 3.5)]))
        leaves = rng.uniform([25, 70, 40], [50, 110, 70])
        self._add(top, [*SIDE_FACES, BOTTOM_FACE], FAR_TEXEL_M, lambda h, w, t, c=leaves: tex.foliage(self.rng, h, w, t, c))

    def _car(self, x: float, y: float, length: float) -> None:
        rng = self.rng
        width = rng.uniform(1.72, 1.9)
        paint = _CAR_PAINTS[int(rng.integers(len(_CAR_PAINTS)))]
        body = Box(f"car{len(self.boxes)}", np.array([x, y - width / 2, 0.08]), np.array([x + length, y + width / 2, 0.9]))
        self._add(body, [*SIDE_FACES, TOP_FACE], FAR_TEXEL_M, lambda h, w, t, c=paint: _car_body(self.rng, h, w, t, c))
        cabin_len = length * rng.uniform(0.48, 0.58)
        cx = x + length * rng.uniform(0.28, 0.36)
        cabin = Box(f"cabin{len(self.boxes)}", np.array([cx, y - width / 2 + 0.12, 0.9]),
                    np.array([cx + cabin_len, y + width / 2 - 0.12, rng.uniform(1.35, 1.5)]))
        self._add(cabin, [*SIDE_FACES, TOP_FACE], FAR_TEXEL_M, lambda h, w, t, c=paint: _car_cabin(self.rng, h, w, t, c))

    # --- textures -----------------------------------------------------------------------

    def surfaces(self) -> list[Surface]:
        """The sky box's walls and roof, the ground, then every box face: textured and lit."""
        shadows = [_shadow_polygon(b, self.sun) for b in self.boxes]
        out = [r.textured(tex.finish(paint(*r.texels(t), t))) for r, t, paint in self._sky()]
        for r, t, paint in self._ground():
            image = paint(*r.texels(t), t)
            out.append(r.textured(tex.finish(tex.shaded(image, _ground_light(r, t, shadows)))))
        for r, t, paint in self.faces:
            light = 0.62 + 0.38 * max(0.0, float(r.normal @ self.sun))
            out.append(r.textured(tex.finish(tex.shaded(paint(*r.texels(t), t), light))))
        return out

    def _sky_box(self) -> tuple[float, float, float, float]:
        """Centre (x, y) and half-sizes of the sky box."""
        return ((self.x0 + self.x1) / 2, (self.facade_a + self.facade_b) / 2,
                (self.x1 - self.x0) / 2 + SKY_MARGIN_M, (self.facade_b - self.facade_a) / 2 + SKY_MARGIN_M)

    def _sky(self) -> list[tuple[Rect, float, Painter]]:
        """The sky box's roof, and its four walls of sky with the skyline at their foot."""
        cx, cy, hx, hy = self._sky_box()
        h = SKY_HEIGHT_M
        out = [(rect("sky", SHELL, (cx, cy, h), (0, 0, -1), (0, 1, 0), 2 * hx, 2 * hy), 2.0,
                lambda rows, cols, t: _sky_ceiling(rows, cols, t, hx, hy, h))]
        for name, centre, normal, length, distance in (
            ("sky+y", (cx, cy + hy, h / 2), (0, -1, 0), 2 * hx, hy), ("sky-y", (cx, cy - hy, h / 2), (0, 1, 0), 2 * hx, hy),
            ("sky+x", (cx + hx, cy, h / 2), (-1, 0, 0), 2 * hy, hx), ("sky-x", (cx - hx, cy, h / 2), (1, 0, 0), 2 * hy, hx),
        ):
            out.append((rect(name, SHELL, centre, normal, (0, 0, -1), length, h), 0.5,
                        lambda rows, cols, t, d=distance: _sky_wall(self.rng, rows, cols, t, d)))
        return out

    def _ground(self) -> list[tuple[Rect, float, Painter]]:
        """The sky box's floor in pieces that meet edge to edge, so none is drawn over another:
        sidewalk A (under the path), the road and its parking lanes, sidewalk B, each from the
        row of buildings behind to the row ahead; and plain asphalt all round them."""
        cx, cy, hx, hy = self._sky_box()
        x0, x1 = self.x0 - 12.0, self.x1 + 12.0  # the rows across the street
        y0, y1 = self.facade_a - 1.0, self.facade_b + 2.0  # under the buildings' fronts

        def piece(name: str, xa: float, xb: float, ya: float, yb: float) -> Rect:
            return rect(name, SHELL, ((xa + xb) / 2, (ya + yb) / 2, 0.0), (0, 0, 1), (0, -1, 0), xb - xa, yb - ya)

        road_edge = self.lanes[0] - self.kerb
        far = [piece("ground-y", cx - hx, cx + hx, cy - hy, y0), piece("ground+y", cx - hx, cx + hx, y1, cy + hy),
               piece("ground-x", cx - hx, x0, y0, y1), piece("ground+x", x1, cx + hx, y0, y1)]
        return [
            (piece("sidewalk_a", x0, x1, y0, self.kerb), NEAR_TEXEL_M,
             lambda h, w, t: _paving(self.rng, h, w, t, kerb_first=True)),
            (piece("road", x0, x1, self.kerb, self.sidewalk_b), FAR_TEXEL_M,
             lambda h, w, t: _road(self.rng, h, w, t, road_edge, LANES_M)),
            (piece("sidewalk_b", x0, x1, self.sidewalk_b, y1), FAR_TEXEL_M,
             lambda h, w, t: _paving(self.rng, h, w, t, kerb_first=False)),
            *((r, 0.5, lambda h, w, t: tex.asphalt(self.rng, h, w, t, grey=88.0)) for r in far),
        ]


def _shadow_polygon(box: Box, sun: np.ndarray) -> np.ndarray:
    """The box's shadow on the ground (x, y polygon): its corners cast away from the sun."""
    corners = np.array([[x, y, z] for x in (box.lo[0], box.hi[0]) for y in (box.lo[1], box.hi[1])
                        for z in (box.lo[2], box.hi[2])])
    ground = corners[:, :2] - corners[:, 2:] / sun[2] * sun[:2]
    return cv2.convexHull(ground.astype(np.float32)).reshape(-1, 2)


def _ground_light(r: Rect, texel: float, shadows: list[np.ndarray]) -> np.ndarray:
    """Sunlight on a ground decal: 1 in the sun, ``1 - SHADOW_DEPTH`` in shadow, soft-edged."""
    h, w = r.texels(texel)
    mask = np.zeros((h, w), np.float32)
    u = r.edge_u[:2] / np.linalg.norm(r.edge_u) / texel
    v = r.edge_v[:2] / np.linalg.norm(r.edge_v) / texel
    for polygon in shadows:
        rel = polygon - r.origin[:2]
        pixels = np.stack([rel @ u, rel @ v], axis=1)
        if (pixels.max(axis=0) < 0).any() or pixels[:, 0].min() > w or pixels[:, 1].min() > h:
            continue
        cv2.fillConvexPoly(mask, np.round(pixels * 16).astype(np.int32), 1.0, cv2.LINE_AA, shift=4)
    mask = cv2.GaussianBlur(np.minimum(mask, 1.0), (0, 0), 0.06 / texel)
    return 1.0 - SHADOW_DEPTH * mask


# --- painters -------------------------------------------------------------------------------

_PLASTER = ((200, 212, 222), (185, 190, 192), (170, 200, 215), (210, 215, 205), (160, 175, 190), (215, 205, 190))
_BRICKS = ((70, 85, 150), (80, 110, 160), (105, 115, 125), (60, 70, 120))
_CAR_PAINTS = ((225, 225, 222), (190, 190, 188), (35, 35, 38), (110, 60, 30), (40, 40, 160), (120, 122, 125),
               (70, 80, 60))


def _facade_style(rng: np.random.Generator, residential: bool) -> dict:
    """How one building looks: brick or plaster, its colour, storeys and windows, and what its
    ground floor holds: shop windows, doors, or (``residential`` rows only) windows behind a hedge."""
    brick = rng.random() < 0.45
    colour = _BRICKS[int(rng.integers(len(_BRICKS)))] if brick else _PLASTER[int(rng.integers(len(_PLASTER)))]
    return {
        "brick": brick, "colour": colour, "storey": rng.uniform(2.9, 3.4), "spacing": rng.uniform(2.4, 3.4),
        "window": (rng.uniform(0.9, 1.4), rng.uniform(1.3, 1.8)), "frame": tuple(rng.uniform(170, 235, 3)),
        "ground": str(rng.choice(["shop", "door", "windows"] if residential else ["shop", "door"])),
    }


def _wall(rng: np.random.Generator, h: int, w: int, texel: float, style: dict) -> np.ndarray:
    if style["brick"]:
        image = tex.tinted(tex.tiled(rng, "brick", h, w, texel, turn=True), style["colour"], 0.55)
        return tex.shaded(image, 1.0 + 0.05 * tex.mottle(rng, h, w, texel, (3.0, 0.8)))
    return tex.paint(rng, h, w, texel, style["colour"], variation=0.05)


def _facade(rng: np.random.Generator, h: int, w: int, texel: float, style: dict) -> np.ndarray:
    """A building's street front, rows running down from the roof line: wall, rows of windows
    above the ground floor, a shop window or doors at street level, a plinth and a cornice."""
    image = _wall(rng, h, w, texel, style)
    image = tex.windows(image, texel, rng, first_m=style["storey"] + 0.9, storey_m=style["storey"],
                        spacing_m=style["spacing"], size_m=style["window"], frame=style["frame"])
    metres = h * texel

    def rows(top_m: float, bottom_m: float) -> slice:  # heights above the ground
        return slice(max(0, int((metres - bottom_m) / texel)), max(0, int((metres - top_m) / texel)))

    image[rows(metres - 0.35, metres)] *= 0.8  # cornice
    image[rows(0.0, 0.45)] *= 0.7  # plinth
    width_m = w * texel
    doors: list[float] = []
    if style["ground"] == "shop":  # shop windows 3.2 m wide, a door in each gap between them
        for x in np.arange(1.0, width_m - 4.2, 5.0):
            image[rows(0.5, 2.7), int(x / texel) : int((x + 3.2) / texel)] = (70, 62, 55)
            image[rows(2.7, 3.0), int(x / texel) : int((x + 3.2) / texel)] = style["frame"]
            doors.append(x + 4.1)
    elif style["ground"] == "door":
        doors = [(k + 0.5) * width_m / max(1, int(width_m // 6)) for k in range(max(1, int(width_m // 6)))]
    else:  # ground-floor windows like the rest
        image = tex.windows(image, texel, rng, first_m=0.9, storey_m=metres, spacing_m=style["spacing"],
                            size_m=style["window"], frame=style["frame"])
    for x in doors:
        left, right = int((x - 0.55) / texel), int((x + 0.55) / texel)
        image[rows(0.0, 2.35), max(0, left - 2) : right + 2] = style["frame"]
        image[rows(0.0, 2.25), max(0, left) : right] = (45, 55, 70)
    return image


def _car_body(rng: np.random.Generator, h: int, w: int, texel: float, paint) -> np.ndarray:
    """A car's body box: glossy paint brighter towards its top, a dark sill, and on the long
    sides two wheels."""
    image = tex.paint(rng, h, w, texel, paint, variation=0.04)
    if h * texel > 1.2:  # the top: bonnet and boot
        return image
    image = tex.shaded(image, tex.gradient(h, w, 1.15, 0.8))
    image[int(h * 0.8) :] *= 0.45
    if w * texel > 3.0:  # a long side
        radius = int(0.33 / texel)
        for x in (0.18, 0.82):
            centre = (int(w * x), h)
            cv2.circle(image, centre, radius, (28, 28, 30), -1, cv2.LINE_AA)
            cv2.circle(image, centre, radius // 2, (120, 120, 125), -1, cv2.LINE_AA)
    else:  # front or back: lamps and a plate
        lamp = int(0.2 / texel)
        for x in (0.12, 0.78):
            image[int(h * 0.2) : int(h * 0.2) + lamp // 2, int(w * x) : int(w * x) + lamp] = (200, 210, 220)
        image[int(h * 0.5) : int(h * 0.5) + int(0.11 / texel), int(w * 0.38) : int(w * 0.62)] = (235, 235, 235)
    return image


def _car_cabin(rng: np.random.Generator, h: int, w: int, texel: float, paint) -> np.ndarray:
    """The cabin: glass all round under a painted roof, pillars between the windows."""
    image = tex.paint(rng, h, w, texel, paint, variation=0.04)
    if h * texel < 0.8:  # a side or an end (the roof is wider than it is tall)
        top, bottom = int(0.06 / texel), h - int(0.06 / texel)
        glass = np.array([70, 58, 50], np.float32) * tex.gradient(bottom - top, 1, 1.6, 0.7)[..., None]
        image[top:bottom, int(0.1 / texel) : w - int(0.1 / texel)] = glass
        if w * texel > 2.0:  # a side: the pillar between the doors' windows
            mid = w // 2
            image[top:bottom, mid - int(0.05 / texel) : mid + int(0.05 / texel)] = paint
    return image


def _paving(rng: np.random.Generator, h: int, w: int, texel: float, kerb_first: bool) -> np.ndarray:
    """Concrete paving slabs with a kerb of granite along the road side: the first rows of
    sidewalk A, the last of sidewalk B (rows run across the street from its +y side)."""
    grey = rng.uniform(150, 180)
    slabs = tex.tiles(rng, h, w, texel, (grey, grey * 1.01, grey * 1.02), cell_m=rng.uniform(0.4, 0.6),
                      grout=(grey * 0.7,) * 3)
    grain = tex.tinted(tex.tiled(rng, "gravel", h, w, texel), (1.0, 1.0, 1.0), 0.12)
    image = slabs * grain * (1.0 + 0.05 * tex.mottle(rng, h, w, texel, (2.0, 0.5)))[..., None]
    kerb = int(0.15 / texel)
    edge = slice(0, kerb) if kerb_first else slice(h - kerb, h)
    image[edge] = tex.tinted(tex.tiled(rng, "gravel", kerb, w, texel), (185, 185, 180), 0.3)
    return image


def _road(rng: np.random.Generator, h: int, w: int, texel: float, lane_edge_m: float, lanes_m: float) -> np.ndarray:
    """Asphalt with a dashed centre line and the parking lanes' edge lines (rows run across
    the street from its +y side)."""
    image = tex.asphalt(rng, h, w, texel)
    white = np.array([205, 205, 200], np.float32)
    line = max(1, int(0.12 / texel))
    height_m = h * texel

    def row(y_from_kerb: float) -> int:  # rows count from the +y side, the kerb is at the bottom
        return int((height_m - y_from_kerb) / texel)

    for y in (lane_edge_m, lane_edge_m + lanes_m):
        image[row(y) - line // 2 : row(y) + line // 2 + 1] = white * 0.85
    centre = row(lane_edge_m + lanes_m / 2)
    for x in np.arange(0.0, w * texel, 9.0):
        image[centre - line // 2 : centre + line // 2 + 1, int(x / texel) : int((x + 3.0) / texel)] = white
    return image * (1.0 + 0.05 * tex.mottle(rng, h, w, texel, (4.0,)))[..., None]


def _sky_wall(rng: np.random.Generator, h: int, w: int, texel: float, distance: float) -> np.ndarray:
    """A wall of the sky box: sky by elevation, and at its foot the hazy silhouettes of distant
    buildings and trees."""
    height = (h - np.arange(h, dtype=np.float32)[:, None] - 0.5) * texel
    along = (np.arange(w, dtype=np.float32)[None, :] + 0.5) * texel - w * texel / 2
    image = tex.sky(np.degrees(np.arctan2(height, np.hypot(distance, along))))
    x = 0.0
    while x < w * texel:
        width = rng.uniform(8.0, 45.0)
        top = rng.uniform(4.0, 35.0) if rng.random() < 0.6 else rng.uniform(6.0, 14.0)
        trees = top < 14.0 and rng.random() < 0.5
        cols = slice(int(x / texel), min(w, int((x + width) / texel)))
        n = cols.stop - cols.start
        if trees:
            skyline = top + 2.0 * tex.smooth_noise(rng, 1, max(n, 2), 6.0 / texel)[0, :n]
            colour = np.array([80, 100, 85], np.float32)
        else:
            skyline = np.full(n, top, np.float32)
            colour = np.array([130, 128, 125], np.float32) * rng.uniform(0.85, 1.1)
        haze = 0.55 * tex.sky(np.zeros(1))[0] + 0.45 * colour
        inside = height[:, :1] < skyline[None, :]
        image[:, cols][inside] = haze
        x += width + (rng.uniform(0.0, 20.0) if rng.random() < 0.3 else 0.0)
    return image


def _sky_ceiling(h: int, w: int, texel: float, hx: float, hy: float, height: float) -> np.ndarray:
    """The sky box's roof, by the elevation each texel is seen at from the street's middle
    (columns run along +x, rows along +y, from the corner at -x, -y)."""
    y = (np.arange(h, dtype=np.float32)[:, None] + 0.5) * texel - hy
    x = (np.arange(w, dtype=np.float32)[None, :] + 0.5) * texel - hx
    return tex.sky(np.degrees(np.arctan2(height, np.hypot(x, y))))
