#!/usr/bin/env python3
"""Import glTF/GLB files with Blender's own importer (bpy as a Python module).

    tests/external/.venv-blender/bin/python tests/external/blender_load.py FILE... [--frames N]

For each file: wm.read_factory_settings(use_empty=True), then import_scene.gltf. Reports
armatures, bones, meshes with an Armature modifier, actions, animations (NLA strips / glTF
clips as Blender sees them), triangles; then evaluates the skinned meshes at a few frames of
the first action's range and checks that every deformed vertex is finite.

Prints ONE JSON LINE per file on stdout (Blender's and the importer's chatter go to stderr).
Exit 1 if any import fails or a file has no armature (or deforms to non-finite vertices);
exit 2 on usage / setup problems.
"""
import json
import math
import os
import sys
import time
import traceback
from contextlib import contextmanager


def usage(msg=None):
    if msg:
        print(f"error: {msg}", file=sys.stderr)
    print("usage: blender_load.py FILE... [--frames N]", file=sys.stderr)
    sys.exit(2)


@contextmanager
def stdout_to_stderr():
    """Send fd 1 to fd 2 (Blender C code and the importer print to stdout)."""
    sys.stdout.flush()
    saved = os.dup(1)
    os.dup2(2, 1)
    try:
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


def tri_count(mesh):
    mesh.calc_loop_triangles()
    return len(mesh.loop_triangles)


def check_one(bpy, np, path, frames):
    rec = {"file": path, "ok": False}
    t0 = time.time()
    with stdout_to_stderr():
        bpy.ops.wm.read_factory_settings(use_empty=True)
        if not os.path.isfile(path):
            raise FileNotFoundError(path)
        result = bpy.ops.import_scene.gltf(filepath=os.path.abspath(path))
    if "FINISHED" not in result:
        raise RuntimeError(f"import_scene.gltf returned {sorted(result)}")
    rec["importMs"] = round((time.time() - t0) * 1000)

    objs = list(bpy.context.scene.objects)
    arms = [o for o in objs if o.type == "ARMATURE"]
    # The importer adds a bone-display mesh (an "Icosphere" in collection glTF_not_exported)
    # used as the pose bones' custom shape: it is not part of the asset, so leave it out.
    shapes = {pb.custom_shape for a in arms for pb in a.pose.bones if pb.custom_shape}
    meshes = [o for o in objs if o.type == "MESH" and o not in shapes
              and not any(c.name == "glTF_not_exported" for c in o.users_collection)]
    skinned = [o for o in meshes
               if any(m.type == "ARMATURE" and m.object is not None for m in o.modifiers)]
    rec["armatures"] = len(arms)
    rec["bones"] = sum(len(a.data.bones) for a in arms)
    rec["meshes"] = len(meshes)
    rec["skinnedMeshes"] = len(skinned)
    rec["triangles"] = sum(tri_count(o.data) for o in meshes)
    rec["skinnedTriangles"] = sum(tri_count(o.data) for o in skinned)
    rec["skinnedWithoutGroups"] = sum(1 for o in skinned if len(o.vertex_groups) == 0)
    rec["actions"] = len(bpy.data.actions)
    rec["actionNames"] = sorted(a.name for a in bpy.data.actions)[:50]
    # The importer puts each glTF animation on NLA tracks (one strip per animation per object).
    strips = set()
    for o in objs:
        ad = o.animation_data
        if ad:
            for tr in ad.nla_tracks:
                for s in tr.strips:
                    strips.add(tr.name or s.name)
    rec["nlaAnimations"] = len(strips)

    # Deform the skinned meshes at a few frames of the first action's range.
    scene = bpy.context.scene
    act = None
    for a in arms:
        ad = a.animation_data
        if ad and ad.action:
            act = ad.action
            break
    if act is None and bpy.data.actions:
        act = bpy.data.actions[0]
    f0, f1 = (act.frame_range if act else (scene.frame_start, scene.frame_start))
    rec["frameRange"] = [round(f0, 3), round(f1, 3)]
    nonfinite = 0
    evaluated = 0
    steps = max(1, frames)
    for i in range(steps):
        f = f0 + (f1 - f0) * (i / max(1, steps - 1))
        with stdout_to_stderr():
            scene.frame_set(int(math.floor(f)), subframe=f - math.floor(f))
            dg = bpy.context.evaluated_depsgraph_get()
        for o in skinned:
            oe = o.evaluated_get(dg)
            me = oe.to_mesh()
            try:
                co = np.empty(len(me.vertices) * 3, dtype=np.float32)
                me.vertices.foreach_get("co", co)
                nonfinite += int(np.count_nonzero(~np.isfinite(co)))
                evaluated += 1
            finally:
                oe.to_mesh_clear()
    rec["framesEvaluated"] = steps
    rec["nonFiniteCoords"] = nonfinite

    problems = []
    if not arms:
        problems.append("no armature after import")
    if nonfinite:
        problems.append(f"{nonfinite} non-finite deformed vertex coordinates")
    rec["ok"] = not problems
    if problems:
        rec["error"] = "; ".join(problems)
    rec["ms"] = round((time.time() - t0) * 1000)
    return rec


def main(argv):
    files, frames = [], 3
    i = 0
    while i < len(argv):
        a = argv[i]
        if a == "--frames":
            i += 1
            if i >= len(argv):
                usage("--frames needs a number")
            frames = int(argv[i])
        elif a in ("-h", "--help"):
            usage()
        elif a.startswith("--"):
            usage(f"unknown option {a}")
        else:
            files.append(a)
        i += 1
    if not files:
        usage("no input file")
    venv_py = os.path.join(os.path.dirname(os.path.abspath(__file__)), ".venv-blender", "bin", "python")
    try:
        with stdout_to_stderr():
            import bpy  # noqa: F401
            import numpy as np
    except ImportError as e:
        # Started with another interpreter: hand over to the venv's python if there is one.
        if os.path.exists(venv_py) and os.path.realpath(sys.prefix) != os.path.realpath(os.path.dirname(os.path.dirname(venv_py))):
            os.execv(venv_py, [venv_py, os.path.abspath(__file__), *argv])
        print(f"error: cannot import bpy/numpy ({e}); run tests/external/setup.sh and use "
              f"tests/external/.venv-blender/bin/python", file=sys.stderr)
        return 2
    except Exception as e:  # pragma: no cover - setup problem
        print(f"error: cannot import bpy/numpy ({e}); run tests/external/setup.sh and use "
              f"tests/external/.venv-blender/bin/python", file=sys.stderr)
        return 2

    failed = False
    for f in files:
        try:
            rec = check_one(bpy, np, f, frames)
        except Exception as e:
            traceback.print_exc(file=sys.stderr)
            lines = [ln for ln in str(e).splitlines() if ln.strip()]
            msg = lines[0] if lines else ""
            if msg.endswith("Traceback (most recent call last):"):
                # bpy wraps a failing operator in a RuntimeError whose text is the whole
                # traceback plus a "Location:" line: keep the exception line itself.
                top = [ln for ln in lines[1:] if not ln[0].isspace() and not ln.startswith("Location:")]
                msg = top[-1] if top else msg
            rec = {"file": f, "ok": False, "error": f"{type(e).__name__}: {msg}"}
        rec["blender"] = bpy.app.version_string
        if not rec["ok"]:
            failed = True
        print(json.dumps(rec), flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
