"""Built-in fish bodies: curves, proportions, closed bodies and blended fins."""

import numpy as np
import pytest

from pdeanim.errors import PdeanimError
from pdeanim.io.curves import load_curves, save_curves
from pdeanim.metrics.swim import mesh_volume
from pdeanim.shapes import fish, fish_body, fish_curve_set, fish_curves, species_names


def test_species_names():
    assert species_names() == ("eel", "trout", "tropical", "shark", "dolphin")
    with pytest.raises(PdeanimError, match="valid species: eel, trout, tropical, shark, dolphin"):
        fish_curves("goldfish")


@pytest.mark.parametrize("name", species_names())
def test_curves_chain(name):
    c = fish_curves(name, patches=5, K=32)
    assert c.shape == (16, 32, 3)
    # collapsed snout at the origin and collapsed end of the body on the axis
    np.testing.assert_allclose(c[0], 0.0, atol=1e-15)
    assert np.ptp(c[-1], axis=0).max() == 0.0
    assert c[-1, 0, 2] == pytest.approx(-fish.body_end(name))
    # through-curves follow the profile
    w, h = fish.profile(name)
    for k in range(0, 16, 3):
        z = -c[k, 0, 2]
        assert np.max(c[k, :, 0]) == pytest.approx(float(w(z)), abs=1e-12)
        assert np.max(c[k, :, 1]) == pytest.approx(float(h(z)), abs=1e-3 * float(h(z)) + 1e-12)


@pytest.mark.parametrize("name", species_names())
def test_body_proportions_and_closed(name):
    body = fish_body(name, children=False)
    grid = body.stacked_grid((41, 41))
    s_rows = body.s_grid((41, 41))
    spine = body.spine(s_rows)
    # the spine runs straight along -Z from the snout
    np.testing.assert_allclose(spine[:, :2], 0.0, atol=1e-12)
    assert spine[0, 2] == pytest.approx(0.0, abs=1e-12) and spine[-1, 2] == pytest.approx(-fish.body_end(name))
    # the surface's half-width and half-height follow the profile within 20 % of the maximum
    w, h = fish.profile(name)
    z = -grid[:, 0, 2]
    wmax, hmax = float(w(np.linspace(0, 1, 200) * fish.body_end(name)).max()), \
        float(h(np.linspace(0, 1, 200) * fish.body_end(name)).max())
    trunk = z > 0.05  # the snout is rounded on purpose (its control curve lies in the snout's plane)
    assert np.max(np.abs(grid[trunk, :, 0].max(axis=1) - w(z[trunk]))) < 0.2 * wmax
    assert np.max(np.abs(grid[trunk, :, 1].max(axis=1) - h(z[trunk]))) < 0.2 * hmax
    mesh = body.mesh((41, 41))
    edges = np.sort(np.concatenate([mesh.faces[:, [0, 1]], mesh.faces[:, [1, 2]], mesh.faces[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert np.all(counts == 2)  # closed, 2-manifold
    assert mesh_volume(mesh.vertices, mesh.faces) > 0  # outward


@pytest.mark.parametrize("name", species_names())
def test_fins(name):
    body = fish_body(name)
    names = [c.name for c in body.children]
    assert ("caudal" in names or "flukes" in names) and "dorsal" in names
    assert "pectoral_left" in names and "pectoral_right" in names
    fins = {f.name: f for f in fish.build_fins(name, body, 40)}
    assert set(names) == set(fins)  # every fin fits one parent patch, so every fin is a BlendedChild
    for child in body.children:
        curves = child.curves_on(body.parent_evaluator(child.parent))
        np.testing.assert_allclose(curves, fins[child.name].rest_curves, atol=1e-12)
        # curve 0 lies on the body
        on = body.evaluate_at(fins[child.name].blend_s, fins[child.name].blend_v)
        np.testing.assert_allclose(curves[0], on, atol=1e-13)
    mesh = body.mesh((21, 21))
    # snout to tail tip is L = 1 with the caudal fin
    assert mesh.vertices[:, 2].max() == pytest.approx(0.0, abs=1e-9)
    assert mesh.vertices[:, 2].min() == pytest.approx(-1.0, abs=1e-6)
    # left/right symmetric
    left = mesh.vertices[mesh.part == mesh.part_names.index("pectoral_left")]
    right = mesh.vertices[mesh.part == mesh.part_names.index("pectoral_right")]
    np.testing.assert_allclose(np.sort(left[:, 0]), np.sort(-right[:, 0]), atol=1e-9)


def test_curve_set_round_trip(tmp_path):
    cs = fish_curve_set("tropical")
    path = tmp_path / "tropical.json"
    save_curves(path, cs)
    back = load_curves(path)
    assert len(back.children) == len(cs.children) == 5
    a = cs.body().mesh((21, 21)).vertices
    b = back.body().mesh((21, 21)).vertices
    np.testing.assert_allclose(a, b, atol=1e-9)
    assert back.metadata["species"] == "tropical"


def test_bad_arguments():
    with pytest.raises(PdeanimError, match="patches >= 1"):
        fish_curves("eel", patches=0)
