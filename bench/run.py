#!/usr/bin/env python3
"""Driver of bench/run.sh: skinlod against the peers, from scratch. Standard library only
(the plots are drawn by bench/plot.py with the matplotlib venv).

    python3 bench/run.py [--quick] [--models a,b] [--ratios 0.5,0.25,0.1,0.05] [--jobs 2] [--out docs]

Steps:
  setup    cargo build --release -p skinlod-cli; the built-in models written as .glb
           (examples/builtin.rs, resolution 1.0, or 0.25 with --quick); bench/peers/setup.sh
           (gltfpack, Blender); matplotlib into bench/.peers/venv-plot. A failing step is
           recorded (the peer or the plots are then reported as not available), not fatal,
           except the skinlod build itself.
  phase 1  (sequential, nothing else running: these runs are timed)
           per model and ratio: skinlod peer-time (the engine's three methods,
           meshoptimizer and meshoptimizer-rs's character mode, simplification only, one
           process), skinlod peer-meshopt (the meshoptimizer LODs: plain, +Regularize,
           meshoptimizer-rs --character and --character --best-of), bench/peers/gltfpack.sh,
           bench/peers/blender_decimate.py.
  phase 2  (--jobs at a time, default 2; not timed)
           per model, ratio and engine method: skinlod simplify --json; then
           skinlod compare ORIG LOD --json for every LOD made (peers included).
  phase 3  (--jobs at a time; not timed) equal counts: every other method whose LOD is not
           within EQUAL_TOLERANCE of articulated's triangle count is made again at that
           count (skinlod: --triangles; the peers: their ratio scaled by how far they
           missed, a few tries) and compared, so that every ranking in the report is at
           one budget. A method that cannot be brought there (a floor) is not ranked.
  report   docs/results.json, docs/results.md, docs/img/*.png.

Ordering is deterministic (models by triangle count, built-ins first; ratios as given;
methods in METHODS order) whatever order the jobs finish in. A tool that fails on one model
is recorded with its reason and the run goes on.
"""
import argparse
import concurrent.futures
import datetime
import glob
import json
import os
import platform
import re
import shlex
import shutil
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BENCH = os.path.join(ROOT, "bench")
PEERS = os.path.join(BENCH, "peers")
# Where `cargo build` (run from ROOT) puts the binary: CARGO_TARGET_DIR when set, as cargo does.
BIN = os.path.join(ROOT, os.environ.get("CARGO_TARGET_DIR") or "target", "release", "skinlod")
ENGINE = ["articulated", "mohr", "static"]
# `skinlod peer-meshopt`'s variants, by method: the flags that select each.
MESHOPT_FLAGS = {
    "meshoptimizer": [],
    "meshoptimizer-regularize": ["--regularize"],
    "meshoptimizer-rs-character": ["--character"],
    "meshoptimizer-rs-best-of": ["--character", "--best-of"],
}
PEER_METHODS = list(MESHOPT_FLAGS) + ["gltfpack", "blender"]
METHODS = ENGINE + PEER_METHODS
PEER_TIMEOUT = 1800
FULL_RATIOS = [0.5, 0.25, 0.1, 0.05]
QUICK_RATIOS = [0.5, 0.1]
# The files bench/plot.py writes into docs/img (and the only ones a run removes there).
PLOT_GLOBS = ("error_*.png", "time.png", "headline.png")
QUICK_SHARED = ["RiggedFigure", "Fox", "CesiumMan"]


def log(msg):
    print(f"[bench {time.strftime('%H:%M:%S')}] {msg}", flush=True)


def rel(p):
    return os.path.relpath(p, ROOT) if p else p


def run(cmd, logfile, timeout=PEER_TIMEOUT, cwd=ROOT, env=None):
    """Runs cmd, stdout and stderr to logfile (stdout also returned). Never raises for
    the command's own failure: returns (rc, stdout, stderr_tail, seconds)."""
    os.makedirs(os.path.dirname(logfile), exist_ok=True)
    t0 = time.perf_counter()
    try:
        p = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout,
                           env=env, stdin=subprocess.DEVNULL)
        rc, out, err = p.returncode, p.stdout, p.stderr
    except subprocess.TimeoutExpired as e:
        rc, out = 124, (e.stdout or b"").decode() if isinstance(e.stdout, bytes) else (e.stdout or "")
        err = f"timed out after {timeout} s"
    except OSError as e:
        rc, out, err = 127, "", f"cannot run {cmd[0]}: {e}"
    secs = time.perf_counter() - t0
    with open(logfile, "w") as f:
        f.write("$ " + " ".join(shlex.quote(str(c)) for c in cmd) + "\n")
        f.write(f"# exit {rc} after {secs:.2f} s\n--- stdout\n{out}\n--- stderr\n{err}\n")
    return rc, out, err, secs


def reason_of(rc, err, logfile):
    lines = [ln.strip() for ln in (err or "").splitlines() if ln.strip()]
    pick = [ln for ln in lines if re.search(r"error|Error|FAILED|failed|timed out|cannot", ln)]
    tail = (pick or lines or ["(no message)"])[-1]
    return f"exit {rc}: {tail[:300]} (log: {rel(logfile)})"


def parse_json(out):
    """The JSON document in out (pretty-printed, may be preceded by other lines)."""
    out = out.strip()
    try:
        return json.loads(out)
    except json.JSONDecodeError:
        i = out.find("{")
        return json.loads(out[i:]) if i >= 0 else None


def keyvals(out, prefixes):
    d = {}
    for ln in out.splitlines():
        if ln.startswith(prefixes):
            for tok in ln.split():
                if "=" in tok:
                    k, v = tok.split("=", 1)
                    d[k] = v
    return d


def num(v):
    try:
        return float(v)
    except (TypeError, ValueError):
        return None


# ------------------------------------------------------------------------------ setup
def setup(args, work):
    info = {"steps": {}}
    logs = os.path.join(work, "logs")

    def step(name, cmd, **kw):
        log(f"setup: {name}")
        lf = os.path.join(logs, f"setup.{name}.log")
        rc, out, err, secs = run(cmd, lf, **kw)
        rec = {"ok": rc == 0, "seconds": round(secs, 1), "log": rel(lf)}
        if rc != 0:
            rec["reason"] = reason_of(rc, err, lf)
            log(f"setup: {name} FAILED: {rec['reason']}")
        info["steps"][name] = rec
        return rc, out, err

    global BIN
    rc, _, err = step("build", ["cargo", "build", "--release", "-p", "skinlod-cli"])
    if rc != 0:
        sys.exit(f"bench: cannot build skinlod: {info['steps']['build']['reason']}")
    # A private copy: a rebuild of target/ during the run must not change the tool mid-run.
    os.makedirs(os.path.join(work, "bin"), exist_ok=True)
    private = os.path.join(work, "bin", "skinlod")
    shutil.copy2(BIN, private)
    BIN = private
    models_dir = os.path.join(work, "models")
    shutil.rmtree(models_dir, ignore_errors=True)
    rc, out, err = step("builtin", ["cargo", "run", "--release", "-q", "-p", "skinlod-gltf",
                                    "--example", "builtin", "--", models_dir,
                                    str(args.resolution), "8"])
    info["builtin_output"] = out.strip().splitlines()
    if args.no_peer_setup:
        info["steps"]["peers"] = {"ok": True, "seconds": 0, "note": "skipped (--no-peer-setup)"}
    else:
        step("peers", [os.path.join(PEERS, "setup.sh")])
    # matplotlib venv
    venv = os.path.join(BENCH, ".peers", "venv-plot")
    req = os.path.join(BENCH, "requirements-plot.txt")
    stamp = os.path.join(venv, ".stamp")
    want = open(req).read()
    py = os.path.join(venv, "bin", "python")
    ok = os.path.isfile(stamp) and open(stamp).read() == want and subprocess.run(
        [py, "-c", "import matplotlib"], capture_output=True).returncode == 0
    if ok:
        info["steps"]["plot-venv"] = {"ok": True, "seconds": 0, "note": "up to date"}
    else:
        shutil.rmtree(venv, ignore_errors=True)
        rc, _, _ = step("plot-venv", [sys.executable, "-m", "venv", venv])
        if rc == 0:
            rc, _, _ = step("plot-venv", [py, "-m", "pip", "install", "--quiet",
                                          "--disable-pip-version-check", "-r", req])
            if rc == 0:
                with open(stamp, "w") as f:
                    f.write(want)
    info["plot_python"] = py if info["steps"]["plot-venv"]["ok"] else None
    return info, models_dir


def peer_status(setup_info):
    """Which peers can run, and why not."""
    st = {}
    cli = os.path.join(BENCH, ".peers", "node", "node_modules", "gltfpack", "cli.js")
    peers_step = setup_info["steps"].get("peers", {})
    if os.path.isfile(cli) and shutil.which("node"):
        st["gltfpack"] = None
    else:
        st["gltfpack"] = ("gltfpack is not installed: " + peers_step.get("reason", f"{rel(cli)} missing")
                          + " (bench/peers/setup.sh installs it with npm; needs node >= 18 and the npm registry)")
    rec = os.path.join(BENCH, ".peers", "blender-venv")
    bpy_py = None
    if os.path.isfile(rec):
        bpy_py = os.path.join(open(rec).read().strip(), "bin", "python")
    if bpy_py and os.path.isfile(bpy_py) and subprocess.run(
            [bpy_py, "-c", "import bpy"], capture_output=True).returncode == 0:
        st["blender"] = None
    else:
        st["blender"] = ("Blender (bpy) is not available: "
                         + peers_step.get("reason", f"no working venv recorded in {rel(rec)}")
                         + " (bench/peers/setup.sh builds it; bpy 5.0.1 needs Python 3.11 on x86_64 Linux)")
    return st, bpy_py


# ------------------------------------------------------------------------------ models
def gltf_stats(path):
    r = subprocess.run([sys.executable, os.path.join(PEERS, "gltf_stats.py"), path, "--json"],
                       capture_output=True, text=True)
    if r.returncode != 0:
        return None
    d = json.loads(r.stdout)
    return d[0] if isinstance(d, list) else d


def find_models(args, builtin_dir):
    models = []
    for name in ["column", "creature"]:
        p = os.path.join(builtin_dir, f"{name}.glb")
        models.append({"name": name, "file": p, "source": "built-in",
                       "resolution": args.resolution})
    skipped = []
    shared = args.models_dir
    found = []
    if not os.path.isdir(shared):
        skipped.append(f"no shared models: {shared} does not exist (set --models-dir or SKINLOD_MODELS)")
    else:
        for p in sorted(glob.glob(os.path.join(shared, "*.gl[bt]*"))):
            if p.lower().endswith((".glb", ".gltf")):
                found.append((os.path.splitext(os.path.basename(p))[0], p))
        for d in sorted(glob.glob(os.path.join(shared, "*", ""))):
            files = sorted(f for f in glob.glob(os.path.join(d, "*")) if f.lower().endswith((".glb", ".gltf")))
            if len(files) == 1:
                found.append((os.path.basename(os.path.dirname(d)), files[0]))
            elif files:
                for f in files:
                    found.append((os.path.splitext(os.path.basename(f))[0], f))
        if not found:
            skipped.append(f"no .glb/.gltf in {shared}")
    for name, p in found:
        models.append({"name": name, "file": p, "source": "shared"})
    for m in models:
        m["stats"] = gltf_stats(m["file"]) if os.path.isfile(m["file"]) else None
    want = None
    if args.models:
        want = [s.strip().lower() for s in args.models.split(",") if s.strip()]
    elif args.quick:
        want = ["column", "creature"] + [s.lower() for s in QUICK_SHARED]
    if want:
        names = {m["name"].lower() for m in models}
        for w in want:
            if w not in names:
                skipped.append(f"model '{w}' not found (known: {', '.join(m['name'] for m in models)})")
        models = [m for m in models if m["name"].lower() in want]
    builtin = [m for m in models if m["source"] == "built-in"]
    rest = sorted((m for m in models if m["source"] != "built-in"),
                  key=lambda m: ((m["stats"] or {}).get("triangles", 0), m["name"]))
    return builtin + rest, skipped


# ------------------------------------------------------------------------------ runs
def lod_path(work, model, ratio, method):
    return os.path.join(work, "lods", model["name"], f"r{ratio:g}", f"{method}.glb")


def log_path(work, model, ratio, method, what):
    return os.path.join(work, "logs", model["name"], f"r{ratio:g}", f"{method}.{what}.log")


def make_engine(work, model, ratio, method):
    out = lod_path(work, model, ratio, method)
    os.makedirs(os.path.dirname(out), exist_ok=True)
    lf = log_path(work, model, ratio, method, "make")
    rc, so, err, secs = run([BIN, "simplify", model["file"], "-o", out, "--ratio", str(ratio),
                             "--method", method, "-q", "--json"], lf)
    if rc != 0:
        return {"status": "failed", "reason": reason_of(rc, err, lf)}
    d = parse_json(so)
    return {"status": "ok", "lod": out, "log": rel(lf), "make": {
        "triangles_out": d["triangles_out"], "max_influences": d["max_influences"],
        "fit_poses": d["fit_poses"], "heldout_poses": d["heldout_poses"],
        "synthetic_poses": any(p.get("synthetic_poses") for p in d["parts"]),
        "own_heldout": d["heldout"], "own_fit": d["fit"],
        "wall_seconds": d["seconds"], "warnings": d["warnings"],
        "parts": [{k: p[k] for k in ("mesh", "name", "kind", "triangles_in", "triangles_out")}
                  for p in d["parts"]]}}


def make_meshopt(work, model, ratio, name="meshoptimizer"):
    """The LOD of `skinlod peer-meshopt` variant `name` (a key of MESHOPT_FLAGS)."""
    out = lod_path(work, model, ratio, name)
    os.makedirs(os.path.dirname(out), exist_ok=True)
    lf = log_path(work, model, ratio, name, "make")
    rc, so, err, secs = run([BIN, "peer-meshopt", model["file"], "-o", out, "--ratio", str(ratio),
                             "-q", "--json"] + MESHOPT_FLAGS[name], lf)
    if rc != 0:
        return {"status": "failed", "reason": reason_of(rc, err, lf)}
    d = parse_json(so)
    return {"status": "ok", "lod": out, "log": rel(lf), "make": {
        "triangles_out": d["triangles_out"], "max_influences": d["max_influences"],
        "seconds": d["seconds"], "warnings": d["warnings"],
        "parts": [{**{k: p[k] for k in ("mesh", "name", "kind", "triangles_in", "target",
                                        "triangles_out")},
                   **({"best_of": p["best_of"]} if p.get("best_of") else {})}
                  for p in d["parts"]]}}


def make_gltfpack(work, model, ratio, unavailable):
    if unavailable:
        return {"status": "unavailable", "reason": unavailable}
    out = lod_path(work, model, ratio, "gltfpack")
    os.makedirs(os.path.dirname(out), exist_ok=True)
    lf = log_path(work, model, ratio, "gltfpack", "make")
    rc, so, err, secs = run([os.path.join(PEERS, "gltfpack.sh"), model["file"], out, str(ratio)], lf)
    if rc != 0 or not os.path.isfile(out):
        return {"status": "failed", "reason": reason_of(rc, err, lf)}
    kv = keyvals(so, ("chosen_se=", "triangles_in=", "search_seconds=", "seconds="))
    ver = next((ln for ln in so.splitlines() if ln.startswith("gltfpack ")), "")
    cmd = next((ln[len("command: "):] for ln in so.splitlines() if ln.startswith("command: ")), "")
    ladder = [keyvals(ln, ("se=",)) for ln in so.splitlines() if ln.startswith("se=")]
    return {"status": "ok", "lod": out, "log": rel(lf), "make": {
        "seconds": num(kv.get("seconds")), "search_seconds": num(kv.get("search_seconds")),
        "chosen_se": kv.get("chosen_se"), "reached": kv.get("reached"),
        "target": int(kv["target"]) if "target" in kv else None,
        "triangles_out": int(kv["triangles_out"]) if "triangles_out" in kv else None,
        "version": ver, "command": cmd, "ladder": ladder}}


def make_blender(work, model, ratio, unavailable, bpy_py):
    if unavailable:
        return {"status": "unavailable", "reason": unavailable}
    out = lod_path(work, model, ratio, "blender")
    os.makedirs(os.path.dirname(out), exist_ok=True)
    lf = log_path(work, model, ratio, "blender", "make")
    rc, so, err, secs = run([bpy_py, os.path.join(PEERS, "blender_decimate.py"), model["file"], out,
                             str(ratio), "--json"], lf)
    if rc != 0 or not os.path.isfile(out):
        return {"status": "failed", "reason": reason_of(rc, err, lf)}
    d = next((json.loads(ln) for ln in so.splitlines() if ln.startswith("{")), {})
    return {"status": "ok", "lod": out, "log": rel(lf), "make": {
        "seconds": d.get("seconds"), "decimate_seconds": d.get("decimate_seconds"),
        "export_seconds": d.get("export_seconds"), "import_seconds": d.get("import_seconds"),
        "triangles_out_blender": d.get("triangles_out"), "version": d.get("blender"),
        "skipped_shape_key_meshes": d.get("skippedShapeKeyMeshes", [])}}


def time_engine(work, model, ratio, repeat):
    lf = log_path(work, model, ratio, "all", "time")
    rc, so, err, secs = run([BIN, "peer-time", model["file"], "--ratio", str(ratio), "--repeat",
                             str(repeat), "--json"], lf)
    if rc != 0:
        return {"status": "failed", "reason": reason_of(rc, err, lf)}
    d = parse_json(so)
    return {"status": "ok", "threads": d["threads"], "pose_seconds": d["pose_seconds"],
            "rows": {r["method"]: r for r in d["rows"]}, "log": rel(lf)}


def compare(work, model, ratio, method, lod):
    lf = log_path(work, model, ratio, method, "compare")
    rc, so, err, secs = run([BIN, "compare", model["file"], lod, "--json", "-q"], lf)
    if rc != 0:
        return {"status": "failed", "reason": reason_of(rc, err, lf)}
    d = parse_json(so)
    rest = next((f for f in d["per_frame"] if f["set"] == "rest"), None)
    return {"status": "ok", "log": rel(lf),
            "triangles": d["triangles"], "max_influences": d["max_influences"],
            "frame_selection": d["frame_selection"], "frames": d["frames"],
            "fit": d["fit"], "heldout": d["heldout"],
            "all": {"mean_rms": d["mean_rms"], "worst_rms": d["worst_rms"], "worst_max": d["worst_max"]},
            "rest": {"rms": rest["rms"], "max": rest["max"]} if rest else None,
            "clips": [c["original"] for c in d["clips"]], "notes": d["notes"],
            "seconds": d["seconds"], "texture": d.get("texture"), "regions": d.get("regions"),
            "heldout_frames": [{"label": f["label"], "rms": f["rms"], "max": f["max"]}
                               for f in d["per_frame"] if f["set"] == "heldout"]}


# ------------------------------------------------------------------------------ equal counts
from report import equal_count  # noqa: E402  (one rule for all the bench scripts)


def make_at(work, model, ratio, method, knob, unavailable, bpy_py):
    """A LOD of `method` asked for `knob`: a triangle count for the engine, a ratio for the
    peers. Returns (record, triangles reached) with the LOD in an `equal` sub-folder."""
    tag = f"{method}.equal"
    if method in ENGINE:
        out = lod_path(work, model, ratio, tag)
        os.makedirs(os.path.dirname(out), exist_ok=True)
        lf = log_path(work, model, ratio, tag, "make")
        rc, so, err, _ = run([BIN, "simplify", model["file"], "-o", out, "--triangles",
                              str(int(knob)), "--method", method, "-q", "--json"], lf)
        if rc != 0:
            return {"status": "failed", "reason": reason_of(rc, err, lf)}, None
        d = parse_json(so)
        return {"status": "ok", "lod": out, "asked": int(knob),
                "make": {"triangles_out": d["triangles_out"]}}, d["triangles_out"]
    work_tag = os.path.join(work, "equal")
    if method in MESHOPT_FLAGS:
        rec = make_meshopt(work_tag, model, knob, method)
    elif method == "gltfpack":
        rec = make_gltfpack(work_tag, model, knob, unavailable.get("gltfpack"))
    else:
        rec = make_blender(work_tag, model, knob, unavailable.get("blender"), bpy_py)
    if rec.get("status") != "ok":
        return rec, None
    rec["asked"] = knob
    t = rec["make"].get("triangles_out") or rec["make"].get("triangles_out_blender")
    return rec, t


def make_equal(work, model, row, method, count, unavailable, bpy_py, tries=3):
    """`method` re-made at articulated's `count`: up to `tries` runs, each knob corrected by
    how far the last one missed; the closest is measured with compare."""
    rec0 = row["methods"][method]
    have = triangles_of_rec(rec0)
    knob = count if method in ENGINE else row["ratio"] * count / max(have, 1)
    best = None
    for _ in range(tries):
        if method not in ENGINE:
            knob = min(1.0, max(1e-4, knob))
        rec, t = make_at(work, model, row["ratio"], method, knob, unavailable, bpy_py)
        if rec.get("status") != "ok" or not t:
            best = best or rec
            break
        if best is None or best.get("status") != "ok" or abs(t - count) < abs(best["_t"] - count):
            rec["_t"] = t
            best = rec
        if equal_count(t, count):
            break
        knob = knob + (count - t) if method in ENGINE else knob * count / t
        if method in ENGINE:
            knob = max(1, knob)
    if best.get("status") == "ok":
        best.pop("_t", None)
        best["compare"] = compare(work, model, row["ratio"], method + ".equal", best["lod"])
        best["lod"] = rel(best["lod"])
    return best


def triangles_of_rec(rec):
    c = (rec or {}).get("compare")
    if c and c.get("status") == "ok":
        return c["triangles"][1]
    return ((rec or {}).get("make") or {}).get("triangles_out")


# ------------------------------------------------------------------------------ versions
def versions(results):
    v = {}

    def out(cmd):
        try:
            return subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT).stdout.strip()
        except OSError:
            return None
    v["skinlod"] = out([BIN, "--version"])
    head = out(["git", "rev-parse", "--short", "HEAD"])
    dirty = out(["git", "status", "--porcelain", "--untracked-files=no"])
    v["git"] = f"{head}{' + uncommitted changes' if dirty else ''}" if head else None
    v["rustc"] = out(["rustc", "-V"])
    lock = open(os.path.join(ROOT, "Cargo.lock")).read()
    m = re.search(r'name = "meshopt"\nversion = "([^"]+)"', lock)
    v["meshopt_crate"] = m.group(1) if m else None
    m_rs = re.search(r'name = "meshoptimizer-rs"\nversion = "([^"]+)"', lock)
    v["meshoptimizer_rs_crate"] = m_rs.group(1) if m_rs else None
    v["meshoptimizer"] = None
    if m:
        home = os.environ.get("CARGO_HOME", os.path.expanduser("~/.cargo"))
        for h in glob.glob(os.path.join(home, "registry", "src", "*", f"meshopt-{m.group(1)}",
                                        "vendor", "src", "meshoptimizer.h")):
            mm = re.search(r"#define MESHOPTIMIZER_VERSION (\d+)", open(h).read())
            if mm:
                n = int(mm.group(1))
                v["meshoptimizer"] = f"{n // 1000}.{n % 1000 // 10}" if n >= 1000 else f"0.{n // 10}"
    cli = os.path.join(BENCH, ".peers", "node", "node_modules", "gltfpack")
    if os.path.isfile(os.path.join(cli, "package.json")):
        v["gltfpack"] = (out(["node", os.path.join(cli, "cli.js"), "-v"]).splitlines() or [""])[0] + \
            f" (npm package {json.load(open(os.path.join(cli, 'package.json')))['version']})"
    v["node"] = out(["node", "--version"])
    blender = [r["make"]["version"] for m in results for row in m["rows"] for k, r in row["methods"].items()
               if k == "blender" and r.get("status") == "ok" and r["make"].get("version")]
    v["blender"] = f"{blender[0]} (bpy module)" if blender else None
    v["python"] = platform.python_version()
    return v


def machine():
    cpu = None
    try:
        for ln in open("/proc/cpuinfo"):
            if ln.startswith("model name"):
                cpu = ln.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    mem = None
    try:
        for ln in open("/proc/meminfo"):
            if ln.startswith("MemTotal"):
                mem = f"{int(ln.split()[1]) / 1024 / 1024:.0f} GiB"
    except OSError:
        pass
    nproc = subprocess.run(["nproc"], capture_output=True, text=True).stdout.strip()
    return {"nproc": int(nproc) if nproc.isdigit() else os.cpu_count(), "cpu": cpu, "memory": mem,
            "os": platform.platform()}


# ------------------------------------------------------------------------------ main
def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true",
                    help="small subset: built-ins at resolution 0.25, "
                         f"{', '.join(QUICK_SHARED)}, ratios {','.join(map(str, QUICK_RATIOS))}; "
                         "output to bench/.peers/quick/ unless --out is given")
    ap.add_argument("--models", help="comma-separated model names (column, creature, and the shared "
                                     "models by file or folder name, e.g. Fox,KayKitMannequin)")
    ap.add_argument("--ratios", help="comma-separated ratios (default 0.5,0.25,0.1,0.05)")
    ap.add_argument("--resolution", type=float, help="tessellation of the built-in models "
                                                     "(default 1.0, --quick 0.25)")
    ap.add_argument("--models-dir", default=os.environ.get("SKINLOD_MODELS",
                                                           os.path.join(ROOT, "..", "shared", "models")))
    ap.add_argument("--jobs", type=int, default=2, help="parallel jobs in the untimed phase (default 2)")
    ap.add_argument("--repeat", type=int, default=1,
                    help="timed runs per engine method, fastest kept (default 1; meshoptimizer: 5)")
    ap.add_argument("--out", help="folder for results.md, results.json, img/ (default docs)")
    ap.add_argument("--work", help="folder for LODs and logs (default bench/.peers/run or quick)")
    ap.add_argument("--no-peer-setup", action="store_true", help="do not run bench/peers/setup.sh")
    args = ap.parse_args()
    t_start = time.perf_counter()
    started = datetime.datetime.now().astimezone()
    if args.resolution is None:
        args.resolution = 0.25 if args.quick else 1.0
    ratios = [float(r) for r in args.ratios.split(",")] if args.ratios else (
        QUICK_RATIOS if args.quick else FULL_RATIOS)
    for r in ratios:
        if not 0.0 < r <= 1.0:
            sys.exit(f"bench: ratio {r} is not in (0, 1]")
    out_dir = os.path.abspath(args.out or (os.path.join(BENCH, ".peers", "quick") if args.quick
                                           else os.path.join(ROOT, "docs")))
    work = os.path.abspath(args.work or os.path.join(BENCH, ".peers", "quick-run" if args.quick else "run"))
    for sub in ("lods", "logs"):
        shutil.rmtree(os.path.join(work, sub), ignore_errors=True)
    os.makedirs(work, exist_ok=True)
    log(f"work files in {rel(work)}, results to {rel(out_dir)}")

    setup_info, builtin_dir = setup(args, work)
    unavailable, bpy_py = peer_status(setup_info)
    for p, why in unavailable.items():
        if why:
            log(f"peer {p} not available: {why}")
    models, skipped = find_models(args, builtin_dir)
    for s in skipped:
        log(f"note: {s}")
    t_setup = time.perf_counter() - t_start

    results = []
    for m in models:
        rows = [{"ratio": r, "methods": {k: {"status": "pending"} for k in METHODS}} for r in ratios]
        results.append({"name": m["name"], "source": m["source"], "file": rel(m["file"]),
                        "stats": m["stats"], "rows": rows,
                        **({"resolution": m["resolution"]} if "resolution" in m else {})})

    # phase 1: timed, sequential
    t1 = time.perf_counter()
    for m, res in zip(models, results):
        if not os.path.isfile(m["file"]):
            for row in res["rows"]:
                for k in METHODS:
                    row["methods"][k] = {"status": "failed", "reason": f"{m['file']} missing"}
            continue
        for row in res["rows"]:
            r = row["ratio"]
            log(f"phase 1 (timed): {m['name']} ratio {r}")
            row["timing"] = time_engine(work, m, r, args.repeat)
            for k in MESHOPT_FLAGS:
                row["methods"][k] = make_meshopt(work, m, r, k)
            row["methods"]["gltfpack"] = make_gltfpack(work, m, r, unavailable["gltfpack"])
            row["methods"]["blender"] = make_blender(work, m, r, unavailable["blender"], bpy_py)
            for k in PEER_METHODS:
                st = row["methods"][k]
                if st["status"] == "failed":
                    log(f"  {k} failed: {st['reason']}")
    t_phase1 = time.perf_counter() - t1

    # phase 2: LODs by the engine, then every compare; --jobs at a time
    t2 = time.perf_counter()
    tasks = []
    for m, res in zip(models, results):
        if not os.path.isfile(m["file"]):
            continue
        for row in res["rows"]:
            for k in METHODS:
                tasks.append((m, row, k))

    def job(task):
        m, row, k = task
        r = row["ratio"]
        rec = row["methods"][k]
        if k in ENGINE:
            rec = make_engine(work, m, r, k)
        if rec.get("status") == "ok":
            rec["compare"] = compare(work, m, r, k, rec["lod"])
            rec["lod"] = rel(rec["lod"])
        return task, rec

    done = 0
    with concurrent.futures.ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        for (m, row, k), rec in pool.map(job, tasks):
            row["methods"][k] = rec
            done += 1
            st = rec["status"] if rec.get("compare", {}).get("status", "ok") == "ok" else "compare failed"
            log(f"phase 2 [{done}/{len(tasks)}] {m['name']} ratio {row['ratio']} {k}: {st}")
    t_phase2 = time.perf_counter() - t2

    # phase 3: every other method again at articulated's triangle count, where it missed it
    t3 = time.perf_counter()
    tasks = []
    for m, res in zip(models, results):
        for row in res["rows"]:
            ta = triangles_of_rec(row["methods"].get("articulated"))
            if not ta:
                continue
            for k in METHODS[1:]:
                rec = row["methods"].get(k) or {}
                t = triangles_of_rec(rec)
                if rec.get("status") == "ok" and t and not equal_count(t, ta):
                    tasks.append((m, row, k, ta))

    def equal_job(task):
        m, row, k, ta = task
        return task, make_equal(work, m, row, k, ta, unavailable, bpy_py)

    done = 0
    with concurrent.futures.ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        for (m, row, k, ta), rec in pool.map(equal_job, tasks):
            row["methods"][k]["equal"] = rec
            done += 1
            t = triangles_of_rec(rec) if rec.get("status") == "ok" else None
            log(f"phase 3 [{done}/{len(tasks)}] {m['name']} ratio {row['ratio']} {k} at {ta}: "
                f"{rec.get('status')}, {t} triangles")
    t_phase3 = time.perf_counter() - t3

    record = {
        "generated": started.isoformat(timespec="seconds"),
        "command": "bench/run.sh " + " ".join(shlex.quote(a) for a in sys.argv[1:]),
        "machine": machine(),
        "versions": versions(results),
        "options": {"ratios": ratios, "resolution": args.resolution, "jobs": args.jobs,
                    "repeat": args.repeat, "quick": args.quick,
                    "models_dir": os.path.relpath(os.path.abspath(args.models_dir), ROOT)},
        "setup": setup_info, "peers_unavailable": {k: v for k, v in unavailable.items() if v},
        "skipped": skipped, "methods": METHODS,
        "seconds": {"setup": round(t_setup, 1), "timed_phase": round(t_phase1, 1),
                    "lods_and_compare": round(t_phase2, 1),
                    "equal_counts": round(t_phase3, 1)},
        "models": results,
    }
    os.makedirs(out_dir, exist_ok=True)
    img = os.path.join(out_dir, "img")
    os.makedirs(img, exist_ok=True)
    # Only the plots bench/plot.py writes: docs/img also holds pictures made otherwise
    # (viewer.png, by the viewer).
    def plot_files():
        return sorted(p for pattern in PLOT_GLOBS for p in glob.glob(os.path.join(img, pattern)))
    for old in plot_files():
        os.remove(old)
    res_json = os.path.join(out_dir, "results.json")
    record["seconds"]["total_before_report"] = round(time.perf_counter() - t_start, 1)
    with open(res_json, "w") as f:
        json.dump(record, f, indent=1)
    plots = {"ok": False, "reason": "matplotlib venv not available: "
             + setup_info["steps"].get("plot-venv", {}).get("reason", "?")}
    if setup_info.get("plot_python"):
        lf = os.path.join(work, "logs", "plot.log")
        rc, so, err, _ = run([setup_info["plot_python"], os.path.join(BENCH, "plot.py"), res_json, img], lf)
        plots = {"ok": rc == 0, "files": [rel(p) for p in plot_files()],
                 "matplotlib": so.strip().splitlines()[-1] if rc == 0 and so.strip() else None}
        if rc != 0:
            plots["reason"] = reason_of(rc, err, lf)
    record["plots"] = plots
    record["seconds"]["total"] = round(time.perf_counter() - t_start, 1)
    with open(res_json, "w") as f:
        json.dump(record, f, indent=1)
    sys.path.insert(0, BENCH)
    import report
    md = report.render(record, out_dir)
    with open(os.path.join(out_dir, "results.md"), "w") as f:
        f.write(md)
    if out_dir == os.path.join(ROOT, "docs") and report.update_readme(record, os.path.join(ROOT, "README.md")):
        log("README.md: results table rewritten")
    log(f"done in {record['seconds']['total']:.0f} s: {rel(os.path.join(out_dir, 'results.md'))}, "
        f"{rel(res_json)}, {len(plots.get('files', []))} plots")


if __name__ == "__main__":
    main()
