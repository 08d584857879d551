"""Bindings and the per-frame map: exactness, smoothness, errors; transfer-quality metrics."""

import numpy as np
import pytest

from pdeanim.animation import Animation
from pdeanim.errors import PdeanimError
from pdeanim.extract.sections import Alignment
from pdeanim.metrics.transfer import signed_volume, transfer_quality
from pdeanim.transfer import (TriangleLocator, bind, bind_closest, bind_nearest, closest_point_on_triangles,
                              inverse_alignment, transfer_animation)


def _sphere(sub=3, r=1.0):
    import trimesh

    s = trimesh.creation.icosphere(subdivisions=sub, radius=r)
    return np.array(s.vertices), np.array(s.faces)


def test_point_triangle_regions_against_brute_force():
    rng = np.random.default_rng(1)
    n = 2000
    a, b, c = (rng.normal(size=(n, 3)) for _ in range(3))
    p = rng.normal(size=(n, 3)) * 2
    cp, bary = closest_point_on_triangles(p, a, b, c)
    assert np.all(bary >= 0) and np.allclose(bary.sum(1), 1)
    # brute force: a dense barycentric lattice never beats the answer
    g = np.linspace(0, 1, 41)
    u, v = np.meshgrid(g, g)
    keep = u + v <= 1
    u, v = u[keep], v[keep]
    lat = a[:, None] + u[None, :, None] * (b - a)[:, None] + v[None, :, None] * (c - a)[:, None]
    brute = np.linalg.norm(lat - p[:, None], axis=2).min(1)
    mine = np.linalg.norm(cp - p, axis=1)
    assert np.all(mine <= brute + 1e-12)
    assert np.all(brute - mine < 0.05 * np.linalg.norm(b - a, axis=1).max())


def test_locator_matches_trimesh_and_exact_mode():
    import trimesh

    V, F = _sphere(3)
    V = V * [1.0, 0.6, 2.0]  # an ellipsoid, so triangles vary
    rng = np.random.default_rng(2)
    P = rng.normal(size=(3000, 3)) * 1.5
    tm = trimesh.Trimesh(V, F, process=False)
    _, d_ref, _ = trimesh.proximity.closest_point(tm, P)
    loc = TriangleLocator(V, F)
    _, d_fast, _, _ = loc.query(P)
    _, d_exact, _, _ = loc.query(P, exact=True)
    assert np.all(d_exact <= d_ref + 1e-9)  # never worse than trimesh
    assert np.abs(d_exact - d_ref).max() < 1e-6
    assert np.all(d_fast >= d_exact - 1e-12) and np.abs(d_fast - d_exact).max() < 1e-3


def _anim(V, F, n=6):
    frames = []
    for k in range(n):
        t = 2 * np.pi * k / n
        X = V.copy()
        X[:, 0] += 0.2 * np.sin(t) * V[:, 2] ** 2
        X[:, 1] += 0.1 * np.sin(t + V[:, 2])
        frames.append(X)
    frames = np.array(frames)
    frames[0] = V
    return Animation(frames, F, fps=6.0)


@pytest.mark.parametrize("method", ["closest", "nearest"])
def test_frame_zero_is_the_target_exactly_and_order_is_kept(method):
    V, F = _sphere(2)
    anim = _anim(V, F)
    Vt, Ft = _sphere(4, r=1.01)
    perm = np.random.default_rng(0).permutation(len(Vt))  # a target in some arbitrary vertex order
    inv = np.argsort(perm)
    Vt = Vt[perm]
    Ft = inv[Ft]
    out = transfer_animation(anim, Vt, Ft, method=method)
    assert out.frames.shape == (6, len(Vt), 3)
    np.testing.assert_array_equal(out.frames[0], Vt)
    np.testing.assert_array_equal(out.faces, Ft)
    # on a finer sphere just outside the source, the map follows the source motion closely
    X = Vt.copy()
    exact = X.copy()
    exact[:, 0] += 0.2 * np.sin(2 * np.pi / 6) * X[:, 2] ** 2
    exact[:, 1] += 0.1 * np.sin(2 * np.pi / 6 + X[:, 2])
    err = np.linalg.norm(out.frames[1] - exact, axis=1).max()
    assert err < (0.01 if method == "closest" else 0.04)


def test_closest_is_smoother_than_nearest_on_a_fine_target():
    V, F = _sphere(1)  # coarse source: 42 vertices
    anim = _anim(V, F)
    Vt, Ft = _sphere(4)
    qs = {m: transfer_quality(transfer_animation(anim, Vt, Ft, method=m).frames, Ft)["summary"]
          for m in ("closest", "nearest")}
    assert qs["closest"]["jump_max_rel"] < 0.5 * qs["nearest"]["jump_max_rel"]
    assert qs["closest"]["flipped_max"] == 0


def test_alignment_maps_displacements_back_into_target_units():
    V, F = _sphere(2)
    anim = _anim(V, F)
    rng = np.random.default_rng(5)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.linalg.det(q))
    al = Alignment(q, [3.0, -1.0, 2.0], 0.25)  # target is 4x bigger, rotated and moved
    Vt = al.to_mesh(V)
    out = transfer_animation(anim, Vt, F, alignment=al)
    np.testing.assert_allclose(al.to_model(out.frames), anim.frames, atol=1e-9)
    inv = inverse_alignment(al)
    np.testing.assert_allclose(inv.to_model(al.to_model(Vt)), Vt, atol=1e-9)


def test_binding_matrix_and_apply_agree_and_check_shapes():
    V, F = _sphere(2)
    anim = _anim(V, F)
    Vt, _ = _sphere(3, r=1.02)
    b = bind_closest(V, F, Vt)
    assert b.indices.shape == (len(Vt), 3) and np.allclose(b.weights.sum(1), 1)
    direct = Vt + np.einsum("nk,nkd->nd", b.weights, (anim.frames[2] - V)[b.indices])
    np.testing.assert_allclose(b.apply(anim.frames)[2], direct, atol=1e-12)
    np.testing.assert_allclose(b.apply(anim.frames[2])[0], direct, atol=1e-12)
    with pytest.raises(PdeanimError, match="shape"):
        b.apply(np.zeros((2, 5, 3)))
    n = bind_nearest(V, Vt)
    assert n.indices.shape == (len(Vt), 1)
    with pytest.raises(PdeanimError, match="valid methods: closest, nearest"):
        bind("magic", V, F, Vt)
    with pytest.raises(PdeanimError, match="NaN"):
        bind_nearest(V, np.full((3, 3), np.nan))
    with pytest.raises(PdeanimError, match="faces"):
        bind_closest(V, np.array([[0, 1, 10**6]]), Vt)
    with pytest.raises(PdeanimError, match="axial_weight"):
        bind_closest(V, F, Vt, axial_weight=0)


def test_axial_weight_keeps_bound_points_in_their_section():
    V, F = _sphere(3)
    V = V * [0.2, 0.2, 1.0]
    Vt = V * [1.6, 1.6, 1.0]  # a target standing off the source across the axis
    zb = lambda b: np.einsum("nk,nkd->nd", b.weights, V[b.indices])[:, 2]  # noqa: E731
    plain = np.abs(zb(bind_closest(V, F, Vt)) - Vt[:, 2]).max()
    axial = np.abs(zb(bind_closest(V, F, Vt, axial_weight=8.0)) - Vt[:, 2]).max()
    assert axial < 0.5 * plain


def test_quality_metrics_on_known_deformations():
    V, F = _sphere(3)
    th = 0.7
    R = np.array([[np.cos(th), -np.sin(th), 0], [np.sin(th), np.cos(th), 0], [0, 0, 1]])
    frames = np.array([V, V @ R.T, V * 1.1, V * [-1, 1, 1]])
    q = transfer_quality(frames, F)
    assert q["summary"]["closed"]
    # a mirror in x turns the normals of faces not facing +-x (their normal n -> (nx, -ny, -nz))
    n0 = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    expect = int((n0[:, 0] ** 2 < n0[:, 1] ** 2 + n0[:, 2] ** 2).sum())
    assert q["flipped"][:3] == [0, 0, 0] and q["flipped"][3] == expect > len(F) // 2
    assert q["stretch_max"][1] < 1e-12 and q["stretch_max"][2] == pytest.approx(0.1)
    assert q["volume_change"][1] == pytest.approx(0, abs=1e-12)
    assert q["volume_change"][2] == pytest.approx(1.1 ** 3 - 1)
    assert q["jump_max"][0] == 0
    assert signed_volume(V, F) == pytest.approx(4 / 3 * np.pi, rel=0.02)
    open_q = transfer_quality(frames[:2], F[: len(F) // 2])
    assert open_q["volume_change"] is None and open_q["summary"]["volume_change_max"] is None


def test_transfer_option_errors():
    V, F = _sphere(2)
    anim = _anim(V, F)
    with pytest.raises(PdeanimError, match="relative_to"):
        transfer_animation(anim, V * 1.01, F, relative_to="middle")
    with pytest.raises(PdeanimError, match="rest pose must have shape"):
        transfer_animation(anim, V * 1.01, F, rest=V[:10])
    with pytest.raises(PdeanimError, match="unknown alignment"):
        transfer_animation(anim, V * 1.01, F, alignment="sideways")
    b = bind_closest(V, F, V * 1.01)
    with pytest.raises(PdeanimError, match="reference pose"):
        b.apply(anim.frames, reference=V[:3])
    with pytest.raises(PdeanimError, match="target faces"):
        bind_closest(V, F, V * 1.01, target_faces=np.array([[0, 1, 10**6]]), far=(0.5, 1.5))


def test_rest_pose_binding_and_relative_to():
    V, F = _sphere(2)
    anim = _anim(V, F)
    bent = anim.frames[1]
    # an animation whose frame 0 is not its rest pose
    shifted = Animation(np.roll(anim.frames, -1, axis=0), F, fps=6.0)
    out0 = transfer_animation(shifted, V * 1.01, F, rest=V)
    np.testing.assert_array_equal(out0.frames[0], V * 1.01)  # frame 0 is the target exactly
    outr = transfer_animation(shifted, V * 1.01, F, rest=V, relative_to="rest")
    # relative to rest: frame 0 carries the source's bend away from rest
    assert np.abs(outr.frames[0] - V * 1.01).max() == pytest.approx(np.abs(bent - V).max(), rel=0.2)
    assert outr.metadata["transfer"]["relative_to"] == "rest"


def test_harmonic_far_field_keeps_on_surface_vertices_exact():
    V, F = _sphere(2)
    Vt, Ft = _sphere(3)
    Vt = Vt.copy()
    Vt[Vt[:, 2] > 0.8] *= [1.0, 1.0, 1.25]  # a cap that stands off the source
    plain = bind_closest(V, F, Vt)
    far = bind_closest(V, F, Vt, target_faces=Ft, far=(0.5, 1.5))
    assert far.info["far_vertices"] > 0
    near = plain.distance < 0.5 * far.info["edge"]
    diff = abs(far.matrix - plain.matrix).sum(axis=1).A.ravel()
    assert np.all(diff[near] < 1e-12)
    np.testing.assert_allclose(far.matrix.sum(axis=1).A.ravel(), 1.0)
