"""Top-down pygame renderer of the roundabout world, and a GIF writer.

pygame and imageio are optional (``pip install "roundabout-env[render]"``): they are imported
only when a :class:`Renderer` is built or :func:`save_gif` is called, so ``import
roundabout_env`` never needs them.

View: by default a square of ``+-60 m`` around the ring centre (``view_radius=60``), which
shows the whole ring, the curb fillets, the yield lines and about 30 m of every arm; at
720 x 720 pixels that is 6 px/m, so a 4.5 m x 1.8 m vehicle is 27 x 11 px and its label
is readable. The arms (about ``+-93 m`` long) are cut at the border; a vehicle whose centre
lies beyond the border is shown as a small triangle on the border pointing towards it.
``view_radius=None`` shows the whole map instead.

Drawing: the static background (grass, asphalt, island, lane markings, legend) is
rasterised once per road, size and view, with the drivable area classified by
:func:`roundabout_env.geometry.point_drivable` itself at twice the resolution and then
smoothed down, so it matches the simulator's off-road test exactly. Each frame blits it and
draws the vehicles as rotated rectangles (CAVs blue, HDVs orange, collided red, off-road
magenta; collided and off-road vehicles stay where they left the world), their labels
(``c<agent>`` for CAVs, ``h<slot>`` for HDVs) and a header with the time and counts.
"""

from __future__ import annotations

import math
import os
from functools import lru_cache
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any

import numpy as np
from numba import njit

from roundabout_env.config import Params, RoadConfig
from roundabout_env.geometry import (
    DA_R_ISLAND,
    DA_R_OUTER,
    DA_X_END,
    ENTRY_LINE,
    EXIT_LINE,
    N_ARMS,
    N_LANES,
    SEG_H0,
    SEG_LEN,
    SEG_X0,
    SEG_Y0,
    Geometry,
    build_geometry,
    point_drivable,
    seg_id,
    seg_pose,
)
from roundabout_env.state import (
    ACTIVE,
    COLLIDED,
    EXITED,
    F_PSI,
    F_X,
    F_Y,
    I_AGENT,
    I_IS_CAV,
    I_STATUS,
    OFFROAD,
    WAITING,
    WorldState,
)

if TYPE_CHECKING:
    import pygame

RENDER_MODES = ("rgb_array", "human")
INSTALL_HINT = 'pip install "roundabout-env[render]"'

GRASS = (104, 150, 76)
ISLAND = (62, 128, 54)
ASPHALT = (92, 92, 96)
MARKING = (236, 236, 236)
CAV_COLOR = (36, 110, 235)
HDV_COLOR = (245, 146, 28)
COLLIDED_COLOR = (225, 30, 30)
OFFROAD_COLOR = (200, 40, 200)
OUTLINE = (20, 20, 24)
WINDSCREEN = (210, 225, 240)
TEXT = (255, 255, 255)
TEXT_SHADOW = (0, 0, 0)

SUPERSAMPLE = 2  # the background is drawn at this multiple of the output size
MARKING_WIDTH = 0.25  # lane divider width [m]
CENTRE_LINE_WIDTH = 0.35  # solid centre line width [m]
YIELD_WIDTH = 0.5  # yield line thickness [m]
DASH_ON = 3.0  # dash length [m]
DASH_OFF = 3.0  # gap between dashes [m]
WHOLE_MAP_MARGIN = 2.0  # border around the arm ends when the whole map is shown [m]


def _import_pygame() -> ModuleType:
    """Import pygame quietly, or explain how to install it."""
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    try:
        import pygame
    except ImportError as exc:
        raise ImportError(f"rendering needs pygame: {INSTALL_HINT}") from exc
    return pygame


@njit(cache=True)
def _classify_pixels(drivable: np.ndarray, fillets: np.ndarray, x0: float, y0: float,
                     step: float, width: int, height: int) -> np.ndarray:
    """Class of each pixel centre: 0 grass, 1 drivable, 2 island.

    Pixel ``(row, col)`` has its centre at ``(x0 + (col + 0.5) step, y0 - (row + 0.5) step)``.
    """
    out = np.zeros((height, width), dtype=np.uint8)
    r_island = drivable[DA_R_ISLAND]
    for row in range(height):
        y = y0 - (row + 0.5) * step
        for col in range(width):
            x = x0 + (col + 0.5) * step
            if point_drivable(drivable, fillets, x, y):
                out[row, col] = 1
            elif x * x + y * y < r_island * r_island:
                out[row, col] = 2
    return out


class _View:
    """World-to-screen transform: the ring centre at the image centre, y pointing up."""

    def __init__(self, size: tuple[int, int], half_extent: float) -> None:
        self.width, self.height = size
        self.scale = min(size) / (2.0 * half_extent)  # [px/m]
        self.cx = 0.5 * self.width
        self.cy = 0.5 * self.height

    def to_screen(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Screen coordinates [px] of world points [m]."""
        return self.cx + x * self.scale, self.cy - y * self.scale

    def scaled(self, factor: int) -> _View:
        """The same view on an image ``factor`` times larger."""
        return _View((self.width * factor, self.height * factor),
                     min(self.width, self.height) / (2.0 * self.scale))


def _half_extent(geo: Geometry, view_radius: float | None) -> float:
    if view_radius is None:
        return float(geo.drivable[DA_X_END]) + WHOLE_MAP_MARGIN
    return float(view_radius)


@lru_cache(maxsize=8)
def _background_classes(road: RoadConfig, size: tuple[int, int],
                        view_radius: float | None) -> np.ndarray:
    """Read-only ``[SUPERSAMPLE * H, SUPERSAMPLE * W]`` pixel classes of the background."""
    geo = build_geometry(road)
    view = _View(size, _half_extent(geo, view_radius)).scaled(SUPERSAMPLE)
    step = 1.0 / view.scale
    out = _classify_pixels(geo.drivable, geo.fillets, -view.cx * step, view.cy * step, step,
                           view.width, view.height)
    out.setflags(write=False)
    return out


def _entry_start_x(geo: Geometry, k: int) -> float:
    """Arm-frame x where the entry lines of arm ``k`` start [m]."""
    row = geo.seg[seg_id(ENTRY_LINE, k, 0)]
    alpha = row[SEG_H0] - math.pi
    return float(row[SEG_X0] * math.cos(alpha) + row[SEG_Y0] * math.sin(alpha))


def _marking_paths(geo: Geometry) -> tuple[list[np.ndarray], list[np.ndarray],
                                           list[np.ndarray]]:
    """World polylines ``[P, 2]`` of the lane markings.

    Returns:
        ``(dashed, solid, yield_bars)``: the dashed lane dividers (ring, entry and exit
        lanes), the solid centre lines between the entry and exit carriageways, and one
        two-point bar across each entry lane at the start of its entry arc.
    """
    seg = geo.seg
    w = geo.lane_width
    r_div = float(geo.ring_radius[0] + 0.5 * w)
    ang = np.linspace(0.0, 2.0 * math.pi, 721)
    dashed = [np.column_stack([r_div * np.cos(ang), r_div * np.sin(ang)])]
    solid: list[np.ndarray] = []
    bars: list[np.ndarray] = []

    def along(sid: int, s0: float, s1: float, e: float) -> np.ndarray:
        return np.array([seg_pose(seg, sid, s0, e)[:2], seg_pose(seg, sid, s1, e)[:2]])

    r_outer = float(geo.drivable[DA_R_OUTER])
    for k in range(N_ARMS):
        x_start = _entry_start_x(geo, k)
        extra = float(geo.drivable[DA_X_END]) - x_start  # strip beyond the line starts
        entry0, entry1 = seg_id(ENTRY_LINE, k, 0), seg_id(ENTRY_LINE, k, 1)
        exit0, exit1 = seg_id(EXIT_LINE, k, 0), seg_id(EXIT_LINE, k, 1)
        # Entry divider: right edge of entry lane 0, from the arm end to lane 1's yield line.
        dashed.append(along(entry0, -extra, seg[entry1, SEG_LEN], 0.5 * w))
        # Exit divider: right edge of exit lane 0, from where exit lane 1 starts.
        len0 = seg[exit0, SEG_LEN]
        dashed.append(along(exit0, len0 - seg[exit1, SEG_LEN], len0 + extra, 0.5 * w))
        # Centre line: left edge of entry lane 0, from the arm end to the ring's outer edge.
        solid.append(along(entry0, -extra, x_start - r_outer, -0.5 * w))
        for j in range(N_LANES):
            heading = seg[seg_id(ENTRY_LINE, k, j), SEG_H0]
            normal = np.array([math.sin(heading), -math.cos(heading)])  # to the right
            half = 0.5 * w - 0.1
            centre = geo.yield_line_xy[k, j]
            bars.append(np.array([centre - half * normal, centre + half * normal]))
    return dashed, solid, bars


def _dash_pieces(path: np.ndarray, on: float, off: float) -> list[np.ndarray]:
    """Split a world polyline ``[P, 2]`` into dashes ``on`` long with ``off`` gaps [m]."""
    steps = np.hypot(*np.diff(path, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(steps)])
    period = on + off
    n_dash = max(1, round(s[-1] / period))
    period = s[-1] / n_dash
    on = period * on / (on + off)
    pieces = []
    for d in range(n_dash):
        s_lo = d * period + 0.5 * (period - on)
        inner = s[(s > s_lo) & (s < s_lo + on)]
        ss = np.concatenate([[s_lo], inner, [s_lo + on]])
        pieces.append(np.column_stack([np.interp(ss, s, path[:, 0]),
                                       np.interp(ss, s, path[:, 1])]))
    return pieces


class Renderer:
    """Draws :class:`~roundabout_env.state.WorldState` frames as RGB arrays or in a window.

    Args:
        params: world parameters (road geometry and vehicle footprint).
        size: ``(width, height)`` of the image [px]; frames are ``[height, width, 3]``.
        render_mode: ``"rgb_array"`` (offscreen) or ``"human"`` (also shown in a window).
        fps: frame rate of the ``"human"`` window [1/s].
        view_radius: half side of the square view around the ring centre [m] (fitted to
            the shorter image side), or ``None`` for the whole map.

    Raises:
        ImportError: pygame is not installed.
        ValueError: unknown render mode, or a non-positive size, fps or view radius.
    """

    def __init__(self, params: Params, size: tuple[int, int] = (720, 720),
                 render_mode: str = "rgb_array", fps: float = 5,
                 view_radius: float | None = 60.0) -> None:
        if render_mode not in RENDER_MODES:
            raise ValueError(f"unknown render_mode {render_mode!r}; expected one of "
                             f"{RENDER_MODES}")
        size = (int(size[0]), int(size[1]))
        if min(size) <= 0:
            raise ValueError(f"invalid size {size!r}: expected two positive integers")
        if fps <= 0:
            raise ValueError(f"invalid fps {fps!r}: expected a number > 0")
        if view_radius is not None and view_radius <= 0:
            raise ValueError(f"invalid view_radius {view_radius!r}: expected > 0 or None")
        if render_mode == "rgb_array" and not (os.environ.get("DISPLAY")
                                               or os.environ.get("WAYLAND_DISPLAY")):
            os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
        self._pg = _import_pygame()
        self._pg.font.init()
        self.params = params
        self.size = size
        self.render_mode = render_mode
        self.fps = fps
        self.view_radius = view_radius
        self.geometry = build_geometry(params.road)
        self.view = _View(size, _half_extent(self.geometry, view_radius))
        scale = self.view.scale
        self._label_font = self._pg.font.Font(None, max(14, round(2.8 * scale)))
        self._header_font = self._pg.font.Font(None, 22)
        self._labels: dict[str, pygame.Surface] = {}
        self._background = self._draw_background()
        self._frame = self._pg.Surface(size)
        self._window: pygame.Surface | None = None
        self._clock = self._pg.time.Clock()

    def world_to_screen(self, x: float, y: float) -> tuple[float, float]:
        """Screen position ``(column, row)`` [px] of the world point ``(x, y)`` [m]."""
        px, py = self.view.to_screen(np.asarray(x), np.asarray(y))
        return float(px), float(py)

    # -- static background --------------------------------------------------------------

    def _draw_background(self) -> pygame.Surface:
        pg = self._pg
        big_view = self.view.scaled(SUPERSAMPLE)
        classes = _background_classes(self.params.road, self.size, self.view_radius)
        palette = np.array([GRASS, ASPHALT, ISLAND], dtype=np.uint8)
        big = pg.surfarray.make_surface(palette[classes].transpose(1, 0, 2))
        dashed, solid, bars = _marking_paths(self.geometry)
        line_px = max(1, round(MARKING_WIDTH * big_view.scale))
        for path in dashed:
            for piece in _dash_pieces(path, DASH_ON, DASH_OFF):
                self._polyline(big, big_view, piece, line_px)
        for path in solid:
            self._polyline(big, big_view, path, max(1, round(CENTRE_LINE_WIDTH * big_view.scale)))
        for bar in bars:
            self._polyline(big, big_view, bar, max(1, round(YIELD_WIDTH * big_view.scale)))
        background = pg.transform.smoothscale(big, self.size)
        self._draw_legend(background)
        return background

    def _polyline(self, surface: pygame.Surface, view: _View, path: np.ndarray,
                  width: int) -> None:
        px, py = view.to_screen(path[:, 0], path[:, 1])
        self._pg.draw.lines(surface, MARKING, False, np.column_stack([px, py]).tolist(), width)

    def _draw_legend(self, surface: pygame.Surface) -> None:
        entries = (("CAV", CAV_COLOR), ("HDV", HDV_COLOR), ("collided", COLLIDED_COLOR),
                   ("off-road", OFFROAD_COLOR))
        font = self._header_font
        line_h = font.get_linesize()
        box_w = 12 + 18 + max(font.size(name)[0] for name, _ in entries) + 8
        box_h = 8 + line_h * len(entries)
        x0 = 6
        y0 = self.size[1] - box_h - 6
        self._panel(surface, x0, y0, box_w, box_h)
        for n, (name, color) in enumerate(entries):
            y = y0 + 4 + n * line_h
            self._pg.draw.rect(surface, color, (x0 + 8, y + 3, 14, line_h - 8))
            self._pg.draw.rect(surface, OUTLINE, (x0 + 8, y + 3, 14, line_h - 8), 1)
            surface.blit(font.render(name, True, TEXT), (x0 + 30, y + 2))

    def _panel(self, surface: pygame.Surface, x: int, y: int, w: int, h: int) -> None:
        panel = self._pg.Surface((w, h), self._pg.SRCALPHA)
        panel.fill((0, 0, 0, 150))
        surface.blit(panel, (x, y))

    # -- per frame ----------------------------------------------------------------------

    def draw(self, state: WorldState, info: dict[str, Any] | None = None) -> np.ndarray:
        """Draw one frame.

        Args:
            state: the world to draw; active, collided and off-road vehicles are shown.
            info: optional extra header lines, one ``key: value`` per entry.

        Returns:
            ``[height, width, 3]`` uint8 RGB image.
        """
        pg = self._pg
        frame = self._frame
        frame.blit(self._background, (0, 0))
        self._draw_vehicles(frame, state)
        self._draw_header(frame, state, info)
        if self.render_mode == "human":
            self._show(frame)
        out = np.empty((self.size[1], self.size[0], 3), dtype=np.uint8)
        pixels = pg.surfarray.pixels3d(frame)  # a [W, H, 3] view that locks the surface
        out[...] = pixels.transpose(1, 0, 2)
        del pixels
        return out

    def _draw_vehicles(self, surface: pygame.Surface, state: WorldState) -> None:
        status = state.i[I_STATUS]
        idx = np.flatnonzero((status == ACTIVE) | (status == COLLIDED) | (status == OFFROAD))
        if idx.size == 0:
            return
        veh = self.params.vehicle
        x, y, psi = state.f[F_X, idx], state.f[F_Y, idx], state.f[F_PSI, idx]
        c, s = np.cos(psi), np.sin(psi)
        # Body corners, then the windscreen (a band behind the front), as fractions of the
        # half length and half width, in counter-clockwise order.
        body = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])
        screen = np.array([[0.62, 0.75], [0.38, 0.75], [0.38, -0.75], [0.62, -0.75]])
        shapes = np.concatenate([body, screen])
        lx = shapes[:, 0][None, :] * (0.5 * veh.length)
        ly = shapes[:, 1][None, :] * (0.5 * veh.width)
        wx = x[:, None] + lx * c[:, None] - ly * s[:, None]
        wy = y[:, None] + lx * s[:, None] + ly * c[:, None]
        px, py = self.view.to_screen(wx, wy)
        cx, cy = self.view.to_screen(x, y)
        pts = np.stack([px, py], axis=-1)
        outside: list[tuple[float, float, tuple[int, int, int], str]] = []
        for n, v in enumerate(idx):
            color = self._vehicle_color(state, int(v))
            label = self._label(state, int(v))
            if not (0.0 <= cx[n] < self.size[0] and 0.0 <= cy[n] < self.size[1]):
                outside.append((float(cx[n]), float(cy[n]), color, label))
                continue
            corners = pts[n, :4].tolist()
            self._pg.draw.polygon(surface, color, corners)
            self._pg.draw.polygon(surface, WINDSCREEN, pts[n, 4:].tolist())
            self._pg.draw.aalines(surface, OUTLINE, True, corners)
            image = self._label_image(label)
            top = float(py[n, :4].min())
            surface.blit(image, image.get_rect(midbottom=(round(cx[n]), round(top))))
        self._draw_markers(surface, outside)

    def _draw_markers(self, surface: pygame.Surface,
                      outside: list[tuple[float, float, tuple[int, int, int], str]]) -> None:
        """Triangles on the border pointing at vehicles outside the view, one label per spot.

        Args:
            surface: target.
            outside: ``(screen x, screen y, colour, label)`` of each vehicle outside.
        """
        w, h = self.size
        margin = 8.0
        spots: list[tuple[float, float, float, float, list[str]]] = []
        for sx, sy, color, label in outside:
            dx, dy = sx - self.view.cx, sy - self.view.cy
            t = min((0.5 * w - margin) / max(abs(dx), 1e-9),
                    (0.5 * h - margin) / max(abs(dy), 1e-9))
            bx, by = self.view.cx + t * dx, self.view.cy + t * dy
            norm = math.hypot(dx, dy)
            ux, uy = dx / norm, dy / norm
            tri = ((bx + 6 * ux, by + 6 * uy), (bx - 6 * ux - 5 * uy, by - 6 * uy + 5 * ux),
                   (bx - 6 * ux + 5 * uy, by - 6 * uy - 5 * ux))
            self._pg.draw.polygon(surface, color, tri)
            self._pg.draw.aalines(surface, OUTLINE, True, tri)
            for spot in spots:
                if math.hypot(spot[0] - bx, spot[1] - by) < 10.0:
                    spot[4].append(label)
                    break
            else:
                spots.append((bx, by, ux, uy, [label]))
        for bx, by, ux, uy, labels in spots:
            image = self._label_image(" ".join(labels))
            shift = 10.0 + 0.5 * (abs(ux) * image.get_width() + abs(uy) * image.get_height())
            surface.blit(image, image.get_rect(center=(round(bx - shift * ux),
                                                       round(by - shift * uy))))

    @staticmethod
    def _vehicle_color(state: WorldState, v: int) -> tuple[int, int, int]:
        status = state.i[I_STATUS, v]
        if status == COLLIDED:
            return COLLIDED_COLOR
        if status == OFFROAD:
            return OFFROAD_COLOR
        return CAV_COLOR if state.i[I_IS_CAV, v] == 1 else HDV_COLOR

    @staticmethod
    def _label(state: WorldState, v: int) -> str:
        if state.i[I_IS_CAV, v] == 1:
            return f"c{state.i[I_AGENT, v]}"
        return f"h{v}"

    def _label_image(self, text: str) -> pygame.Surface:
        """White ``text`` with a dark outline (cached)."""
        image = self._labels.get(text)
        if image is None:
            font = self._label_font
            fg = font.render(text, True, TEXT)
            shadow = font.render(text, True, TEXT_SHADOW)
            image = self._pg.Surface((fg.get_width() + 2, fg.get_height() + 2),
                                     self._pg.SRCALPHA)
            for ox, oy in ((0, 0), (2, 0), (0, 2), (2, 2), (1, 0), (0, 1), (2, 1), (1, 2)):
                image.blit(shadow, (ox, oy))
            image.blit(fg, (1, 1))
            self._labels[text] = image
        return image

    def _draw_header(self, surface: pygame.Surface, state: WorldState,
                     info: dict[str, Any] | None) -> None:
        st = state.i[I_STATUS]
        cav = state.i[I_IS_CAV] == 1
        active = st == ACTIVE
        lines = [
            f"t = {state.t:6.1f} s   step {state.steps}",
            f"active: {int(np.sum(active & cav))} CAV, {int(np.sum(active & ~cav))} HDV"
            f"   waiting {int(np.sum(st == WAITING))}   exited {int(np.sum(st == EXITED))}",
            f"collided {int(np.sum(st == COLLIDED))}   off-road {int(np.sum(st == OFFROAD))}",
        ]
        for key, value in (info or {}).items():
            shown = f"{value:.3g}" if isinstance(value, (float, np.floating)) else str(value)
            lines.append(f"{key}: {shown}")
        font = self._header_font
        images = [font.render(line, True, TEXT) for line in lines]
        line_h = font.get_linesize()
        width = max(img.get_width() for img in images) + 12
        self._panel(surface, 6, 6, width, 8 + line_h * len(images))
        for n, img in enumerate(images):
            surface.blit(img, (12, 10 + n * line_h))

    def _show(self, frame: pygame.Surface) -> None:
        pg = self._pg
        if self._window is None:
            pg.display.init()
            self._window = pg.display.set_mode(self.size)
            pg.display.set_caption("roundabout_env")
        pg.event.pump()
        self._window.blit(frame, (0, 0))
        pg.display.flip()
        self._clock.tick(self.fps)

    def close(self) -> None:
        """Close the window, if one was opened; the renderer can still draw arrays."""
        if self._window is not None:
            self._pg.display.quit()
            self._window = None


def save_gif(frames: list[np.ndarray], path: str | Path, fps: float = 5) -> None:
    """Write frames to an endlessly looping GIF.

    Pillow merges consecutive identical frames into one (adding their durations), so the
    file can hold fewer frames than given when the world does not change.

    Args:
        frames: ``[H, W, 3]`` uint8 images, all the same shape.
        path: output file.
        fps: frames per second.

    Raises:
        ImportError: imageio is not installed.
        ValueError: no frames.
    """
    if not frames:
        raise ValueError("save_gif needs at least one frame")
    try:
        import imageio.v3 as iio
    except ImportError as exc:
        raise ImportError(f"writing GIFs needs imageio: {INSTALL_HINT}") from exc
    iio.imwrite(path, np.stack(frames), extension=".gif", duration=round(1000.0 / fps), loop=0)
