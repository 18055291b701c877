#!/usr/bin/env python3
"""End-to-end speed of skinlod against gltfpack on the shared models, the way a new user runs them.

What it measures: the wall time of the whole process, from start to exit, for one LOD of
each model at each ratio. That includes start-up (node's for gltfpack), reading the file,
simplifying and writing the .glb. For skinlod it also includes the error report (held-out poses),
which is part of `skinlod simplify`. The exact commands are:

    target/release/skinlod simplify FILE -o TMP/skinlod.glb --ratio R --json -q
    bench/.peers/node/node_modules/.bin/gltfpack -i FILE -o TMP/gltfpack.glb -si R

gltfpack is run with its defaults (error limit -se 0.01, quantization on). It is not
bench/peers/gltfpack.sh, which searches -se and turns quantization off. So gltfpack may stop
well above the ratio. Compare the two "triangles out" columns before comparing the times.

The runs alternate (skinlod, gltfpack, skinlod, gltfpack, ... `--repeat` times each) and never
run in parallel, so both tools see the same machine load. The best wall time of each tool is
kept. For skinlod, the stage timings (`timings` in its --json: load/poses/simplify/report/write)
come from that best run. gltfpack's output triangles are counted from its .glb (sum over the
meshes' triangle primitives, each mesh counted once, like skinlod's `triangles_out`).

This is a benchmark, never a test. The times depend on the machine and its load, and nothing
here is asserted. A tool that fails on a file gets "failed: <stderr tail>" in its cell, and the
run goes on. The exit code is 1 if any run failed, and 2 for a setup problem (a missing binary,
models or a model name).

    python3 bench/e2e.py [--repeat 3] [--ratios 0.1] [--models Fox,KayKitMannequin]
                         [--models-dir DIR] [--skinlod PATH] [--gltfpack PATH] [--json PATH]

Needs target/release/skinlod (`cargo build --release`; or --skinlod / env SKINLOD_BIN) and
gltfpack (`bench/peers/setup.sh`). The models come from ../shared/models next to the repo: every
.glb/.gltf in it or one folder down. A model in its own folder is named after the folder
(KayKitMannequin/manny_med_mod.gltf is "KayKitMannequin"). --models also accepts the file stem.
"""
import argparse
import glob
import json
import math
import os
import struct
import subprocess
import sys
import tempfile
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEFAULT_MODELS = os.path.normpath(os.path.join(REPO, "..", "shared", "models"))
DEFAULT_SKINLOD = os.path.join(REPO, "target", "release", "skinlod")
DEFAULT_GLTFPACK = os.path.join(REPO, "bench", ".peers", "node", "node_modules", ".bin", "gltfpack")
STAGES = ["load", "poses", "simplify", "report", "write"]
WITHIN = 3.0


def model_files(models_dir):
    """(name, path) for every .glb/.gltf in models_dir or one folder below it, sorted by name.
    A model in its own folder is named after the folder, else after the file stem."""
    found = glob.glob(os.path.join(models_dir, "*")) + glob.glob(os.path.join(models_dir, "*", "*"))
    out = []
    for p in sorted(found):
        if not os.path.isfile(p) or not p.lower().endswith((".glb", ".gltf")):
            continue
        rel = os.path.relpath(p, models_dir)
        stem = os.path.splitext(os.path.basename(p))[0]
        name = rel.split(os.sep)[0] if os.sep in rel else stem
        out.append((name, stem, p))
    out.sort(key=lambda t: t[0].lower())
    return out


def gltf_json(path):
    """The JSON of a .gltf, or of a .glb's first chunk."""
    with open(path, "rb") as f:
        data = f.read()
    if data[:4] == b"glTF":
        clen, ctype = struct.unpack_from("<II", data, 12)
        if ctype != 0x4E4F534A:  # "JSON"
            raise ValueError("first GLB chunk is not JSON")
        return json.loads(data[20:20 + clen].decode("utf-8"))
    return json.loads(data.decode("utf-8"))


def count_triangles(path):
    """Triangles of every mesh's triangle primitives (each mesh once, however many nodes draw it):
    the `indices` accessor count / 3, or POSITION's count / 3 without indices; STRIP/FAN n-2."""
    g = gltf_json(path)
    acc = g.get("accessors", [])
    total = 0
    for mesh in g.get("meshes", []):
        for p in mesh.get("primitives", []):
            mode = p.get("mode", 4)
            n = acc[p["indices"]]["count"] if "indices" in p else acc[p["attributes"]["POSITION"]]["count"]
            if mode == 4:
                total += n // 3
            elif mode in (5, 6):
                total += max(0, n - 2)
    return total


def tail(text, n=160):
    """The last lines of a tool's stderr, on one line, cut to n characters, safe in a table cell."""
    lines = [ln.strip() for ln in (text or "").strip().splitlines() if ln.strip()]
    s = " / ".join(lines[-2:]) or "no stderr"
    if len(s) > n:
        s = "..." + s[-n:]
    return s.replace("|", "\\|")


def timed(cmd, timeout):
    """(returncode, stdout, stderr, wall seconds) of one process, start to exit."""
    t0 = time.perf_counter()
    try:
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
        rc, so, se = r.returncode, r.stdout, r.stderr
    except subprocess.TimeoutExpired as e:
        so = e.stdout.decode(errors="replace") if isinstance(e.stdout, bytes) else (e.stdout or "")
        se = e.stderr.decode(errors="replace") if isinstance(e.stderr, bytes) else (e.stderr or "")
        rc, se = -1, se + f"\ntimed out after {timeout} s"
    except OSError as e:
        rc, so, se = -1, "", str(e)
    return rc, so, se, time.perf_counter() - t0


def run_skinlod(binary, path, out, ratio, timeout):
    cmd = [binary, "simplify", path, "-o", out, "--ratio", str(ratio), "--json", "-q"]
    rc, so, se, secs = timed(cmd, timeout)
    if rc != 0:
        return {"error": f"exit {rc}: {tail(se)}", "stderr": se, "seconds": secs}
    try:
        j = json.loads(so)
    except ValueError as e:
        return {"error": f"unreadable --json ({e}): {tail(se)}", "stderr": se, "seconds": secs}
    return {
        "seconds": secs,
        "triangles_in": j.get("triangles_in"),
        "triangles_out": j.get("triangles_out"),
        "heldout": j.get("heldout"),
        "timings": j.get("timings"),
        "internal_seconds": j.get("seconds"),
        "warnings": j.get("warnings", []),
    }


def run_gltfpack(binary, path, out, ratio, timeout):
    cmd = [binary, "-i", path, "-o", out, "-si", str(ratio)]
    rc, so, se, secs = timed(cmd, timeout)
    if rc != 0 or not os.path.isfile(out):
        msg = se if se.strip() else so
        return {"error": f"exit {rc}: {tail(msg)}", "stderr": se, "seconds": secs}
    rec = {"seconds": secs}
    try:
        rec["triangles_out"] = count_triangles(out)
    except Exception as e:  # a reader problem is not a gltfpack failure: "-" in the table
        rec["triangles_out"] = None
        rec["count_error"] = f"{type(e).__name__}: {e}"
    return rec


def bench_one(args, name, path, ratio, tmp):
    """Alternate the two tools args.repeat times on one file; the best run of each."""
    outs = {"skinlod": os.path.join(tmp, "skinlod.glb"), "gltfpack": os.path.join(tmp, "gltfpack.glb")}
    runners = {
        "skinlod": lambda: run_skinlod(args.skinlod, path, outs["skinlod"], ratio, args.timeout),
        "gltfpack": lambda: run_gltfpack(args.gltfpack, path, outs["gltfpack"], ratio, args.timeout),
    }
    best = {"skinlod": None, "gltfpack": None}
    walls = {"skinlod": [], "gltfpack": []}
    for _ in range(args.repeat):
        for tool in ("skinlod", "gltfpack"):
            if best[tool] is not None and "error" in best[tool]:
                continue  # failed once on this file: its failures are deterministic, don't repeat
            if os.path.exists(outs[tool]):
                os.remove(outs[tool])  # a failed run must not leave the last run's output to count
            r = runners[tool]()
            walls[tool].append(r["seconds"])
            if "error" in r:
                best[tool] = r
            elif best[tool] is None or r["seconds"] < best[tool]["seconds"]:
                best[tool] = r
    for tool in best:
        best[tool]["runs"] = walls[tool]
    s, g = best["skinlod"], best["gltfpack"]
    tris_in = s.get("triangles_in")
    if tris_in is None:
        try:
            tris_in = count_triangles(path)
        except Exception:
            tris_in = None
    ratio_sg = s["seconds"] / g["seconds"] if "error" not in s and "error" not in g and g["seconds"] > 0 else None
    return {"model": name, "file": path, "ratio": ratio, "triangles_in": tris_in,
            "skinlod": s, "gltfpack": g, "skinlod_over_gltfpack": ratio_sg}


def fmt_row(rec):
    s, g = rec["skinlod"], rec["gltfpack"]
    dash = "-"
    s_secs = f"failed: {s['error']}" if "error" in s else f"{s['seconds']:.3f}"
    g_secs = f"failed: {g['error']}" if "error" in g else f"{g['seconds']:.3f}"
    ratio = f"{rec['skinlod_over_gltfpack']:.1f}x" if rec["skinlod_over_gltfpack"] is not None else dash
    s_tris = str(s.get("triangles_out")) if s.get("triangles_out") is not None else dash
    g_tris = str(g.get("triangles_out")) if g.get("triangles_out") is not None else dash
    h = s.get("heldout")
    rms = f"{100 * h['rms']:.3f}" if isinstance(h, dict) and h.get("rms") is not None else dash
    t = s.get("timings")
    if isinstance(t, dict):
        stages = "/".join(f"{t[k]:.2f}" if isinstance(t.get(k), (int, float)) else dash for k in STAGES)
    else:
        stages = dash
    tris_in = str(rec["triangles_in"]) if rec["triangles_in"] is not None else dash
    return (f"| {rec['model']} | {tris_in} | {rec['ratio']:g} | {s_secs} | {g_secs} | {ratio} | "
            f"{s_tris} | {g_tris} | {rms} | {stages} |")


def summary(records):
    ok = [r for r in records if r["skinlod_over_gltfpack"] is not None]
    lines = []
    if ok:
        gm = math.exp(sum(math.log(r["skinlod_over_gltfpack"]) for r in ok) / len(ok))
        worst = max(ok, key=lambda r: r["skinlod_over_gltfpack"])
        lines.append(f"Geometric mean of skinlod/gltfpack: {gm:.2f}x over {len(ok)} run(s); worst: "
                     f"{worst['model']} at ratio {worst['ratio']:g} ({worst['skinlod_over_gltfpack']:.1f}x).")
    else:
        lines.append("Geometric mean of skinlod/gltfpack: - (no file where both tools ran).")
    # A file is within 3x when every ratio of it is (a failed run counts as not within).
    files = {}
    for r in records:
        v = r["skinlod_over_gltfpack"]
        files[r["model"]] = files.get(r["model"], True) and v is not None and v <= WITHIN
    n_in = sum(1 for v in files.values() if v)
    n_failed = len({r["model"] for r in records if r["skinlod_over_gltfpack"] is None})
    notes = (["at every ratio"] if len({r["ratio"] for r in records}) > 1 else []) + \
            ([f"{n_failed} with a failed run, counted as not within"] if n_failed else [])
    lines.append(f"Within {WITHIN:g}x of gltfpack: {n_in} of {len(files)} files"
                 + (f" ({'; '.join(notes)})." if notes else "."))
    return lines


def main():
    ap = argparse.ArgumentParser(description="End-to-end wall time of skinlod vs gltfpack per shared model (a benchmark, not a test).")
    ap.add_argument("--models-dir", default=DEFAULT_MODELS, help="folder of .glb/.gltf (default ../shared/models)")
    ap.add_argument("--models", default="", help="comma-separated model names (folder name or file stem), e.g. Fox,KayKitMannequin")
    ap.add_argument("--ratios", default="0.1", help="comma-separated ratios (default 0.1)")
    ap.add_argument("--repeat", type=int, default=3, help="runs of each tool per file and ratio, alternating (default 3)")
    ap.add_argument("--skinlod", default=os.environ.get("SKINLOD_BIN", DEFAULT_SKINLOD), help="skinlod binary (default env SKINLOD_BIN or target/release/skinlod)")
    ap.add_argument("--gltfpack", default=DEFAULT_GLTFPACK, help="gltfpack executable (default bench/.peers/node/node_modules/.bin/gltfpack)")
    ap.add_argument("--json", metavar="PATH", help="write the raw records here")
    ap.add_argument("--timeout", type=float, default=900, help="seconds before one run counts as failed (default 900)")
    args = ap.parse_args()

    if args.repeat < 1:
        ap.error("--repeat must be at least 1")
    try:
        ratios = [float(x) for x in args.ratios.split(",") if x.strip()]
    except ValueError:
        ap.error(f"--ratios: not a list of numbers: {args.ratios}")
    if not ratios or any(not 0 < r <= 1 for r in ratios):
        ap.error("--ratios: each ratio must be in (0, 1]")
    if not (os.path.isfile(args.skinlod) and os.access(args.skinlod, os.X_OK)):
        print(f"e2e: skinlod binary not found at {args.skinlod}: run `cargo build --release`, or pass "
              "--skinlod PATH / set SKINLOD_BIN.", file=sys.stderr)
        return 2
    if not (os.path.isfile(args.gltfpack) and os.access(args.gltfpack, os.X_OK)):
        print(f"e2e: gltfpack not found at {args.gltfpack}: run `bench/peers/setup.sh` to install it "
              "(or pass --gltfpack PATH).", file=sys.stderr)
        return 2
    if not os.path.isdir(args.models_dir):
        print(f"e2e: no models folder at {args.models_dir} (pass --models-dir DIR).", file=sys.stderr)
        return 2
    models = model_files(args.models_dir)
    if args.models:
        want = [w.strip() for w in args.models.split(",") if w.strip()]
        picked, missing = [], []
        for w in want:
            hits = [m for m in models if w.lower() in (m[0].lower(), m[1].lower())]
            if not hits:
                missing.append(w)
            picked.extend(h for h in hits if h not in picked)
        if missing:
            print(f"e2e: no model named {', '.join(missing)} in {args.models_dir}; there are: "
                  + ", ".join(m[0] for m in models), file=sys.stderr)
            return 2
        models = picked
    if not models:
        print(f"e2e: no .glb/.gltf in {args.models_dir}.", file=sys.stderr)
        return 2

    print(f"skinlod: {args.skinlod}  gltfpack: {args.gltfpack}  repeat: {args.repeat} "
          f"(best wall time, tools alternating)  models: {args.models_dir}", file=sys.stderr)
    print("| model | triangles in | ratio | skinlod s | gltfpack s | skinlod/gltfpack | skinlod tris out "
          "| gltfpack tris out | skinlod held-out RMS % diag | skinlod load/poses/simplify/report/write s |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---|")
    sys.stdout.flush()
    records = []
    with tempfile.TemporaryDirectory(prefix="skinlod-e2e-") as tmp:
        for name, _stem, path in models:
            for ratio in ratios:
                rec = bench_one(args, name, path, ratio, tmp)
                records.append(rec)
                print(fmt_row(rec))
                sys.stdout.flush()
    print()
    for ln in summary(records):
        print(ln)
    failed = [(r["model"], r["ratio"], t) for r in records for t in ("skinlod", "gltfpack") if "error" in r[t]]
    if args.json:
        for r in records:  # the full stderr of a failure is in the record; keep the file readable
            for t in ("skinlod", "gltfpack"):
                if "stderr" in r[t]:
                    r[t]["stderr"] = r[t]["stderr"][-4000:]
        meta = {"skinlod": args.skinlod, "gltfpack": args.gltfpack, "repeat": args.repeat, "ratios": ratios,
                "models_dir": args.models_dir, "cpu_count": os.cpu_count()}
        with open(args.json, "w") as f:
            json.dump({"meta": meta, "records": records}, f, indent=1)
            f.write("\n")
    if failed:
        print(f"e2e: {len(failed)} run(s) failed: " + ", ".join(f"{t} on {m} at {r:g}" for m, r, t in failed),
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
