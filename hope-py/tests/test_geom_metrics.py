"""Boxes against trimesh's (the committed fixture hope-geom tests with), and metrics against
numpy implementations of the same definitions."""
import json
import pathlib

import numpy as np
import pytest

import hope_rs

ROOT = pathlib.Path(__file__).resolve().parents[2]


def test_min_volume_boxes_are_trimeshs_corner_for_corner():
    """trimesh 5.2.4's `bounding_box_oriented` corners (hope-geom's fixture) on every case, as
    hope-geom's own test asserts: the default build runs qhull's own hull (hope-qhull), so the
    faces and axis signs are trimesh's; the exact search is never larger."""
    cases = json.loads((ROOT / "hope-geom/tests/fixtures/trimesh_obb.json").read_text())["cases"]
    for case in cases:
        points = np.asarray(case["points"])
        got = hope_rs.geom.obb(points, method="min-volume")
        worst = np.linalg.norm(got - np.asarray(case["vertices"]), axis=1).max()
        assert worst < 1e-9, (case["name"], worst)
        exact = hope_rs.geom.obb(points, method="min-volume-exact")
        extents = [np.linalg.norm(exact[i] - exact[0]) for i in (4, 2, 1)]
        assert np.prod(extents) <= case["volume"] * (1 + 1e-9) + 1e-15, case["name"]


def test_boxes_contain_their_points_and_methods_are_checked():
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(500, 3)) * [30.0, 10.0, 5.0]
    for method in ["pca", "min-volume", "min-volume-exact", "aabb"]:
        c = hope_rs.geom.obb(pts, method=method)
        assert c.shape == (8, 3)
        centre = c.mean(axis=0)
        axes = np.stack([c[4] - c[0], c[2] - c[0], c[1] - c[0]])  # binary corner order
        local = (pts - centre) @ (axes / np.linalg.norm(axes, axis=1, keepdims=True)).T
        half = np.linalg.norm(axes, axis=1) / 2
        assert np.all(np.abs(local) <= half + 1e-6), method
    with pytest.raises(ValueError, match="method"):
        hope_rs.geom.obb(pts, method="sphere")
    with pytest.raises(ValueError, match=r"expected shape \(N, 3\)"):
        hope_rs.geom.obb(pts[:, :2])


def test_project_and_transform_match_numpy():
    rng = np.random.default_rng(1)
    pts = rng.uniform(-100, 100, size=(50, 3)) + [0, 0, 500]
    K = np.array([[1395.7, 0, 935.7], [0, 1395.7, 540.7], [0, 0, 1.0]])
    uv = hope_rs.geom.project(pts, K)
    h = pts @ K.T
    np.testing.assert_allclose(uv, h[:, :2] / h[:, 2:], rtol=1e-12)
    a = 0.3
    R = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    t = np.array([1.0, 2.0, 3.0])
    np.testing.assert_allclose(hope_rs.geom.transform(pts, R, t), pts @ R.T + t, rtol=1e-12)
    with pytest.raises(ValueError):
        hope_rs.geom.transform(pts, np.eye(3) * 2, t)  # not a rotation


def test_corners_of_a_mesh_file(tmp_path):
    ply = tmp_path / "box.ply"
    v = np.array([[x, y, z] for x in (0, 0.2) for y in (0, 0.1) for z in (0, 0.05)])
    ply.write_text(
        "ply\nformat ascii 1.0\nelement vertex 8\nproperty float x\nproperty float y\n"
        "property float z\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n"
        + "".join(f"{a} {b} {c}\n" for a, b, c in v)
    )
    c = hope_rs.geom.corners(ply, scale=1000.0, method="aabb")
    np.testing.assert_allclose(np.sort(c, axis=0), np.sort(v * 1000.0, axis=0), atol=1e-9)
    with pytest.raises(ValueError, match="missing.ply"):
        hope_rs.geom.corners(tmp_path / "missing.ply")


def _errors(p, g):
    return np.linalg.norm(p - g, axis=-1)  # N×K


def test_mpjpe_pck_auc_match_numpy():
    rng = np.random.default_rng(2)
    g = rng.uniform(-100, 100, size=(40, 21, 3))
    p = g + rng.normal(scale=8.0, size=g.shape)
    e = _errors(p, g)
    assert hope_rs.metrics.mpjpe(p, g) == pytest.approx(e.mean(axis=0).mean(), rel=1e-12)
    t = np.linspace(0, 50, 101)
    want = np.mean([(e[:, j, None] <= t).mean(axis=0) for j in range(21)], axis=0)
    np.testing.assert_allclose(hope_rs.metrics.pck(p, g, t), want, rtol=1e-12)
    assert hope_rs.metrics.auc(want, t) == pytest.approx(np.trapezoid(want, t) / 50.0, rel=1e-12)
    root = hope_rs.metrics.mpjpe(p, g, align="root")
    pr = p - p[:, :1] + g[:, :1]
    assert root == pytest.approx(_errors(pr, g).mean(), rel=1e-9)
    assert hope_rs.metrics.mpjpe(p, g, align="procrustes") < root


def test_pcp_and_score():
    rng = np.random.default_rng(3)
    g = rng.uniform(-100, 100, size=(30, 29, 3))
    p = g + rng.normal(scale=5.0, size=g.shape)
    c = hope_rs.metrics.pcp(p, g, max=20.0, steps=21)
    pose = _errors(p, g).mean(axis=1)
    np.testing.assert_allclose(c["fraction"], [(pose < t).mean() for t in np.linspace(0, 20, 21)])
    s = hope_rs.metrics.score(p / 1000.0, g / 1000.0, units="m")
    assert s["mpjpe_mm"] == pytest.approx(hope_rs.metrics.mpjpe(p, g), rel=1e-9)
    assert s["frames"] == 30 and s["keypoints"] == 29 and s["alignment"] == "none"
    with pytest.raises(ValueError, match="units"):
        hope_rs.metrics.score(p, g, units="cm")
    with pytest.raises(ValueError):
        hope_rs.metrics.mpjpe(p, g[:, :21])
