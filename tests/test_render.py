"""Tests of the pygame renderer and the GIF writer (offscreen, SDL dummy video driver)."""

from __future__ import annotations

import math
import os
import subprocess
import sys

os.environ["SDL_VIDEODRIVER"] = "dummy"
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

import numpy as np
import pytest

pytest.importorskip("pygame")
iio = pytest.importorskip("imageio.v3")

from roundabout_env import dynamics, render  # noqa: E402
from roundabout_env.geometry import build_geometry, point_drivable  # noqa: E402
from roundabout_env.render import Renderer, save_gif  # noqa: E402
from roundabout_env.scenarios import initial_state, make_params  # noqa: E402
from roundabout_env.state import (  # noqa: E402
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

SIZE = (640, 480)  # (width, height): not square, so a transposed image would show


@pytest.fixture(scope="module")
def params():
    return make_params("case2")


@pytest.fixture(scope="module")
def renderer(params):
    r = Renderer(params, size=SIZE, render_mode="rgb_array")
    yield r
    r.close()


def ring_point(radius: float, deg: float) -> tuple[float, float, float]:
    """World (x, y, ccw tangent heading) of a ring point."""
    th = math.radians(deg)
    return radius * math.cos(th), radius * math.sin(th), th + 0.5 * math.pi


def placed_state(vehicles: list[tuple[int, int, float]]) -> WorldState:
    """A state with one vehicle per ``(is_cav, status, ring angle [deg])`` on ring radius 24."""
    st = WorldState.empty(len(vehicles))
    for v, (is_cav, status, deg) in enumerate(vehicles):
        st.f[F_X, v], st.f[F_Y, v], st.f[F_PSI, v] = ring_point(24.0, deg)
        st.i[I_IS_CAV, v] = is_cav
        st.i[I_STATUS, v] = status
        st.i[I_AGENT, v] = v if is_cav else -1
    return st


def pixel(img: np.ndarray, r: Renderer, x: float, y: float) -> np.ndarray:
    col, row = r.world_to_screen(x, y)
    return img[int(row), int(col)]


def patch(img: np.ndarray, r: Renderer, x: float, y: float, half: int = 1) -> np.ndarray:
    col, row = (int(c) for c in r.world_to_screen(x, y))
    return img[row - half:row + half + 1, col - half:col + half + 1].reshape(-1, 3)


def test_shape_and_dtype(renderer, params):
    img = renderer.draw(initial_state(params, np.random.default_rng(0)))
    assert img.dtype == np.uint8
    assert img.shape == (SIZE[1], SIZE[0], 3)
    assert img.flags["C_CONTIGUOUS"]


def test_vehicle_colours(renderer):
    st = placed_state([(1, ACTIVE, 45.0), (0, ACTIVE, 135.0), (0, COLLIDED, 225.0),
                       (1, OFFROAD, 300.0)])
    img = renderer.draw(st)
    expected = [render.CAV_COLOR, render.HDV_COLOR, render.COLLIDED_COLOR,
                render.OFFROAD_COLOR]
    for v, color in enumerate(expected):
        got = patch(img, renderer, st.f[F_X, v], st.f[F_Y, v])
        assert (got == np.array(color, dtype=np.uint8)).all(), (v, got)


def test_waiting_and_exited_not_drawn(renderer):
    st = placed_state([(1, WAITING, 45.0), (0, EXITED, 135.0)])
    img = renderer.draw(st)
    for v in range(2):
        got = patch(img, renderer, st.f[F_X, v], st.f[F_Y, v])
        assert (got == np.array(render.ASPHALT, dtype=np.uint8)).all(), (v, got)


def test_island_green_and_ring_grey(renderer):
    img = renderer.draw(WorldState.empty(0))
    island = pixel(img, renderer, 0.0, 0.0).astype(int)
    assert island[1] > island[0] + 30 and island[1] > island[2] + 30
    assert tuple(island) == render.ISLAND
    for deg in (10.0, 100.0, 200.0, 290.0):
        x, y, _ = ring_point(20.0, deg)  # inner lane centreline: no marking there
        grey = pixel(img, renderer, x, y).astype(int)
        assert grey.max() - grey.min() < 10 and 50 < grey.mean() < 150
        assert tuple(grey) == render.ASPHALT


@pytest.mark.parametrize("view_radius", [60.0, None])
def test_drivable_area_matches_geometry(params, view_radius):
    """Pixels well inside or well outside the drivable area look grey / green accordingly."""
    r = Renderer(params, size=SIZE, view_radius=view_radius)
    img = r.draw(WorldState.empty(0)).astype(int)
    geo = build_geometry(params.road)
    rng = np.random.default_rng(1)
    h, w = SIZE[1], SIZE[0]
    rows = rng.integers(int(0.15 * h), int(0.85 * h), 4000)
    cols = rng.integers(int(0.15 * w), int(0.85 * w), 4000)
    step = 1.0 / r.view.scale
    checked = 0
    for row, col in zip(rows, cols, strict=True):
        x = (col + 0.5 - r.view.cx) * step
        y = (r.view.cy - row - 0.5) * step
        near = {point_drivable(geo.drivable, geo.fillets, x + dx * step, y + dy * step)
                for dx in (-1.0, 0.0, 1.0) for dy in (-1.0, 0.0, 1.0)}
        if len(near) != 1:
            continue  # a pixel at the edge of the drivable area
        checked += 1
        rgb = img[row, col]
        looks_grey = rgb.max() - rgb.min() < 20
        assert looks_grey == near.pop(), (x, y, rgb)
    assert checked > 3000


def test_info_lines_change_header(renderer):
    st = WorldState.empty(0)
    plain = renderer.draw(st)
    with_info = renderer.draw(st, {"reward": 1.25, "note": "hello"})
    assert not np.array_equal(plain, with_info)


def test_human_mode_dummy_display(params):
    r = Renderer(params, size=(320, 240), render_mode="human", fps=1000)
    img = r.draw(initial_state(params, np.random.default_rng(0)))
    assert img.shape == (240, 320, 3)
    r.close()


def test_bad_arguments(params):
    with pytest.raises(ValueError, match="render_mode"):
        Renderer(params, render_mode="ansi")
    with pytest.raises(ValueError, match="view_radius"):
        Renderer(params, view_radius=0.0)


def test_missing_pygame_explains_install(params, monkeypatch):
    monkeypatch.setitem(sys.modules, "pygame", None)
    with pytest.raises(ImportError, match=r'pip install "roundabout-env\[render\]"'):
        Renderer(params)


def test_import_does_not_need_pygame():
    code = ("import sys, roundabout_env, roundabout_env.render; "
            "assert 'pygame' not in sys.modules and 'imageio' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_save_gif_round_trip(renderer, params, tmp_path):
    rng = np.random.default_rng(0)
    st = initial_state(params, rng)
    frames = []
    for _ in range(4):
        frames.append(renderer.draw(st))
        st = dynamics.step(st, dynamics.Controls.idle(st.n), params, rng)
    path = tmp_path / "episode.gif"
    save_gif(frames, path, fps=5)
    back = iio.imread(path, index=None)
    assert back.shape[:3] == (4, SIZE[1], SIZE[0])
    assert np.abs(back[0, ..., :3].astype(int) - frames[0]).mean() < 5
    assert iio.immeta(path).get("loop") == 0


def test_save_gif_needs_frames(tmp_path):
    with pytest.raises(ValueError, match="frame"):
        save_gif([], tmp_path / "empty.gif")
