#!/usr/bin/env python3
"""Did a peer tool change the skeleton, the bind pose or the animation? (standard library only)

    python3 bench/peers/skin_diff.py ORIG OUT [--hz N] [--json]

Compares the SKINNING MATRICES (joint world matrix x inverse bind matrix, i.e. what a
renderer applies to bind-space vertices) of ORIG and OUT, joint by joint (matched by
node name, else by index in skin.joints), at the node rest pose and in every animation (matched by name, else by
index) sampled at N Hz (default 60) plus every original key time. Node restructuring,
re-rooted armatures, re-computed inverse bind matrices, resampled / re-keyed /
quantized clips all show up here only if they change where a bound vertex ends up.

Each matrix pair is measured on 9 probe points (the 8 corners and the centre of the
bind-space bounding box of the vertices each joint actually weights, per skinned mesh node
of ORIG; OUT's node is matched by node name, else mesh name, else order) as
max |M_orig p - M_out p|, in % of the diagonal of ORIG's skinned bounding box at rest
(world space). Only joints with a nonzero weight in ORIG are measured. A perfect
round trip gives ~1e-5 % (float noise).

Prints one line per clip ("rest" first) with max and mean deviation and the worst
joint/time; --json prints one JSON object instead. Exit 1 if a file cannot be read,
0 otherwise (this is a measurement, not a pass/fail check).
"""
import base64
import bisect
import json
import math
import os
import struct
import sys
import urllib.parse

# ---------------------------------------------------------------- loading


def load(path):
    with open(path, "rb") as f:
        data = f.read()
    bin_chunk = None
    if data[:4] == b"glTF":
        off = 12
        js = None
        while off < len(data):
            clen, ctype = struct.unpack_from("<II", data, off)
            chunk = data[off + 8: off + 8 + clen]
            if ctype == 0x4E4F534A:
                js = json.loads(chunk.decode("utf-8"))
            elif ctype == 0x004E4942:
                bin_chunk = chunk
            off += 8 + clen
    else:
        js = json.loads(data.decode("utf-8"))
    d = os.path.dirname(os.path.abspath(path))
    bufs = []
    for b in js.get("buffers", []):
        uri = b.get("uri")
        if uri is None:
            bufs.append(bin_chunk)
        elif uri.startswith("data:"):
            bufs.append(base64.b64decode(uri.split(",", 1)[1]))
        else:
            with open(os.path.join(d, urllib.parse.unquote(uri)), "rb") as f:
                bufs.append(f.read())
    return js, bufs


CT = {5120: ("b", 1, 127.0), 5121: ("B", 1, 255.0), 5122: ("h", 2, 32767.0),
      5123: ("H", 2, 65535.0), 5125: ("I", 4, None), 5126: ("f", 4, None)}
NC = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}


def read_view(js, bufs, view_i, byte_off, count, comps, ct):
    fmt, size, _ = CT[ct]
    v = js["bufferViews"][view_i]
    buf = bufs[v["buffer"]]
    base = v.get("byteOffset", 0) + byte_off
    stride = v.get("byteStride") or comps * size
    out = []
    st = struct.Struct("<" + fmt * comps)
    for i in range(count):
        out.append(st.unpack_from(buf, base + i * stride))
    return out


def accessor(js, bufs, i):
    a = js["accessors"][i]
    comps = NC[a["type"]]
    ct = a["componentType"]
    n = a["count"]
    if "bufferView" in a:
        rows = read_view(js, bufs, a["bufferView"], a.get("byteOffset", 0), n, comps, ct)
    else:
        rows = [(0,) * comps] * n
    sp = a.get("sparse")
    if sp:
        rows = list(rows)
        idx = read_view(js, bufs, sp["indices"]["bufferView"], sp["indices"].get("byteOffset", 0),
                        sp["count"], 1, sp["indices"]["componentType"])
        val = read_view(js, bufs, sp["values"]["bufferView"], sp["values"].get("byteOffset", 0),
                        sp["count"], comps, ct)
        for (k,), v in zip(idx, val):
            rows[k] = v
    norm = CT[ct][2]
    if a.get("normalized") and norm:
        rows = [tuple(max(x / norm, -1.0) for x in r) for r in rows]
    return [tuple(float(x) for x in r) for r in rows]


# ---------------------------------------------------------------- math (4x4 row-major lists)


def mat_mul(a, b):
    """4x4 product; both are affine (last row 0 0 0 1), as every glTF node / IBM matrix is."""
    a0, a1, a2 = a[0], a[1], a[2]
    b0, b1, b2 = b[0], b[1], b[2]
    return [[a0[0] * b0[j] + a0[1] * b1[j] + a0[2] * b2[j] + (a0[3] if j == 3 else 0.0) for j in range(4)],
            [a1[0] * b0[j] + a1[1] * b1[j] + a1[2] * b2[j] + (a1[3] if j == 3 else 0.0) for j in range(4)],
            [a2[0] * b0[j] + a2[1] * b1[j] + a2[2] * b2[j] + (a2[3] if j == 3 else 0.0) for j in range(4)],
            [0.0, 0.0, 0.0, 1.0]]


def from_col_major(m):
    return [[m[c * 4 + r] for c in range(4)] for r in range(4)]


def trs_matrix(t, r, s):
    x, y, z, w = r
    n = math.sqrt(x * x + y * y + z * z + w * w) or 1.0
    x, y, z, w = x / n, y / n, z / n, w / n
    R = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
         [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
         [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    return [[R[0][0] * s[0], R[0][1] * s[1], R[0][2] * s[2], t[0]],
            [R[1][0] * s[0], R[1][1] * s[1], R[1][2] * s[2], t[1]],
            [R[2][0] * s[0], R[2][1] * s[1], R[2][2] * s[2], t[2]],
            [0.0, 0.0, 0.0, 1.0]]


def mat_inv(m):
    a = [list(r) + [float(i == j) for j in range(4)] for i, r in enumerate(m)]
    for c in range(4):
        piv = max(range(c, 4), key=lambda r: abs(a[r][c]))
        if abs(a[piv][c]) < 1e-300:
            raise ValueError("singular matrix")
        a[c], a[piv] = a[piv], a[c]
        f = a[c][c]
        a[c] = [x / f for x in a[c]]
        for r in range(4):
            if r != c and a[r][c] != 0.0:
                g = a[r][c]
                a[r] = [x - g * y for x, y in zip(a[r], a[c])]
    return [r[4:] for r in a]


def apply(m, p):
    return tuple(m[i][0] * p[0] + m[i][1] * p[1] + m[i][2] * p[2] + m[i][3] for i in range(3))


def slerp(a, b, u):
    d = sum(x * y for x, y in zip(a, b))
    if d < 0:
        b = tuple(-x for x in b)
        d = -d
    if d > 0.9995:
        r = tuple(x + (y - x) * u for x, y in zip(a, b))
    else:
        th = math.acos(min(1.0, d))
        s0 = math.sin((1 - u) * th) / math.sin(th)
        s1 = math.sin(u * th) / math.sin(th)
        r = tuple(s0 * x + s1 * y for x, y in zip(a, b))
    n = math.sqrt(sum(x * x for x in r)) or 1.0
    return tuple(x / n for x in r)


# ---------------------------------------------------------------- model


class Model:
    def __init__(self, path):
        self.path = path
        js, bufs = load(path)
        self.js, self.bufs = js, bufs
        nodes = js.get("nodes", [])
        self.nodes = nodes
        self.parent = {}
        for i, n in enumerate(nodes):
            for c in n.get("children", []):
                self.parent[c] = i
        self.rest = []
        for n in nodes:
            if "matrix" in n:
                self.rest.append(("M", from_col_major(n["matrix"])))
            else:
                self.rest.append(("TRS", (tuple(n.get("translation", (0, 0, 0))),
                                          tuple(n.get("rotation", (0, 0, 0, 1))),
                                          tuple(n.get("scale", (1, 1, 1))))))
        self.name_to_node = {}
        for i, n in enumerate(nodes):
            self.name_to_node.setdefault(n.get("name", f"#node{i}"), i)
        # per skin: joint name -> (node, IBM)
        self.skins = []
        self.skin_order = []  # per skin: joint names in joints[] order
        for s in js.get("skins", []):
            ibms = accessor(js, bufs, s["inverseBindMatrices"]) if "inverseBindMatrices" in s else None
            d = {}
            for k, j in enumerate(s["joints"]):
                name = nodes[j].get("name", f"#node{j}")
                ibm = from_col_major(ibms[k]) if ibms else [[float(r == c) for c in range(4)] for r in range(4)]
                d.setdefault(name, (j, ibm))
            self.skins.append(d)
            self.skin_order.append([nodes[j].get("name", f"#node{j}") for j in s["joints"]])
        # skinned mesh nodes: (node index, node name, mesh name, skin index)
        self.skinned = [(i, n.get("name", ""), js["meshes"][n["mesh"]].get("name", ""), n["skin"])
                        for i, n in enumerate(nodes) if "mesh" in n and "skin" in n]
        self.anims = []
        for ai, a in enumerate(js.get("animations", [])):
            chans = {}
            tmax = 0.0
            for ch in a.get("channels", []):
                tgt = ch["target"]
                if "node" not in tgt or tgt["path"] == "weights":
                    continue
                smp = a["samplers"][ch["sampler"]]
                times = [t[0] for t in accessor(js, bufs, smp["input"])]
                vals = accessor(js, bufs, smp["output"])
                tmax = max(tmax, times[-1] if times else 0.0)
                chans[(tgt["node"], tgt["path"])] = (times, vals, smp.get("interpolation", "LINEAR"))
            self.anims.append({"name": a.get("name") or f"#anim{ai}", "index": ai,
                               "channels": chans, "duration": tmax})

    def weighted_boxes(self, node_i):
        """joint name -> (min, max) bind-space box of the vertices it weights in this node's mesh."""
        js, bufs = self.js, self.bufs
        boxes = {}
        n = self.nodes[node_i]
        joints = js["skins"][n["skin"]]["joints"]
        for p in js["meshes"][n["mesh"]]["primitives"]:
            at = p["attributes"]
            if "JOINTS_0" not in at or "WEIGHTS_0" not in at:
                continue
            pos = accessor(js, bufs, at["POSITION"])
            sets = [(accessor(js, bufs, at[f"JOINTS_{k}"]), accessor(js, bufs, at[f"WEIGHTS_{k}"]))
                    for k in range(8) if f"JOINTS_{k}" in at and f"WEIGHTS_{k}" in at]
            for vi, v in enumerate(pos):
                for J, W in sets:
                    for j, w in zip(J[vi], W[vi]):
                        if w > 0:
                            name = self.nodes[joints[int(j)]].get("name", f"#node{joints[int(j)]}")
                            lo, hi = boxes.get(name, (list(v), list(v)))
                            boxes[name] = ([min(a, b) for a, b in zip(lo, v)], [max(a, b) for a, b in zip(hi, v)])
        return boxes

    def sample(self, chan, t):
        times, vals, interp = chan
        cubic = interp == "CUBICSPLINE"
        val = (lambda k: vals[3 * k + 1]) if cubic else (lambda k: vals[k])
        if t <= times[0] or len(times) == 1:
            return val(0)
        if t >= times[-1]:
            return val(len(times) - 1)
        k = bisect.bisect_right(times, t) - 1
        t0, t1 = times[k], times[k + 1]
        u = (t - t0) / (t1 - t0) if t1 > t0 else 0.0
        if interp == "STEP":
            return val(k)
        if cubic:
            dt = t1 - t0
            p0, m0 = vals[3 * k + 1], vals[3 * k + 2]
            p1, m1 = vals[3 * (k + 1) + 1], vals[3 * (k + 1)]
            u2, u3 = u * u, u * u * u
            r = tuple((2 * u3 - 3 * u2 + 1) * a + (u3 - 2 * u2 + u) * dt * b + (-2 * u3 + 3 * u2) * c
                      + (u3 - u2) * dt * d for a, b, c, d in zip(p0, m0, p1, m1))
            return r
        a, b = val(k), val(k + 1)
        return None if a is None else (a, b, u)

    def local(self, i, anim, t):
        kind, rest = self.rest[i]
        chans = anim["channels"] if anim else {}
        if kind == "M" and not any((i, p) in chans for p in ("translation", "rotation", "scale")):
            return rest
        if kind == "M":  # animated node given as a matrix: spec forbids; treat rest as identity TRS
            T, R, S = (0, 0, 0), (0, 0, 0, 1), (1, 1, 1)
        else:
            T, R, S = rest
        out = {"translation": T, "rotation": R, "scale": S}
        for path in out:
            ch = chans.get((i, path))
            if ch is None:
                continue
            v = self.sample(ch, t)
            if isinstance(v, tuple) and len(v) == 3 and isinstance(v[0], tuple):
                a, b, u = v
                v = slerp(a, b, u) if path == "rotation" else tuple(x + (y - x) * u for x, y in zip(a, b))
            out[path] = v
        return trs_matrix(out["translation"], out["rotation"], out["scale"])

    def world(self, anim, t):
        cache = {}

        def w(i):
            if i not in cache:
                m = self.local(i, anim, t)
                p = self.parent.get(i)
                cache[i] = mat_mul(w(p), m) if p is not None else m
            return cache[i]
        return w

    def skin_matrices(self, anim, t, keys):
        """keys: (skin index, joint name) -> joint world x IBM"""
        w = self.world(anim, t)
        return {k: mat_mul(w(self.skins[k[0]][k[1]][0]), self.skins[k[0]][k[1]][1]) for k in keys}


def corners(lo, hi):
    pts = [(x, y, z) for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    pts.append(tuple((a + b) / 2 for a, b in zip(lo, hi)))
    return pts


def compare(orig_path, out_path, hz=60.0):
    A, B = Model(orig_path), Model(out_path)
    res = {"orig": orig_path, "out": out_path, "skinnedNodes": len(A.skinned), "units": [],
           "missingJoints": [], "clips": []}
    ident = [[float(i == j) for j in range(4)] for i in range(4)]
    # one unit per skinned mesh node of ORIG, matched to a skinned node of OUT by node name,
    # else mesh name, else position in the list, else OUT's first skinned node
    units = []  # (A skin, B skin, [joint names], probes {name: pts}, C)
    for k, (ni, nname, mname, sa) in enumerate(A.skinned):
        cand = ([u for u in B.skinned if nname and u[1] == nname]
                or [u for u in B.skinned if mname and u[2] == mname]
                or ([B.skinned[k]] if len(B.skinned) == len(A.skinned) else [])
                or B.skinned[:1])
        if not cand:
            res["error"] = "OUT has no skinned mesh node"
            return res
        sb = cand[0][3]
        boxes = A.weighted_boxes(ni)
        names = [n for n in boxes if n in A.skins[sa]]
        # joints are matched by name; unnamed or renamed joints (Blender names unnamed nodes)
        # by their index in skin.joints when both skins list the same number of joints
        oa, ob = A.skin_order[sa], B.skin_order[sb]
        bname = {}
        for n in names:
            if n in B.skins[sb]:
                bname[n] = n
            elif len(oa) == len(ob):
                bname[n] = ob[oa.index(n)]
        matched_by_index = sum(1 for n, m in bname.items() if n != m)
        res["missingJoints"] += [n for n in names if n not in bname and n not in res["missingJoints"]]
        names = [n for n in names if n in bname]
        if not names:
            continue
        probes = {n: corners(*boxes[n]) for n in names}
        # A tool may re-express the mesh in another bind space (p' = C p: axis conversion,
        # baked node transform) and recompute the IBMs to match (IBM' = IBM C^-1); the
        # deformation is then the same. C = inv(IBM'_j) IBM_j for any joint j whose bind
        # pose is unchanged; take the candidate that best explains all joints' IBMs.
        cands = [mat_mul(mat_inv(B.skins[sb][bname[n]][1]), A.skins[sa][n][1]) for n in names]

        def bind_err(C):
            return sum(max(math.dist(apply(A.skins[sa][n][1], p), apply(mat_mul(B.skins[sb][bname[n]][1], C), p))
                           for p in probes[n]) for n in names)
        C = min([ident] + cands, key=bind_err)
        units.append((sa, sb, names, probes, C, bname))
        res["units"].append({"node": nname or f"#node{ni}", "matched": cand[0][1] or f"#node{cand[0][0]}",
                             "weightedJoints": len(boxes), "matchedJoints": len(names),
                             "matchedByIndex": matched_by_index,
                             "bindSpaceChange": max(abs(C[i][j] - ident[i][j]) for i in range(4) for j in range(4)) > 1e-4,
                             "bindSpaceMatrix": [[round(x, 6) for x in r] for r in C]})
    if not units:
        res["error"] = "no weighted joint of ORIG found by name in OUT"
        return res
    keysA = [(u[0], n) for u in units for n in u[2]]
    keysB = [(u[1], u[5][n]) for u in units for n in u[2]]
    # diagonal of the skinned bbox at rest, world space
    M0 = A.skin_matrices(None, 0.0, keysA)
    wp = [apply(M0[(u[0], n)], p) for u in units for n in u[2] for p in u[3][n]]
    lo = [min(p[k] for p in wp) for k in range(3)]
    hi = [max(p[k] for p in wp) for k in range(3)]
    diag = math.dist(lo, hi) or 1.0
    res["restDiagonal"] = diag

    def measure(aa, ab, times):
        worst = (0.0, units[0][2][0], times[0])
        tot, cnt = 0.0, 0
        for t in times:
            MA = A.skin_matrices(aa, t, keysA)
            MB = B.skin_matrices(ab, t, keysB)
            for sa, sb, names, probes, C, bname in units:
                for n in names:
                    ma, mb = MA[(sa, n)], mat_mul(MB[(sb, bname[n])], C)
                    e = max(math.dist(apply(ma, p), apply(mb, p)) for p in probes[n])
                    tot += e
                    cnt += 1
                    if e > worst[0]:
                        worst = (e, n, t)
        return {"maxPct": 100 * worst[0] / diag, "meanPct": 100 * tot / max(cnt, 1) / diag,
                "worstJoint": worst[1], "worstTime": worst[2], "samples": len(times)}

    r = measure(None, None, [0.0])
    r["clip"] = "rest"
    res["clips"].append(r)
    by_name = {a["name"]: a for a in B.anims}
    for aa in A.anims:
        ab = by_name.get(aa["name"])
        if ab is None and len(A.anims) == len(B.anims):
            ab = B.anims[aa["index"]]
        if ab is None:
            res["clips"].append({"clip": aa["name"], "error": "no matching animation in OUT"})
            continue
        times = set()
        for (times_k, _v, _i) in aa["channels"].values():
            times.update(times_k)
        dur = aa["duration"]
        n = int(math.floor(dur * hz))
        times.update(k / hz for k in range(n + 1))
        times.add(dur)
        r = measure(aa, ab, sorted(times))
        r["clip"] = aa["name"]
        r["durationOrig"] = round(dur, 4)
        r["durationOut"] = round(ab["duration"], 4)
        if ab["name"] != aa["name"]:
            r["matchedBy"] = f"index -> {ab['name']}"
        res["clips"].append(r)
    extra = [a["name"] for a in B.anims if a["name"] not in {x["name"] for x in A.anims}]
    if extra and len(A.anims) != len(B.anims):
        res["extraClipsInOut"] = extra
    return res


def main(argv):
    hz = 60.0
    as_json = False
    files = []
    it = iter(argv)
    for a in it:
        if a == "--hz":
            hz = float(next(it, "60"))
        elif a == "--json":
            as_json = True
        elif a.startswith("-"):
            print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
            return 2
        else:
            files.append(a)
    if len(files) != 2:
        print("usage: " + __doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 2
    try:
        res = compare(files[0], files[1], hz)
    except Exception as e:
        print(f"skin_diff.py: error: {type(e).__name__}: {e}", file=sys.stderr)
        return 1
    if as_json:
        print(json.dumps(res))
        return 0
    us = res["units"]
    print(f"{res['orig']} -> {res['out']}: {len(us)} skinned node(s), weighted joints "
          f"{sum(u['weightedJoints'] for u in us)}, matched {sum(u['matchedJoints'] for u in us)}"
          + (f" ({sum(u['matchedByIndex'] for u in us)} by index)" if any(u["matchedByIndex"] for u in us) else "")
          + (f", MISSING {res['missingJoints']}" if res["missingJoints"] else "")
          + (", bind space re-expressed (compensated)" if any(u["bindSpaceChange"] for u in us) else ""))
    if "error" in res:
        print(f"  error: {res['error']}")
        return 0
    for c in res["clips"]:
        if "error" in c:
            print(f"  {c['clip']}: {c['error']}")
            continue
        extra = ""
        if "durationOrig" in c and abs(c["durationOrig"] - c["durationOut"]) > 1e-3:
            extra = f"  duration {c['durationOrig']} -> {c['durationOut']}"
        print(f"  {c['clip']}: max {c['maxPct']:.5f}% mean {c['meanPct']:.5f}% of diag "
              f"(worst {c['worstJoint']} @ t={c['worstTime']:.4f}, {c['samples']} times){extra}"
              + (f"  [{c['matchedBy']}]" if "matchedBy" in c else ""))
    if res.get("extraClipsInOut"):
        print(f"  clips only in OUT: {res['extraClipsInOut']}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
