"""Mesh loading keeps the user's vertices: count and order of the v lines, every group, no merging."""

from pathlib import Path

import numpy as np
import pytest

from pdeanim.errors import PdeanimError
from pdeanim.extract.load import edge_manifold_stats, is_closed, load_mesh, validate_mesh, weld

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"


def _v_lines(path):
    return [tuple(float(x) for x in line.split()[1:4]) for line in open(path) if line.startswith("v ")]


@pytest.mark.parametrize("rel", ["fish/blub.obj", "fish/blub_low.obj", "human/base.obj", "human/male_elegantsuit01.obj"])
def test_obj_vertices_are_the_v_lines_in_order(rel):
    path = DATA / rel
    if not path.exists():
        pytest.skip(f"test data {path} not found")
    m = load_mesh(path)
    v = np.array(_v_lines(path))
    assert m.vertices.shape == v.shape
    np.testing.assert_array_equal(m.vertices, v)
    assert m.faces.min() >= 0 and m.faces.max() < len(v)


def test_base_obj_groups_and_quads_become_one_triangle_mesh():
    path = DATA / "human" / "base.obj"
    if not path.exists():
        pytest.skip(f"test data {path} not found")
    m = load_mesh(path)
    assert len(m.vertices) == 19158
    assert m.polygon_faces == 18486 and len(m.faces) == 2 * 18486  # all quads, split in two
    assert "body" in m.groups and len(m.groups) > 100
    assert len(m.face_groups) == len(m.faces)


def test_quads_are_split_without_reindexing(tmp_path):
    p = tmp_path / "q.obj"
    p.write_text("o a\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\ng second\nv 0 0 1\nv 1 0 1\nv 1 1 1\n"
                 "f 1/1/1 2/2/2 3/3/3 4/4/4\nf -3 -2 -1\n")
    m = load_mesh(p)
    assert m.vertices.shape == (7, 3)
    np.testing.assert_array_equal(m.faces, [[0, 1, 2], [0, 2, 3], [4, 5, 6]])
    assert m.groups == ["a", "second"]
    assert list(m.face_groups) == [1, 1, 1]  # faces come after the 'g second' line


def test_duplicated_vertices_are_kept_and_welded_only_in_a_copy(tmp_path):
    p = tmp_path / "dup.obj"
    # two triangles sharing an edge through duplicated vertices (as UV seams or STL files do)
    p.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 4 6 5\n")
    m = load_mesh(p)
    assert len(m.vertices) == 6
    w = weld(m.vertices, m.faces)
    assert len(w.vertices) == 4 and len(w.part_area) == 1
    assert edge_manifold_stats(w.faces)["boundary_edges"] == 4


@pytest.mark.parametrize("suffix", [".ply", ".stl", ".glb", ".off"])
def test_other_formats_round_trip_through_trimesh(tmp_path, suffix):
    import trimesh

    mesh = trimesh.creation.icosphere(subdivisions=2)
    path = tmp_path / f"s{suffix}"
    mesh.export(path)
    m = load_mesh(path)
    if suffix == ".stl":  # STL stores three corners per triangle: nothing is merged
        assert len(m.vertices) == 3 * len(mesh.faces)
    else:
        np.testing.assert_allclose(m.vertices, mesh.vertices, atol=1e-6)
        np.testing.assert_array_equal(m.faces, mesh.faces)
    assert is_closed(weld(m.vertices, m.faces).faces)


def test_glb_scene_with_two_meshes_is_flattened_with_transforms(tmp_path):
    import trimesh

    a = trimesh.creation.box()
    b = trimesh.creation.icosphere(subdivisions=1)
    scene = trimesh.Scene()
    scene.add_geometry(a, node_name="a", geom_name="a")
    T = np.eye(4)
    T[:3, 3] = [5, 0, 0]
    scene.add_geometry(b, node_name="b", geom_name="b", transform=T)
    path = tmp_path / "two.glb"
    scene.export(path)
    m = load_mesh(path)
    assert len(m.vertices) == len(a.vertices) + len(b.vertices)
    assert m.vertices[:, 0].max() > 5.5  # the second mesh moved by its node transform


def test_broken_inputs_give_clear_errors(tmp_path):
    with pytest.raises(PdeanimError, match="no such file"):
        load_mesh(tmp_path / "missing.obj")
    with pytest.raises(PdeanimError, match="unknown mesh format"):
        (tmp_path / "x.txt").write_text("hello")
        load_mesh(tmp_path / "x.txt")
    (tmp_path / "empty.obj").write_text("")
    with pytest.raises(PdeanimError, match="empty"):
        load_mesh(tmp_path / "empty.obj")
    (tmp_path / "nan.obj").write_text("v 0 0 0\nv 1 0 nan\nv 0 1 0\nv 1 1 1\nf 1 2 3\nf 2 3 4\n")
    with pytest.raises(PdeanimError, match="vertex 2 .*non-finite"):
        load_mesh(tmp_path / "nan.obj")
    (tmp_path / "text.obj").write_text("this is not\na mesh at all\n")
    with pytest.raises(PdeanimError, match="empty"):
        load_mesh(tmp_path / "text.obj")
    (tmp_path / "bad.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n")
    with pytest.raises(PdeanimError, match="line 4.*vertex 9"):
        load_mesh(tmp_path / "bad.obj")
    (tmp_path / "word.obj").write_text("v 0 0 zero\n")
    with pytest.raises(PdeanimError, match="line 1"):
        load_mesh(tmp_path / "word.obj")
    (tmp_path / "noise.glb").write_bytes(bytes(range(256)) * 8)
    with pytest.raises(PdeanimError, match="could not be read"):
        load_mesh(tmp_path / "noise.glb")
    (tmp_path / "points.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n")
    with pytest.raises(PdeanimError, match="no faces"):
        load_mesh(tmp_path / "points.obj")
    with pytest.raises(PdeanimError, match="same point"):
        validate_mesh(np.zeros((4, 3)), np.array([[0, 1, 2], [1, 2, 3]]))
    with pytest.raises(PdeanimError, match="folder"):
        load_mesh(tmp_path)
