#!/usr/bin/env python3
"""Structure summary of .glb/.gltf files, standard library only (no numpy, no bpy).

    python3 bench/peers/gltf_stats.py FILE... [--json | --fields a,b,...]

Per file: triangles (as drawn: every node that references a mesh draws it once; TRIANGLES
primitives only, STRIP/FAN counted as n-2), skinned triangles (primitives drawn by a node
with a skin), vertices (sum of POSITION counts per drawn primitive), nodes, meshes,
primitives, skins (joint counts), morph-target primitives, materials, animations (count,
channels, total keyframes, max duration) and the extensions used / required.
Only the JSON chunk and accessor headers are read, so this is fast on any size.
Exit 1 if a file cannot be parsed.
"""
import json
import os
import struct
import sys
import urllib.parse


def load_json(path):
    with open(path, "rb") as f:
        data = f.read()
    if data[:4] == b"glTF":
        _magic, _version, _length = struct.unpack_from("<III", data, 0)
        clen, ctype = struct.unpack_from("<II", data, 12)
        if ctype != 0x4E4F534A:
            raise ValueError("first GLB chunk is not JSON")
        return json.loads(data[20:20 + clen].decode("utf-8"))
    return json.loads(data.decode("utf-8"))


def tri_count(gltf, prim):
    mode = prim.get("mode", 4)
    acc = gltf["accessors"]
    if "indices" in prim:
        n = acc[prim["indices"]]["count"]
    else:
        n = acc[prim["attributes"]["POSITION"]]["count"]
    if mode == 4:
        return n // 3
    if mode in (5, 6):
        return max(0, n - 2)
    return 0


def stats(path):
    g = load_json(path)
    nodes = g.get("nodes", [])
    meshes = g.get("meshes", [])
    acc = g.get("accessors", [])
    tris = skinned_tris = verts = 0
    drawn_meshes = 0
    for n in nodes:
        if "mesh" not in n:
            continue
        drawn_meshes += 1
        for p in meshes[n["mesh"]].get("primitives", []):
            t = tri_count(g, p)
            tris += t
            if "skin" in n:
                skinned_tris += t
            verts += acc[p["attributes"]["POSITION"]]["count"]
    anims = g.get("animations", [])
    keys = 0
    dur = 0.0
    chans = 0
    for a in anims:
        chans += len(a.get("channels", []))
        for s in a.get("samplers", []):
            inp = acc[s["input"]]
            keys += inp["count"]
            if inp.get("max"):
                dur = max(dur, float(inp["max"][0]))
    return {
        "file": path,
        "generator": g.get("asset", {}).get("generator"),
        "triangles": tris,
        "skinnedTriangles": skinned_tris,
        "vertices": verts,
        "nodes": len(nodes),
        "meshNodes": drawn_meshes,
        "meshes": len(meshes),
        "primitives": sum(len(m.get("primitives", [])) for m in meshes),
        "morphPrimitives": sum(1 for m in meshes for p in m.get("primitives", []) if p.get("targets")),
        "skins": [len(s.get("joints", [])) for s in g.get("skins", [])],
        "materials": len(g.get("materials", [])),
        "animations": len(anims),
        "animationChannels": chans,
        "animationKeys": keys,
        "animationMaxSeconds": round(dur, 4),
        "extensionsUsed": g.get("extensionsUsed", []),
        "extensionsRequired": g.get("extensionsRequired", []),
    }


def main(argv):
    as_json = False
    fields = None
    files = []
    it = iter(argv)
    for a in it:
        if a == "--json":
            as_json = True
        elif a == "--fields":
            fields = next(it, "").split(",")
        elif a.startswith("-"):
            files = []
            break
        else:
            files.append(a)
    if not files:
        print("usage: " + __doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 2
    rc = 0
    for f in files:
        try:
            r = stats(f)
        except Exception as e:  # report and go on
            r = {"file": f, "error": f"{type(e).__name__}: {e}"}
            rc = 1
        if fields and "error" in r:
            print(f"gltf_stats.py: {f}: {r['error']}", file=sys.stderr)
        elif fields:
            print(" ".join(str(r.get(k)) for k in fields))
        elif as_json:
            print(json.dumps(r))
        else:
            print(" ".join(f"{k}={v}" for k, v in r.items()))
    return rc


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
