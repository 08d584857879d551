"""Round trips through Blender itself (bpy in its own venv, .venv-blender, numpy<2).

Blender imports each export and its *evaluated* mesh is compared with the source frames:
morph-target .glb (shape keys + action), skinned .glb (armature), PC2 and MDD on the OBJ
(Mesh Cache modifier), and .usdc (Mesh Sequence Cache). Skipped unless
``.venv-blender/bin/python`` exists (``python3 -m venv .venv-blender &&
.venv-blender/bin/pip install bpy==5.0.1``).
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
from test_io_gltf import _bar_rig
from test_io_samples import swim

from pdeanim.io import write_animation
from pdeanim.io.gltf import read_glb_animation, write_skinned_glb
from pdeanim.io.usd import usd_available

ROOT = Path(__file__).resolve().parents[1]
BLENDER_PY = ROOT / ".venv-blender" / "bin" / "python"

pytestmark = pytest.mark.skipif(not BLENDER_PY.is_file(),
                                reason="no .venv-blender with bpy (pip install bpy==5.0.1 in its own venv)")

SCRIPT = r'''
import bpy, json, sys
import numpy as np
D = sys.argv[-1]

def reset():
    bpy.ops.wm.read_factory_settings(use_empty=True)

def to_gltf(b):  # Blender Z-up (x, y, z) -> glTF Y-up (x, z, -y)
    return np.stack([b[:, 0], b[:, 2], -b[:, 1]], 1)

def evaluated(obj, frame):
    bpy.context.scene.frame_set(frame)
    ev = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
    me = ev.to_mesh()
    co = np.empty(len(me.vertices) * 3)
    me.vertices.foreach_get("co", co)
    ev.to_mesh_clear()
    mw = np.array(obj.matrix_world)
    return to_gltf(co.reshape(-1, 3) @ mw[:3, :3].T + mw[:3, 3])

def err(obj, expect):
    got = [evaluated(obj, k) for k in range(len(expect))]
    if any(g.shape != e.shape for g, e in zip(got, expect)):
        return float("inf")
    return float(max(np.abs(g - e).max() for g, e in zip(got, expect)))

def mesh():
    return [o for o in bpy.data.objects if o.type == "MESH"][0]

out = {}
fish = np.load(f"{D}/fish.npy")
closed = np.concatenate([fish, fish[:1]])
reset(); bpy.ops.import_scene.gltf(filepath=f"{D}/fish.glb")
out["glb_morph"] = err(mesh(), closed)
out["glb_morph_keys"] = len(mesh().data.shape_keys.key_blocks) - 1
out["glb_morph_range"] = list(bpy.data.actions[0].frame_range)
reset(); bpy.ops.import_scene.gltf(filepath=f"{D}/bar.glb")
out["glb_skin"] = err(mesh(), np.load(f"{D}/bar.npy"))
out["glb_skin_bones"] = len([o for o in bpy.data.objects if o.type == "ARMATURE"][0].data.bones)
for cache, fmt in (("fish.pc2", "PC2"), ("fishm.mdd", "MDD")):
    reset(); bpy.ops.wm.obj_import(filepath=f"{D}/{cache.split('.')[0]}.obj")
    obj = bpy.data.objects[0]
    m = obj.modifiers.new("cache", "MESH_CACHE")
    m.cache_format = fmt
    m.filepath = f"{D}/{cache}"
    out[fmt] = err(obj, fish)
try:
    reset(); bpy.ops.wm.usd_import(filepath=f"{D}/fish.usdc")
    out["usdc"] = err(mesh(), closed)
except (OSError, RuntimeError, IndexError):
    pass
print("RESULT " + json.dumps(out))
'''


def test_blender_reads_every_export(tmp_path):
    anim = swim(12, fps=24.0)
    np.save(tmp_path / "fish.npy", anim.frames)
    write_animation(tmp_path / "fish.glb", anim)
    write_animation(tmp_path / "fish.pc2", anim)
    write_animation(tmp_path / "fishm.mdd", anim)
    if usd_available():
        write_animation(tmp_path / "fish.usdc", anim)
    rig = _bar_rig(12)
    bar = write_skinned_glb(tmp_path / "bar.glb", **rig)
    np.save(tmp_path / "bar.npy", read_glb_animation(bar)[0])
    (tmp_path / "check.py").write_text(SCRIPT)
    proc = subprocess.run([str(BLENDER_PY), str(tmp_path / "check.py"), str(tmp_path)],
                          capture_output=True, text=True, timeout=300)
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")]
    assert proc.returncode == 0 and lines, proc.stdout[-2000:] + proc.stderr[-2000:]
    res = json.loads(lines[-1][len("RESULT "):])
    assert res["glb_morph_keys"] == 11 and res["glb_morph_range"] == [0.0, 12.0]
    assert res["glb_skin_bones"] == 4
    for key in ("glb_morph", "glb_skin", "PC2", "MDD") + (("usdc",) if usd_available() else ()):
        assert res[key] < 1e-5, (key, res)
