"""The command-line tool: surface/picture/demo, errors without tracebacks, a light --help."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

ROOT = Path(__file__).resolve().parents[1]


def pdeanim(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "pdeanim.cli", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, timeout=300)


def test_help_imports_nothing_heavy():
    code = ("import sys; from pdeanim.cli import build_parser; build_parser().format_help(); "
            "heavy = [m for m in ('numpy', 'scipy', 'trimesh', 'matplotlib', 'pygltflib') if m in sys.modules]; "
            "print(','.join(heavy))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"--help imported {out.stdout.strip()}"


def test_surface_writes_mesh_and_refuses_to_overwrite(tmp_path):
    out = tmp_path / "body.ply"
    r = pdeanim("surface", "builtin:example", "-o", out, "--grid", "21x25", "--modes", "8")
    assert r.returncode == 0, r.stderr
    mesh = trimesh.load(out, process=False)
    assert len(mesh.faces) > 0 and "M = 8" in r.stdout
    r = pdeanim("surface", "builtin:example", "-o", out)
    assert r.returncode == 2 and "already exists" in r.stderr and "Traceback" not in r.stderr
    r = pdeanim("surface", "builtin:example", "-o", out, "--force", "--order", "6")
    assert r.returncode == 2 and "5p + 1" in r.stderr


def test_surface_from_saved_curve_file(tmp_path):
    from pdeanim import save_curves
    from pdeanim.shapes.examples import example_curves

    path = tmp_path / "c.json"
    save_curves(path, example_curves(K=24))
    r = pdeanim("surface", path, "-o", tmp_path / "x.obj", "--smoothing", "2")
    assert r.returncode == 0, r.stderr
    # vertex order kept: the OBJ's v lines are the mesh's vertices
    v = np.array([list(map(float, line.split()[1:4])) for line in (tmp_path / "x.obj").read_text().splitlines()
                  if line.startswith("v ")])
    assert v.shape[1] == 3 and len(v) > 100


@pytest.mark.parametrize("args,message", [
    (["surface", "missing.json", "-o", "x.obj"], "no such file"),
    (["surface", "builtin:whale", "-o", "x.obj"], "valid: dolphin, eel, example"),
    (["surface", "builtin:example", "-o", "x.fbx"], "unknown mesh format"),
    (["surface", "builtin:example", "-o", "x.obj", "--grid", "banana"], "41x41"),
    (["surface", "builtin:example", "-o", "x.obj", "--smoothing", "-1"], "positive"),
    (["surface", "builtin:example", "-o", "x.obj", "--modes", "50"], "K//2 - 1"),
])
def test_bad_input_is_a_clear_error(tmp_path, args, message):
    r = pdeanim(*args, cwd=tmp_path)
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert message in r.stderr and "Traceback" not in r.stderr


def test_bad_curve_file_on_the_command_line(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text('{"curves": [[[0, 0, 0], [1, 1]]]}')
    r = pdeanim("surface", bad, "-o", tmp_path / "x.obj")
    assert r.returncode == 2 and "bad.json" in r.stderr and "'curves'" in r.stderr


def test_unwritable_outputs_are_clear_errors(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    folder = tmp_path / "x.glb"
    folder.mkdir()
    for out, message in [(blocker / "a.glb", "cannot create its folder"), (folder, "is a folder")]:
        r = pdeanim("surface", "builtin:example", "-o", out, "--force")
        assert r.returncode == 2 and message in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file", "x.glb"]  # nothing half-written left behind
