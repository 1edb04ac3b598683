"""Top view of the env: map, robot, rays, path, goal and a policy's overlay (pure numpy raster).

Drawing lives here, apart from the models. :func:`draw_frame` returns an
``(H, W, 3)`` uint8 image with North up and East to the right, needing no display and no
plotting library; :class:`HumanWindow` shows frames with matplotlib, imported only when
``render_mode="human"`` is used (the ``viz`` extra).

Colours: unobserved space grey, observed free space white, raw returns black, the path blue,
LIDAR rays and returns red, the goal green, the robot's footprint orange (its fused pose as a
cyan dot), a policy's overlay magenta.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:
    from corobot_env.worlds.world import World


F64 = npt.NDArray[np.float64]
Image = npt.NDArray[np.uint8]

UNKNOWN, FREE, OCCUPIED = (150, 150, 150), (248, 248, 248), (20, 20, 20)
PATH, RAY, GOAL, ROBOT, FUSED, OVERLAY = (
    (40, 90, 220),
    (230, 40, 40),
    (20, 170, 60),
    (245, 150, 20),
    (0, 200, 220),
    (200, 0, 200),
)


@dataclass(frozen=True)
class View:
    """A square window onto the N-E plane.

    Attributes:
        centre_ne: window centre, m NED.
        size_m: side length, m.
        px: side length, pixels.
    """

    centre_ne: tuple[float, float]
    size_m: float
    px: int

    @property
    def m_per_px(self) -> float:
        """Metres per pixel."""
        return self.size_m / self.px

    def to_px(self, ne: npt.ArrayLike) -> F64:
        """(..., 2) N-E (m) → (..., 2) fractional (row, col), row 0 at the North edge."""
        p = np.asarray(ne, dtype=np.float64)
        half = 0.5 * self.size_m
        row = (self.centre_ne[0] + half - p[..., 0]) / self.m_per_px
        col = (p[..., 1] - (self.centre_ne[1] - half)) / self.m_per_px
        return np.stack([row, col], axis=-1)


@dataclass
class Scene:
    """What one frame shows (all positions N-E m, yaw rad clockwise from North).

    Attributes:
        pose: true robot pose ``[N, E, yaw]``.
        footprint_body: (4, 2) footprint corners, body frame (x forward, y right), m.
        goal_ne: goal position.
        goal_radius_m: drawn goal radius.
        path_ne: (T, 2) the true path so far.
        ray_origin_ne: (2,) the LIDAR's position.
        hits_ne: (K, 2) valid returns of the latest scan.
        fused_ne: (2,) the fused position estimate (None: not drawn).
        overlay_ne: (M, 2) a policy's overlay points (None: none).
    """

    pose: F64
    footprint_body: F64
    goal_ne: F64
    goal_radius_m: float
    path_ne: F64
    ray_origin_ne: F64
    hits_ne: F64
    fused_ne: F64 | None = None
    overlay_ne: F64 | None = None
    extras: dict[str, Any] = field(default_factory=dict)


def map_layer(
    occupied: npt.NDArray[np.bool_],
    free: npt.NDArray[np.bool_],
    origin_ne: F64,
    resolution_m: float,
    view: View,
) -> Image:
    """The map seen through ``view`` (nearest cell per pixel; unobserved outside the grid)."""
    rows = np.arange(view.px) + 0.5
    half = 0.5 * view.size_m
    n = view.centre_ne[0] + half - rows * view.m_per_px
    e = view.centre_ne[1] - half + rows * view.m_per_px
    i = np.floor((n - origin_ne[0]) / resolution_m).astype(np.int64)
    j = np.floor((e - origin_ne[1]) / resolution_m).astype(np.int64)
    ok_i = (i >= 0) & (i < occupied.shape[0])
    ok_j = (j >= 0) & (j < occupied.shape[1])
    ii, jj = np.clip(i, 0, occupied.shape[0] - 1), np.clip(j, 0, occupied.shape[1] - 1)
    inside = ok_i[:, None] & ok_j[None, :]
    occ = occupied[np.ix_(ii, jj)] & inside
    fr = free[np.ix_(ii, jj)] & inside
    if view.m_per_px > 1.5 * resolution_m:  # keep thin walls visible when zoomed out
        occ |= _any_in_pixel(occupied, origin_ne, resolution_m, view)
    img = np.empty((view.px, view.px, 3), dtype=np.uint8)
    img[:] = UNKNOWN
    img[fr] = FREE
    img[occ] = OCCUPIED
    return img


def _any_in_pixel(
    occupied: npt.NDArray[np.bool_], origin_ne: F64, resolution_m: float, view: View
) -> npt.NDArray[np.bool_]:
    """Pixels (px, px) holding any occupied cell (max-pooling of the cells they cover)."""
    i, j = np.nonzero(occupied)
    centres = np.stack(
        [origin_ne[0] + (i + 0.5) * resolution_m, origin_ne[1] + (j + 0.5) * resolution_m], -1
    )
    rc = np.floor(view.to_px(centres)).astype(np.int64)
    ok = (rc[:, 0] >= 0) & (rc[:, 0] < view.px) & (rc[:, 1] >= 0) & (rc[:, 1] < view.px)
    out = np.zeros((view.px, view.px), dtype=bool)
    out[rc[ok, 0], rc[ok, 1]] = True
    return out


def _plot(img: Image, rc: F64, colour: tuple[int, int, int], radius: int = 0) -> None:
    """Paint fractional (row, col) points (K, 2), as squares of ``2·radius + 1`` pixels."""
    if rc.size == 0:
        return
    base = np.floor(rc).astype(np.int64).reshape(-1, 2)
    offs = np.arange(-radius, radius + 1)
    di, dj = np.meshgrid(offs, offs, indexing="ij")
    pts = (base[:, None, :] + np.stack([di.ravel(), dj.ravel()], -1)[None]).reshape(-1, 2)
    h, w = img.shape[:2]
    ok = (pts[:, 0] >= 0) & (pts[:, 0] < h) & (pts[:, 1] >= 0) & (pts[:, 1] < w)
    img[pts[ok, 0], pts[ok, 1]] = colour


def _segments(a: F64, b: F64) -> F64:
    """Points every half pixel along segments a → b ((K, 2) each, in pixels)."""
    a, b = np.atleast_2d(a), np.atleast_2d(b)
    n = np.maximum(np.ceil(2.0 * np.abs(b - a).max(axis=1)), 1).astype(np.int64) + 1
    seg = np.repeat(np.arange(a.shape[0]), n)
    k = np.arange(seg.size) - np.repeat(np.cumsum(n) - n, n)
    t = k / np.repeat(n - 1, n).clip(min=1)
    return a[seg] + t[:, None] * (b - a)[seg]


def _fill_convex(img: Image, corners_rc: F64, colour: tuple[int, int, int]) -> None:
    """Fill a convex polygon given by its corners (K, 2) in pixels (either winding)."""
    lo = np.floor(corners_rc.min(axis=0)).astype(np.int64)
    hi = np.ceil(corners_rc.max(axis=0)).astype(np.int64)
    r, c = np.mgrid[lo[0] : hi[0] + 1, lo[1] : hi[1] + 1]
    p = np.stack([r.ravel() + 0.5, c.ravel() + 0.5], -1)
    edges = np.roll(corners_rc, -1, axis=0) - corners_rc
    rel = p[:, None, :] - corners_rc[None]
    cross = edges[None, :, 0] * rel[..., 1] - edges[None, :, 1] * rel[..., 0]
    inside = np.all(cross >= 0, axis=1) | np.all(cross <= 0, axis=1)
    _plot(img, p[inside], colour)


def _disc(centre_rc: F64, radius_px: float) -> F64:
    r = max(radius_px, 1.0)
    g = np.arange(-np.ceil(r), np.ceil(r) + 1)
    di, dj = np.meshgrid(g, g, indexing="ij")
    keep = di**2 + dj**2 <= r * r
    return np.stack([di[keep], dj[keep]], -1) + centre_rc


def draw_frame(base: Image, view: View, scene: Scene, ray_stride: int = 6) -> Image:
    """Draw ``scene`` over a copy of the map layer ``base`` (from :func:`map_layer`).

    Args:
        base: (px, px, 3) map layer for ``view``.
        view: the window.
        scene: what to draw.
        ray_stride: draw every ``ray_stride``-th ray as a line (all returns as dots).
    """
    img = base.copy()
    if scene.path_ne.shape[0] > 1:
        path = view.to_px(scene.path_ne)
        _plot(img, _segments(path[:-1], path[1:]), PATH)
    if scene.hits_ne.shape[0]:
        hits = view.to_px(scene.hits_ne)
        origin = np.broadcast_to(view.to_px(scene.ray_origin_ne), hits[::ray_stride].shape)
        _plot(img, _segments(origin, hits[::ray_stride]), (250, 170, 170))
        _plot(img, hits, RAY, radius=1)
    goal_rc = view.to_px(scene.goal_ne)
    _plot(img, _disc(goal_rc, scene.goal_radius_m / view.m_per_px), GOAL)
    if scene.overlay_ne is not None and len(scene.overlay_ne):
        ov = view.to_px(np.asarray(scene.overlay_ne, dtype=np.float64)[:, :2])
        if ov.shape[0] > 1:
            _plot(img, _segments(ov[:-1], ov[1:]), OVERLAY)
        _plot(img, ov, OVERLAY, radius=2)
    n, e, yaw = scene.pose
    c, s = np.cos(yaw), np.sin(yaw)
    fx, fy = scene.footprint_body[:, 0], scene.footprint_body[:, 1]
    corners = np.stack([n + c * fx - s * fy, e + s * fx + c * fy], -1)
    _fill_convex(img, view.to_px(corners), ROBOT)
    nose = view.to_px([n + c * fx.max(), e + s * fx.max()])
    _plot(img, _segments(view.to_px([n, e]), nose), OCCUPIED)
    if scene.fused_ne is not None:  # the EKF's position, one pixel on top of the robot
        _plot(img, view.to_px(scene.fused_ne), FUSED)
    return img


def scan_hits(pose: F64, ranges: Any, valid: Any, lidar: Any) -> tuple[F64, F64]:
    """The LIDAR's position (2,) and its valid returns (K, 2), N-E m, for a scan at ``pose``.

    ``ranges``/``valid`` are in DESIGN.md's scan order; ``lidar`` is the
    :class:`~corobot_env.envs.lidar.LidarParams` (beam angles, mount).
    """
    from corobot_env.envs.lidar import beam_angles

    c, s = np.cos(pose[2]), np.sin(pose[2])
    mx, my = lidar.mount_x_m, lidar.mount_y_m
    origin = np.asarray(pose[:2], dtype=np.float64) + np.array([c * mx - s * my, s * mx + c * my])
    psi = pose[2] - beam_angles(lidar) + lidar.mount_yaw_rad  # NED heading of each beam
    ok = np.asarray(valid) > 0
    r = np.asarray(ranges, dtype=np.float64)[ok]
    return origin, origin + np.stack([r * np.cos(psi[ok]), r * np.sin(psi[ok])], -1)


class TopView:
    """Frames of one world: a window of ``size_m`` (m) around the robot, or the whole world.

    Args:
        world: a :class:`~corobot_env.worlds.World` (its truth and observed free space).
        size_m: window side, m; None shows the whole world.
        px: frame side, pixels.
    """

    def __init__(self, world: World, size_m: float | None, px: int) -> None:
        self.world, self.size_m, self.px = world, size_m, px
        self._base: tuple[View, Image] | None = None

    def view(self, centre_ne: Any) -> View:
        """The window for a robot at ``centre_ne`` (N, E m)."""
        if self.size_m is None:
            (n0, n1), (e0, e1) = self.world.truth.extent_ne
            return View(((n0 + n1) / 2, (e0 + e1) / 2), max(n1 - n0, e1 - e0), self.px)
        return View((float(centre_ne[0]), float(centre_ne[1])), self.size_m, self.px)

    def frame(self, scene: Scene) -> Image:
        """The (px, px, 3) uint8 frame of ``scene`` (map layer cached per view)."""
        view = self.view(scene.pose[:2])
        if self._base is None or self._base[0] != view:
            g = self.world.truth
            layer = map_layer(g.occupied, self.world.free, g.origin_ne, g.resolution_m, view)
            self._base = (view, layer)
        return draw_frame(self._base[1], view, scene)


class HumanWindow:
    """A matplotlib window that shows frames (``render_mode="human"``); lazy import."""

    def __init__(self, title: str = "Corobot-RHC-v0") -> None:
        try:
            import matplotlib.pyplot as plt
        except ImportError as exc:  # pragma: no cover - matplotlib is in the viz extra
            from corobot_env.envs.errors import EnvError

            raise EnvError(
                'render_mode="human" needs matplotlib: pip install "corobot-env[viz]"'
            ) from exc
        self._plt = plt
        self._fig, self._ax = plt.subplots(num=title)
        self._ax.set_axis_off()
        self._im: Any = None

    def show(self, frame: Image) -> None:
        """Show one frame (non-blocking; with a headless backend it only draws)."""
        if self._im is None:
            self._im = self._ax.imshow(frame)
        else:
            self._im.set_data(frame)
        self._fig.canvas.draw_idle()
        self._plt.pause(0.001)

    def close(self) -> None:
        """Close the window."""
        self._plt.close(self._fig)
