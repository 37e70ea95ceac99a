"""A tiny numpy rasteriser for the ``rgb_array`` render mode of the environments in ``envs/``.

No pygame, no anti-aliasing: each shape colours the pixels whose centres it covers. Pixel
coordinates have (0, 0) at the top-left corner of the image, x growing right and y growing
down; pixel ``(row, col)`` covers ``[col, col + 1) x [row, row + 1)``, so its centre is at
``(col + 0.5, row + 0.5)``. Floats are allowed everywhere. :class:`Viewport` maps world
coordinates (y growing up) to pixels.

Example::

    canvas = Canvas(600, 400)
    view = Viewport((-1.0, -1.0), (1.0, 1.0), 600, 400, margin=10)
    canvas.circle(view.to_pixels(0.0, 0.0), radius=view.scale * 0.2, color=(200, 0, 0))
    frame = canvas.image()  # uint8, shape (400, 600, 3)
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

Color = Sequence[int]
Point = Sequence[float]


class Canvas:
    """An RGB image to draw lines, circles, polygons and rectangles on, in pixel coordinates."""

    def __init__(self, width: int, height: int, background: Color = (255, 255, 255)):
        if int(width) <= 0 or int(height) <= 0:
            raise ValueError(f"Canvas needs a positive size, got width={width}, height={height}.")
        self.width = int(width)
        self.height = int(height)
        self._pixels = np.empty((self.height, self.width, 3), dtype=np.uint8)
        self._pixels[:] = _as_color(background)

    def image(self) -> np.ndarray:
        """A copy of the picture: uint8, shape ``(height, width, 3)``."""
        return self._pixels.copy()

    def line(self, p0: Point, p1: Point, color: Color, width: float = 1) -> None:
        """A segment from ``p0`` to ``p1``, ``width`` pixels thick (at least one pixel)."""
        (x0, y0), (x1, y1) = _as_point(p0), _as_point(p1)
        half = max(float(width), 1.0) / 2.0
        window = self._window(min(x0, x1) - half, min(y0, y1) - half, max(x0, x1) + half, max(y0, y1) + half)
        if window is None:
            return
        rows, cols, xs, ys = window
        dx, dy = x1 - x0, y1 - y0
        length_sq = dx * dx + dy * dy
        # Parameter of the closest point on the segment, clamped to its end points.
        t = (
            np.zeros_like(xs)
            if length_sq == 0.0
            else np.clip(((xs - x0) * dx + (ys - y0) * dy) / length_sq, 0, 1)
        )
        distance_sq = (xs - (x0 + t * dx)) ** 2 + (ys - (y0 + t * dy)) ** 2
        # A band one pixel wide holds a pixel centre in every column and row, so no gaps.
        self._paint(rows, cols, distance_sq <= half**2, color)

    def polyline(self, points: Sequence[Point] | np.ndarray, color: Color, width: float = 1) -> None:
        """Segments joining consecutive ``points`` (open: the last point is not joined to the first)."""
        points = [_as_point(p) for p in points]
        for p0, p1 in zip(points[:-1], points[1:], strict=False):
            self.line(p0, p1, color, width)

    def circle(self, center: Point, radius: float, color: Color, fill: bool = True, width: float = 1) -> None:
        """A disc (``fill=True``) or a ring ``width`` pixels thick around ``center``."""
        cx, cy = _as_point(center)
        radius = float(radius)
        half = max(float(width), 1.0) / 2.0
        reach = radius + (0.0 if fill else half)
        window = self._window(cx - reach, cy - reach, cx + reach, cy + reach)
        if window is None:
            return
        rows, cols, xs, ys = window
        distance = np.hypot(xs - cx, ys - cy)
        mask = distance <= max(radius, 0.5) if fill else np.abs(distance - radius) <= half
        self._paint(rows, cols, mask, color)

    def polygon(self, points: Sequence[Point], color: Color) -> None:
        """A filled polygon, convex or not (even-odd rule), given its corners in order."""
        corners = np.array([_as_point(p) for p in points], dtype=np.float64).reshape(-1, 2)
        if len(corners) < 3:
            raise ValueError(f"A polygon needs at least 3 points, got {len(corners)}.")
        low, high = corners.min(axis=0), corners.max(axis=0)
        window = self._window(low[0], low[1], high[0], high[1])
        if window is None:
            return
        rows, cols, xs, ys = window
        inside = np.zeros(xs.shape, dtype=bool)
        # Ray casting to the right: count the edges that cross each pixel centre's row.
        for (ax, ay), (bx, by) in zip(corners, np.roll(corners, -1, axis=0), strict=True):
            if ay == by:
                continue
            crosses = (ay > ys) != (by > ys)
            x_cross = ax + (ys - ay) * (bx - ax) / (by - ay)
            inside ^= crosses & (xs < x_cross)
        self._paint(rows, cols, inside, color)

    def rect(self, p0: Point, p1: Point, color: Color, fill: bool = True) -> None:
        """An axis-aligned rectangle with opposite corners ``p0`` and ``p1`` (outline if not ``fill``)."""
        (x0, y0), (x1, y1) = _as_point(p0), _as_point(p1)
        if not fill:
            self.polyline([(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)], color)
            return
        window = self._window(min(x0, x1), min(y0, y1), max(x0, x1), max(y0, y1))
        if window is None:
            return
        rows, cols, xs, ys = window
        mask = (xs >= min(x0, x1)) & (xs <= max(x0, x1)) & (ys >= min(y0, y1)) & (ys <= max(y0, y1))
        self._paint(rows, cols, mask, color)

    def _window(self, x_low: float, y_low: float, x_high: float, y_high: float):
        """Pixel rows, columns and centre coordinates of the image part inside a bounding box."""
        col0, col1 = max(int(np.floor(x_low)), 0), min(int(np.ceil(x_high)) + 1, self.width)
        row0, row1 = max(int(np.floor(y_low)), 0), min(int(np.ceil(y_high)) + 1, self.height)
        if col0 >= col1 or row0 >= row1:
            return None
        ys, xs = np.mgrid[row0:row1, col0:col1].astype(np.float64) + 0.5
        return slice(row0, row1), slice(col0, col1), xs, ys

    def _paint(self, rows: slice, cols: slice, mask: np.ndarray, color: Color) -> None:
        self._pixels[rows, cols][mask] = _as_color(color)


class Viewport:
    """Maps world coordinates (y up) in the box ``world_low``..``world_high`` to pixel coordinates.

    The box fills ``width x height`` pixels less ``margin`` on every side. With
    ``keep_aspect=True`` both axes share one scale (circles stay round) and the box is centred.
    """

    def __init__(
        self,
        world_low: Point,
        world_high: Point,
        width: int,
        height: int,
        margin: float = 0,
        keep_aspect: bool = True,
    ):
        (x_low, y_low), (x_high, y_high) = _as_point(world_low), _as_point(world_high)
        if not (x_high > x_low and y_high > y_low):
            raise ValueError(
                f"Viewport needs world_high > world_low on both axes, got {world_low} and {world_high}."
            )
        usable_width, usable_height = width - 2.0 * margin, height - 2.0 * margin
        if usable_width <= 0 or usable_height <= 0:
            raise ValueError(f"margin={margin} leaves no room in a {width}x{height} image.")
        self.x_scale = usable_width / (x_high - x_low)
        self.y_scale = usable_height / (y_high - y_low)
        if keep_aspect:
            self.x_scale = self.y_scale = min(self.x_scale, self.y_scale)
        # Centre the world box in the image (matters only when the aspect is kept).
        self._x_offset = (width - self.x_scale * (x_high - x_low)) / 2.0 - self.x_scale * x_low
        self._y_offset = (height - self.y_scale * (y_high - y_low)) / 2.0 + self.y_scale * y_high

    @property
    def scale(self) -> float:
        """Pixels per world unit along x (the only scale when the aspect is kept)."""
        return self.x_scale

    def to_pixels(self, x, y):
        """Pixel coordinates ``(px, py)`` of the world point ``(x, y)``; arrays work elementwise."""
        px = self._x_offset + self.x_scale * np.asarray(x, dtype=np.float64)
        py = self._y_offset - self.y_scale * np.asarray(y, dtype=np.float64)
        return px, py

    def points_to_pixels(self, points) -> np.ndarray:
        """An ``(n, 2)`` array of world points as an ``(n, 2)`` array of pixel points."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        px, py = self.to_pixels(points[:, 0], points[:, 1])
        return np.column_stack([px, py])


def _as_point(point: Point) -> tuple[float, float]:
    x, y = point
    return float(x), float(y)


def _as_color(color: Color) -> np.ndarray:
    rgb = np.asarray(color, dtype=np.int64).reshape(-1)
    if rgb.shape != (3,) or rgb.min() < 0 or rgb.max() > 255:
        raise ValueError(f"A color is three integers in 0..255, got {color!r}.")
    return rgb.astype(np.uint8)
