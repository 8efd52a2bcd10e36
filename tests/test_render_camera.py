"""Cameras as plain matrix arithmetic: no OpenGL context needed."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from bones.render.camera import Camera2D, OrbitCamera, ortho, perspective, pixel_to_world, project

clouds = arrays(np.float64, st.tuples(st.integers(1, 30), st.just(3)),
                elements=st.floats(-1e3, 1e3, allow_nan=False))


def test_default_view_is_the_tutorials_glortho():
    m = Camera2D().matrix()
    # glOrtho(l, r, b, t, n, f) by its definition in the OpenGL reference pages
    lf, r, b, t, n, f = -200, 200, -200, 200, -1, 1
    want = np.array([[2 / (r - lf), 0, 0, -(r + lf) / (r - lf)],
                     [0, 2 / (t - b), 0, -(t + b) / (t - b)],
                     [0, 0, -2 / (f - n), -(f + n) / (f - n)], [0, 0, 0, 1]])
    assert np.allclose(m, want)
    assert np.allclose(project(m, [[200, 200], [-200, -200], [0, 0]], (400, 400)),
                       [[400, 0], [0, 400], [200, 200]])


def test_wide_viewport_widens_the_view_and_keeps_units_square():
    m = Camera2D().matrix(2.0)
    px = project(m, [[0, 0], [100, 0], [0, 100]], (800, 400))
    assert np.allclose(px[1] - px[0], [100, 0]) and np.allclose(px[2] - px[0], [0, -100])


@settings(max_examples=40)
@given(clouds, st.floats(0.3, 3.0))
def test_2d_framing_holds_every_point_at_the_requested_aspect(points, aspect):
    cam = Camera2D.framing(points[:, :2], aspect)
    w, h = cam.right - cam.left, cam.top - cam.bottom
    assert np.isclose(w / h, aspect, rtol=1e-6)
    px = project(cam.matrix(aspect), points[:, :2], (round(100 * aspect), 100))
    assert (px >= -1e-6).all() and (px[:, 0] <= 100 * aspect + 1e-3).all() and (
        px[:, 1] <= 100 + 1e-6).all()


@settings(max_examples=40)
@given(clouds, st.floats(0.3, 3.0), st.floats(-3, 3), st.floats(-1.2, 1.2))
def test_orbit_framing_keeps_every_point_in_front_and_in_view(points, aspect, yaw, pitch):
    cam = OrbitCamera.framing(points, aspect, yaw=yaw, pitch=pitch)
    clip = np.concatenate([points, np.ones((len(points), 1))], 1) @ cam.matrix(aspect).T
    assert (clip[:, 3] > 0).all()
    ndc = clip[:, :3] / clip[:, 3:]
    assert (np.abs(ndc) <= 1 + 1e-6).all()


def test_orbit_view_is_a_rigid_motion_putting_the_target_in_the_centre_ahead():
    cam = OrbitCamera(target=(1.0, 2.0, 3.0), distance=7.0, yaw=0.4, pitch=0.3)
    v = cam.view()
    assert np.allclose(v[:3, :3] @ v[:3, :3].T, np.eye(3))
    assert np.isclose(np.linalg.norm(cam.eye - np.array(cam.target)), 7.0)
    t = v @ np.array([1.0, 2.0, 3.0, 1.0])
    assert np.allclose(t[:3], [0, 0, -7.0])
    assert np.allclose(project(cam.matrix(1.0), [cam.target], (100, 100)), [[50, 50]])
    assert cam.orbited(0, 10).pitch < np.pi / 2


def test_perspective_maps_near_and_far_planes_to_the_depth_range():
    m = perspective(np.deg2rad(60), 1.5, 0.1, 50.0)
    for z, want in ((-0.1, -1.0), (-50.0, 1.0)):
        c = m @ np.array([0, 0, z, 1.0])
        assert np.isclose(c[2] / c[3], want)
    assert np.allclose(ortho(0, 2, 0, 2)[:2, 3], [-1, -1])


@settings(max_examples=40)
@given(arrays(np.float64, (5, 2), elements=st.floats(0, 640)))
def test_pixel_to_world_inverts_project(pixels):
    cam = Camera2D(-30, 50, -10, 70)
    world = cam.to_world(pixels, (640, 480))
    assert np.allclose(project(cam.matrix(640 / 480), world, (640, 480)), pixels, atol=1e-6)


def test_pan_and_zoom():
    cam = Camera2D().panned(10, -5).zoomed(2.0)
    assert np.allclose([cam.left, cam.right, cam.bottom, cam.top], [-90, 110, -105, 95])
    assert np.isclose(OrbitCamera(distance=8).zoomed(2).distance, 4)
    assert np.allclose(pixel_to_world(cam.matrix(1.0), [[200, 200]], (400, 400)), [[10, -5]])
