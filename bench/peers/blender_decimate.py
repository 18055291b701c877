#!/usr/bin/env python3
"""Peer runner: a LOD made by Blender's Decimate modifier (bpy 5.0.1 as a Python module).

    <blender venv>/bin/python bench/peers/blender_decimate.py IN OUT RATIO [options]

    IN      .glb / .gltf
    OUT     .glb to write
    RATIO   Decimate ratio, 0 < RATIO <= 1 (fraction of faces kept, per mesh object)

Options:
    --drop-shape-keys  meshes with shape keys (glTF morph targets) are decimated after
                       removing their shape keys (the morph targets and their weight
                       animation are lost). Default: such meshes are left untouched, at full
                       resolution, and reported as skipped.
    --json             also print one JSON line with all the numbers (before seconds=).

The <blender venv> is the one bench/peers/setup.sh recorded in bench/.peers/blender-venv
(by default tests/external/.venv-blender). Started with any other python, this script
re-executes itself with that one.

What it does, the way a user would do it in Blender:
  1. wm.read_factory_settings(use_empty=True): empty scene, factory preferences, 24 fps.
  2. import_scene.gltf with the importer's defaults: bone_heuristic='BLENDER',
     guess_original_bind_pose=True (the armature's rest pose is set to the bind pose
     given by the inverse bind matrices), merge_vertices=False (every glTF vertex stays
     a Blender vertex: UV / normal seams stay open edges), import_shading='NORMALS'
     (custom split normals are kept). Each glTF mesh (all its primitives) becomes ONE
     Blender object; skinning becomes vertex groups + an Armature modifier.
  3. For every mesh object (not the importer's bone-shape Icosphere), a Decimate
     modifier (COLLAPSE, ratio=RATIO, no triangulate / symmetry / vertex-group factor) is
     added and moved to the TOP of the stack, BEFORE the Armature modifier, so it works
     on the rest (= bind) pose, and only that modifier is applied (object.modifier_apply).
     The collapse interpolates vertex-group weights, UVs and the other layers. The
     Armature modifier stays, so the skin is kept. A mesh shared by several objects is
     decimated once and stays shared.
     Meshes with shape keys: Blender refuses to apply a modifier to them ("Modifier
     cannot be applied to a mesh with shape keys"). Default: skip them (see above);
     --drop-shape-keys removes the keys first.
  4. export_scene.gltf, GLB, with skins, animations, materials, morph targets:
       export_def_bones=False        all bones are exported, not only deforming ones
       export_rest_position_armature=True (default) joints' node TRS = armature rest pose
       export_force_sampling=False   write the actions' keyframes as they are; the
                                     default (True) would resample every clip at the
                                     scene's 24 fps
       export_animation_mode='ACTIONS', export_optimize_animation_size=True (defaults)
       export_apply=False            nothing else is applied (the Armature modifier is
                                     exported as a skin, not baked)
       export_yup=True, export_influence_nb=4 (defaults)
     The inverse bind matrices are recomputed from the armature's rest pose (which
     the importer set from the original ones).

Output (stdout): a few key=value lines, and as the LAST line `seconds=<float>`: the
decimation (modifier add + apply on every mesh) plus the export, in wall seconds. Import
time is printed separately as import_seconds= and is not included. Blender's own chatter
goes to stderr.
Exit: 0 ok, 1 import / decimate / export failed, 2 usage or setup problem.
"""
import json
import os
import sys
import time
import traceback
from contextlib import contextmanager

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))


def usage(msg=None):
    if msg:
        print(f"blender_decimate.py: {msg}", file=sys.stderr)
    print("usage: python bench/peers/blender_decimate.py IN OUT RATIO [--drop-shape-keys] [--json]",
          file=sys.stderr)
    sys.exit(2)


def venv_python():
    rec = os.path.join(ROOT, "bench", ".peers", "blender-venv")
    if os.path.isfile(rec):
        with open(rec) as f:
            d = f.read().strip()
    else:
        d = os.path.join(ROOT, "tests", "external", ".venv-blender")
    return os.path.join(d, "bin", "python")


@contextmanager
def stdout_to_stderr():
    """Send fd 1 to fd 2: Blender's C code and the glTF add-on print to stdout."""
    sys.stdout.flush()
    saved = os.dup(1)
    os.dup2(2, 1)
    try:
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


def op_error(e):
    """bpy wraps operator failures in a RuntimeError holding a whole traceback: keep the point."""
    lines = [ln for ln in str(e).splitlines() if ln.strip()]
    top = [ln for ln in lines if not ln[0].isspace() and not ln.startswith(("Location:", "Traceback"))]
    return (top[-1] if top else (lines[0] if lines else repr(e))).strip()


def tri_count(mesh):
    mesh.calc_loop_triangles()
    return len(mesh.loop_triangles)


def main(argv):
    args = [a for a in argv if not a.startswith("--")]
    opts = [a for a in argv if a.startswith("--")]
    for o in opts:
        if o in ("--help", "-h"):
            print(__doc__)
            return 0
        if o not in ("--drop-shape-keys", "--json"):
            usage(f"unknown option {o}")
    if len(args) != 3:
        usage(f"expected IN OUT RATIO, got {len(args)} argument(s)")
    src, dst, ratio_s = args
    drop_keys = "--drop-shape-keys" in opts
    as_json = "--json" in opts
    if not os.path.isfile(src):
        usage(f"input file not found: {src}")
    if not src.lower().endswith((".glb", ".gltf")):
        usage(f"input must be .glb or .gltf: {src}")
    if not dst.endswith(".glb"):
        usage(f"output must end in .glb: {dst}")
    try:
        ratio = float(ratio_s)
    except ValueError:
        ratio = -1.0
    if not 0.0 < ratio <= 1.0:
        usage(f"RATIO must be a number with 0 < RATIO <= 1, got '{ratio_s}'")

    try:
        with stdout_to_stderr():
            import bpy
    except ImportError as e:
        py = venv_python()
        if os.path.exists(py) and os.path.realpath(sys.prefix) != os.path.realpath(os.path.dirname(os.path.dirname(py))):
            os.execv(py, [py, os.path.abspath(__file__), *argv])
        print(f"blender_decimate.py: cannot import bpy ({e}); run bench/peers/setup.sh and use "
              f"{py}", file=sys.stderr)
        return 2

    rec = {"file": src, "out": dst, "ratio": ratio, "blender": bpy.app.version_string}
    skipped, dropped, notes = [], [], []

    # 1-2. empty scene, import -----------------------------------------------------------
    t0 = time.perf_counter()
    try:
        with stdout_to_stderr():
            bpy.ops.wm.read_factory_settings(use_empty=True)
            res = bpy.ops.import_scene.gltf(filepath=os.path.abspath(src))
    except Exception as e:
        print(f"blender_decimate.py: error: import of {src} failed: {op_error(e)}", file=sys.stderr)
        return 1
    if "FINISHED" not in res:
        print(f"blender_decimate.py: error: import_scene.gltf returned {sorted(res)}", file=sys.stderr)
        return 1
    t_import = time.perf_counter() - t0

    scene = bpy.context.scene
    objs = list(scene.objects)
    arms = [o for o in objs if o.type == "ARMATURE"]
    # The importer adds a bone-display mesh ("Icosphere", collection glTF_not_exported) used
    # as the pose bones' custom shape: not part of the asset, never decimated or exported.
    shapes = {pb.custom_shape for a in arms for pb in a.pose.bones if pb.custom_shape}
    meshes = [o for o in objs if o.type == "MESH" and o not in shapes
              and not any(c.name == "glTF_not_exported" for c in o.users_collection)]
    rec["armatures"] = len(arms)
    rec["meshObjects"] = len(meshes)
    rec["skinnedObjects"] = sum(1 for o in meshes if any(m.type == "ARMATURE" for m in o.modifiers))
    rec["triangles_in"] = sum(tri_count(o.data) for o in meshes)

    # 3. decimate ----------------------------------------------------------------------------
    t1 = time.perf_counter()
    by_data = {}
    for o in meshes:
        by_data.setdefault(o.data.name, []).append(o)
    for name, users in by_data.items():
        obj = users[0]
        me = obj.data
        if me.shape_keys is not None and len(me.shape_keys.key_blocks):
            if not drop_keys:
                skipped.append(f"{obj.name} ({len(me.shape_keys.key_blocks) - 1} shape keys, "
                               f"{tri_count(me)} tris kept)")
                continue
            nkeys = len(me.shape_keys.key_blocks) - 1
            obj.shape_key_clear()  # the basis stays as the mesh; the targets are gone
            dropped.append(f"{obj.name} ({nkeys} shape keys)")
        mod = obj.modifiers.new(name="skinlod_peer_decimate", type="DECIMATE")
        mod.decimate_type = "COLLAPSE"
        mod.ratio = ratio
        mod.use_collapse_triangulate = False
        mod.use_symmetry = False
        # top of the stack: before the Armature modifier, i.e. on the rest (bind) pose
        obj.modifiers.move(len(obj.modifiers) - 1, 0)
        assert obj.modifiers[0] == mod
        try:
            with bpy.context.temp_override(object=obj, active_object=obj, selected_objects=[obj],
                                           selected_editable_objects=[obj]):
                with stdout_to_stderr():
                    r = bpy.ops.object.modifier_apply(modifier=mod.name, single_user=len(users) > 1)
        except Exception as e:
            print(f"blender_decimate.py: error: applying Decimate on {obj.name} failed: {op_error(e)}",
                  file=sys.stderr)
            return 1
        if "FINISHED" not in r:
            print(f"blender_decimate.py: error: modifier_apply on {obj.name} returned {sorted(r)}",
                  file=sys.stderr)
            return 1
        for other in users[1:]:          # keep instancing: the others share the decimated mesh
            other.data = obj.data
        left = [m.type for m in obj.modifiers]
        if "DECIMATE" in left:
            print(f"blender_decimate.py: error: Decimate still on {obj.name} after apply", file=sys.stderr)
            return 1
    t_dec = time.perf_counter() - t1
    rec["triangles_out"] = sum(tri_count(o.data) for o in meshes)
    rec["skinnedObjectsAfter"] = sum(1 for o in meshes if any(m.type == "ARMATURE" for m in o.modifiers))
    rec["emptyVertexGroupsObjects"] = sum(
        1 for o in meshes if any(m.type == "ARMATURE" for m in o.modifiers) and len(o.vertex_groups) == 0)

    # 4. export ------------------------------------------------------------------------------
    os.makedirs(os.path.dirname(os.path.abspath(dst)), exist_ok=True)
    t2 = time.perf_counter()
    try:
        with stdout_to_stderr():
            res = bpy.ops.export_scene.gltf(
                filepath=os.path.abspath(dst),
                check_existing=False,
                export_format="GLB",
                export_skins=True,
                export_def_bones=False,
                export_rest_position_armature=True,
                export_animations=True,
                export_animation_mode="ACTIONS",
                export_force_sampling=False,
                export_optimize_animation_size=True,
                export_materials="EXPORT",
                export_morph=True,
                export_apply=False,
                export_yup=True,
                export_influence_nb=4,
            )
    except Exception as e:
        print(f"blender_decimate.py: error: export to {dst} failed: {op_error(e)}", file=sys.stderr)
        return 1
    if "FINISHED" not in res or not os.path.isfile(dst) or os.path.getsize(dst) == 0:
        print(f"blender_decimate.py: error: export_scene.gltf returned {sorted(res)}, no output", file=sys.stderr)
        return 1
    t_exp = time.perf_counter() - t2

    rec.update({
        "skippedShapeKeyMeshes": skipped,
        "droppedShapeKeys": dropped,
        "import_seconds": round(t_import, 4),
        "decimate_seconds": round(t_dec, 4),
        "export_seconds": round(t_exp, 4),
        "seconds": round(t_dec + t_exp, 4),
    })
    print(f"blender {rec['blender']}")
    print(f"objects: meshes={rec['meshObjects']} skinned={rec['skinnedObjects']} "
          f"skinned_after={rec['skinnedObjectsAfter']} armatures={rec['armatures']}")
    print(f"triangles_in={rec['triangles_in']} triangles_out={rec['triangles_out']} (Blender's count, "
          f"after import, before export)")
    for s in skipped:
        print(f"skipped (shape keys; use --drop-shape-keys to decimate them): {s}")
    for s in dropped:
        print(f"shape keys removed (--drop-shape-keys): {s}")
    if rec["emptyVertexGroupsObjects"]:
        print(f"warning: {rec['emptyVertexGroupsObjects']} skinned object(s) without vertex groups")
    print(f"import_seconds={t_import:.4f} decimate_seconds={t_dec:.4f} export_seconds={t_exp:.4f}")
    if as_json:
        print(json.dumps(rec))
    print(f"seconds={t_dec + t_exp:.4f}")
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main(sys.argv[1:]))
    except SystemExit:
        raise
    except Exception:
        traceback.print_exc()
        print("blender_decimate.py: error: unexpected failure (traceback above)", file=sys.stderr)
        sys.exit(1)
