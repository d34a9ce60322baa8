"""Camera models, box geometry and the synthetic renderer: exact answers."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sort3d.captions.boxes import box_corners, face_samples, inside_box, ray_box_hits
from sort3d.captions.camera import Camera, look_at, world_to_camera
from sort3d.captions.synthetic import pinhole_camera, render

PIN = pinhole_camera(160, 120)
EQ = Camera("equirectangular", 320, 160)


@settings(max_examples=60, deadline=None)
@given(r=st.integers(0, 119), c=st.integers(0, 159), z=st.floats(0.2, 30.0))
def test_pinhole_pixel_ray_round_trip(r: int, c: int, z: float) -> None:
    p = PIN.pixel_rays(np.array([r]), np.array([c]))[0] * z
    u, v, d, ok = PIN.project(p[None])
    assert ok[0]
    assert int(np.floor(u[0])) == c and int(np.floor(v[0])) == r
    assert d[0] == pytest.approx(z)


@settings(max_examples=60, deadline=None)
@given(r=st.integers(0, 159), c=st.integers(0, 319), rng=st.floats(0.2, 30.0))
def test_equirect_pixel_ray_round_trip(r: int, c: int, rng: float) -> None:
    ray = EQ.pixel_rays(np.array([r]), np.array([c]))[0]
    assert np.linalg.norm(ray) == pytest.approx(1.0)
    u, v, d, ok = EQ.project((ray * rng)[None])
    assert int(np.floor(u[0])) == c and int(np.floor(v[0])) == r
    assert d[0] == pytest.approx(rng)


def test_equirect_axes() -> None:
    # straight ahead is the centre; +x (camera right) is a quarter turn to the right; up is the top row
    u, v, _, _ = EQ.project(np.array([[0, 0, 1.0], [1.0, 0, 0], [0, -1.0, 0]]))
    assert u[0] == pytest.approx(160) and v[0] == pytest.approx(80)
    assert u[1] == pytest.approx(240)
    assert v[2] == pytest.approx(0)


def test_look_at_points_the_camera_axis() -> None:
    T = look_at([1.0, 2.0, 1.5], [4.0, 2.0, 1.5])
    pc = world_to_camera(np.array([[4.0, 2.0, 1.5], [1.0, 2.0, 3.0]]), T)
    assert pc[0] == pytest.approx([0, 0, 3.0])
    assert pc[1][1] < 0  # world up is image up (negative y)


def test_pinhole_behind_camera_not_ok() -> None:
    _, _, _, ok = PIN.project(np.array([[0, 0, -1.0], [0, 0, 0.01], [0, 0, 2.0]]))
    assert ok.tolist() == [False, False, True]


def test_bad_cameras_rejected() -> None:
    with pytest.raises(ValueError, match="unknown camera model"):
        Camera("fisheye", 10, 10)
    with pytest.raises(ValueError, match="intrinsic"):
        Camera("pinhole", 10, 10, None)
    with pytest.raises(ValueError, match="positive"):
        Camera("equirectangular", 0, 10)


@settings(max_examples=40, deadline=None)
@given(h=st.floats(-3.2, 3.2), sx=st.floats(0.1, 2), sy=st.floats(0.1, 2), sz=st.floats(0.1, 2))
def test_corners_and_samples_lie_on_the_box(h: float, sx: float, sy: float, sz: float) -> None:
    c, s = np.array([[1.0, -2.0, 0.5]]), np.array([[sx, sy, sz]])
    corners = box_corners(c, s, np.array([h]))[0]
    assert inside_box(corners, c[0], s[0], h, margin=1e-9).all()
    assert not inside_box(corners * 1.0 + (corners - c[0]) * 0.01, c[0], s[0], h).any()
    pts, normals, fc, areas = face_samples(c, s, np.array([h]), 4)
    assert inside_box(pts.reshape(-1, 3), c[0], s[0], h, margin=1e-9).all()
    assert np.allclose(np.linalg.norm(normals, axis=-1), 1)
    assert areas.sum() == pytest.approx(2 * (sx * sy + sy * sz + sx * sz))


def test_ray_box_hits_exact() -> None:
    c, s, h = np.array([[5.0, 0, 0]]), np.array([[2.0, 2.0, 2.0]]), np.zeros(1)
    dirs = np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, 1.0, 0], [1.0, 0.2, 0], [1.0, 0.3, 0]])
    t = ray_box_hits(np.zeros(3), dirs, c, s, h)[:, 0]
    assert t[0] == pytest.approx(4.0)
    assert np.isinf(t[1]) and np.isinf(t[2])
    assert t[3] == pytest.approx(4.0)  # enters the x = 4 face at y = 0.8
    assert np.isinf(t[4])  # y = 1.2 at x = 4 and 1.8 at x = 6: passes beside the box
    # rotated 45 degrees: the near corner is at distance 5 - sqrt(2)
    t45 = ray_box_hits(np.zeros(3), dirs[:1], c, s, np.array([np.pi / 4]))[0, 0]
    assert t45 == pytest.approx(5 - np.sqrt(2))
    # from inside: the exit distance
    t_in = ray_box_hits(np.array([5.0, 0, 0]), dirs[:1], c, s, h, inside=True)[0, 0]
    assert t_in == pytest.approx(1.0)


@pytest.mark.parametrize("cam", [PIN, EQ], ids=["pinhole", "equirectangular"])
def test_render_matches_brute_force_ray_cast(cam: Camera) -> None:
    rng = np.random.default_rng(3)
    centers = np.c_[rng.uniform(1, 7, 8), rng.uniform(1, 5, 8), rng.uniform(0.2, 0.8, 8)]
    sizes = rng.uniform(0.3, 1.0, (8, 3))
    heads = rng.uniform(-3, 3, 8)
    cols = rng.uniform(0, 255, (8, 3))
    T = look_at([0.5, 0.5, 1.5], [4.0, 3.0, 0.5])
    r = render(cam, T, centers, sizes, heads, cols, noise=0)
    rr, cc = np.meshgrid(np.arange(cam.height), np.arange(cam.width), indexing="ij")
    d = cam.pixel_rays(rr.reshape(-1), cc.reshape(-1)) @ T[:3, :3].T
    t = ray_box_hits(T[:3, 3], d, centers, sizes, heads)
    ids = np.where(np.isfinite(t.min(1)), t.argmin(1), -1).reshape(cam.height, cam.width)
    assert (ids == r.ids).all()
    assert (ids >= 0).any()
    hit = ids >= 0
    assert np.allclose(r.depth[hit], t.min(1).reshape(cam.height, cam.width)[hit])
