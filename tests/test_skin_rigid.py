"""Rigid polygons per bone, the tutorial's boneGenQuads, and joint fill checked geometrically."""

from __future__ import annotations

import numpy as np
import pytest

import bones
from bones.skin import BonePolygon, RigidSkin, fill_joints, gen_quads

from conftest import data_file


def _inside(points, polygon):
    """Even-odd rule: which of points (P, 2) lie inside a simple polygon (N, 2)."""
    x, y = points[:, 0:1], points[:, 1:2]
    a = polygon
    b = np.roll(polygon, -1, axis=0)
    crosses = (a[:, 1] > y) != (b[:, 1] > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xs = a[:, 0] + (y - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
    return (np.sum(crosses & (x < xs), axis=1) % 2) == 1


def _grid_in_hull(corners, n=120):
    """A dense grid of points inside the convex hull of `corners` (M, 2)."""
    from scipy.spatial import Delaunay

    lo, hi = corners.min(axis=0), corners.max(axis=0)
    g = np.stack(np.meshgrid(np.linspace(lo[0], hi[0], n), np.linspace(lo[1], hi[1], n)),
                 -1).reshape(-1, 2)
    return g[Delaunay(corners).find_simplex(g) >= 0]


def _elbow(bend_degrees):
    b = bones.SkeletonBuilder(dim=2)
    b.add_bone("upper", rotation=0.4, length=50)
    b.add_bone("fore", "upper", rotation=np.deg2rad(bend_degrees), length=40)
    return b.build()


def test_gen_quads_is_the_tutorial_quad_and_moves_rigidly():
    sk = bones.load(data_file("gpwiki", "snakeSkel.txt")).skeleton
    rigid = gen_quads(sk, 10.0)
    assert len(rigid.polygons) == sk.n_bones
    q = rigid.polygons[2]
    np.testing.assert_allclose(q.points, [[0, 5], [0, -5], [50, -5], [50, 5]])
    assert q.colors.shape == (4, 3) and np.all((q.colors >= 0) & (q.colors < 1))
    pose = sk.rest_pose().replace(rotation=sk.rest_pose().rotation + 0.3)
    world = bones.fk(sk, pose)
    placed = rigid.place(world)
    # each quad's corners are the bone's glTranslate/glRotate frame applied to the quad
    for i, poly in enumerate(rigid.polygons):
        m = world[poly.bone]
        want = poly.points @ m[:2, :2].T + m[:2, 2]
        np.testing.assert_allclose(rigid.split(placed)[i], want, atol=1e-9)
    # the quad's far edge is centred on the bone's tail
    tails = bones.tails(world, pose.length)
    far = rigid.split(placed)[3][2:].mean(axis=0)
    np.testing.assert_allclose(far, tails[rigid.polygons[3].bone], atol=1e-9)
    tris = rigid.triangles()
    assert tris.shape == (2 * sk.n_bones, 3) and tris.max() == len(rigid.points) - 1


def test_polygons_of_any_vertex_count_with_colours_and_uv():
    sk = _elbow(30)
    hexagon = np.array([[0, 0], [10, -6], [40, -6], [50, 0], [40, 6], [10, 6]], float)
    colors = np.linspace(0, 1, 24).reshape(6, 4)
    poly = BonePolygon(0, hexagon, colors=colors, uv=hexagon / 50, start=(0, 1), end=(3, 4))
    rigid = RigidSkin(sk, (poly, BonePolygon(1, hexagon * 0.8, colors=colors[:, :3])))
    assert rigid.skin.uv is None and rigid.colors.shape == (12, 4)
    np.testing.assert_allclose(rigid.colors[6:, 3], 1.0)
    world = bones.fk(sk, sk.rest_pose())
    assert rigid.place(world).shape == (12, 2)
    assert rigid.triangles().shape == (8, 3)
    fill = fill_joints(rigid, world)
    assert fill.bones.tolist() == [0] and fill.points.shape == (4, 2)


def test_rigid_polygon_bad_input():
    sk = _elbow(30)
    with pytest.raises(ValueError, match="bone 0: polygon points must have shape"):
        BonePolygon(0, [[0, 0], [1, 1]])
    with pytest.raises(ValueError, match="bone 1: polygon colors must have shape"):
        BonePolygon(1, np.zeros((4, 2)), colors=np.zeros((3, 3)))
    with pytest.raises(ValueError, match="bone 0: polygon vertex 2 is not finite"):
        BonePolygon(0, [[0, 0], [1, 1], [np.nan, 0]])
    quad = BonePolygon(0, np.eye(4, 2) + np.array([0.0, 1.0]))
    with pytest.raises(ValueError, match="bone 'upper' has two polygons"):
        RigidSkin(sk, (quad, quad))
    with pytest.raises(KeyError, match="no bone with id 5"):
        RigidSkin(sk, (BonePolygon(5, np.zeros((3, 2))),))
    with pytest.raises(ValueError, match="must be > 0"):
        gen_quads(sk, 0.0)


@pytest.mark.parametrize("bend", [35.0, 75.0, 120.0, -60.0])
def test_joint_fill_covers_the_gap_at_a_bent_elbow(bend):
    sk = _elbow(bend)
    rigid = gen_quads(sk, 12.0)
    world = bones.fk(sk, sk.rest_pose())
    placed = rigid.place(world)
    upper, fore = rigid.split(placed)
    joint = fill_joints(rigid, world, placed).polygons()[0]
    # the gap: the region spanned by the upper arm's end edge and the forearm's start edge
    samples = _grid_in_hull(np.concatenate([upper[2:], fore[:2]]))
    quads = _inside(samples, upper) | _inside(samples, fore)
    assert (~quads).sum() > 50                       # the bare quads leave a visible gap
    filled = quads | _inside(samples, joint)
    assert filled.all(), f"{(~filled).sum()} uncovered points"
    # the joint polygon stays within that region (it does not spill over the arm)
    margin = _grid_in_hull(joint)
    assert _inside(margin, joint).mean() > 0.9


def test_joint_fill_with_several_children_is_star_shaped_and_covers_the_gap():
    b = bones.SkeletonBuilder(dim=2)
    b.add_bone("palm", rotation=0.2, length=30)
    for name, angle in (("index", 0.7), ("middle", 0.0), ("ring", -0.6), ("thumb", 1.6)):
        b.add_bone(name, "palm", rotation=angle, length=20)
    sk = b.build()
    rigid = gen_quads(sk, 8.0)
    rot = sk.rest_pose().rotation
    world = bones.fk(sk, sk.rest_pose().broadcast_to((2,)).replace(
        rotation=np.stack([rot, rot * np.array([1, 1.4, -1, 1.3, 0.8])])))
    fill = fill_joints(rigid, world)
    assert fill.bones.tolist() == [0]
    ring = fill.polygons()[0]
    assert ring.shape == (2, 2 + 2 * 4, 2)
    verts, tris = fill.mesh()
    for pose in range(2):
        # counter-clockwise about the centre, so the fan from the centre has no fold-over
        # (a straight child repeats its parent's end vertices: a zero-area triangle)
        rel = ring[pose] - fill.centers[pose, 0]
        ang = np.unwrap(np.arctan2(rel[:, 1], rel[:, 0]))
        assert np.all(np.diff(ang) >= -1e-12) and ang[-1] - ang[0] < 2 * np.pi
        v = verts[pose]
        e1, e2 = v[tris[:, 1]] - v[tris[:, 0]], v[tris[:, 2]] - v[tris[:, 0]]
        area = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
        assert np.all(area >= -1e-9) and (area > 1e-6).sum() >= 6
        # every point spanned by the joint's vertices is under a quad or the joint polygon
        samples = _grid_in_hull(ring[pose])
        covered = _inside(samples, ring[pose])
        for quad in rigid.split(rigid.place(world[pose])):
            covered |= _inside(samples, quad)
        assert covered.all()


def test_joint_fill_needs_2d():
    sk = bones.Skeleton(["a", "b"], [-1, 0], dim=3)
    rigid = RigidSkin(sk, (BonePolygon(0, np.eye(3)), BonePolygon(1, np.eye(3))))
    with pytest.raises(ValueError, match="2D"):
        fill_joints(rigid, bones.fk(sk, sk.rest_pose()))


def test_quads_stretch_with_animated_bone_lengths():
    sk = _elbow(50)
    rigid = gen_quads(sk, 6.0)
    pose = sk.rest_pose().broadcast_to((2,)).replace(length=[[50.0, 40.0], [75.0, 20.0]])
    world = bones.fk(sk, pose)
    tails = bones.tails(world, pose.length)
    for placed in (rigid.place(world, pose.length),
                   fill_joints(rigid, world, lengths=pose.length).points):
        assert placed.shape[0] == 2
    upper, fore = rigid.split(rigid.place(world, pose.length))
    # each quad's far edge sits on its bone's tail in both poses
    np.testing.assert_allclose(upper[:, 2:].mean(axis=1), tails[:, 0], atol=1e-9)
    np.testing.assert_allclose(fore[:, 2:].mean(axis=1), tails[:, 1], atol=1e-9)
    # without lengths the quads keep the size they were drawn at
    still = rigid.split(rigid.place(world))[0]
    np.testing.assert_allclose(np.linalg.norm(still[1, 2] - still[1, 1]), 50.0, atol=1e-9)


def test_gen_quads_colours():
    sk = _elbow(20)
    assert gen_quads(sk, colors=None).colors is None
    one = gen_quads(sk, colors=(1.0, 0.0, 0.0))
    np.testing.assert_allclose(one.colors, np.tile([1.0, 0, 0, 1], (8, 1)))
    per_bone = gen_quads(sk, colors=[[0, 0, 1.0, 0.5], [0, 1.0, 0, 1]])
    np.testing.assert_allclose(per_bone.colors[4:], np.tile([0, 1.0, 0, 1], (4, 1)))
    np.testing.assert_allclose(per_bone.colors[:4, 3], 0.5)
    assert not np.allclose(gen_quads(sk, seed=1).colors, gen_quads(sk, seed=2).colors)
    with pytest.raises(ValueError, match="colors must be one"):
        gen_quads(sk, colors=np.zeros((3, 3)))
