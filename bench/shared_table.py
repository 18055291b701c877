#!/usr/bin/env python3
"""Runs `skinlod simplify --json` on every shared model with each method at the given ratios and
prints a Markdown table of held-out error (skinlod's own metric), every method at the triangle
count articulated reaches at the ratio (the baselines re-run with `--triangles` where their run
at the ratio missed it), so that the table ranks at equal budgets. Used for the README's
shared-model table:  python3 bench/shared_table.py [RATIO ...]"""
import glob, json, os, subprocess, sys, tempfile

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MODELS = os.environ.get("SKINLOD_MODELS", os.path.join(REPO, "..", "shared", "models"))
BIN = os.environ.get("SKINLOD_BIN", os.path.join(REPO, "target", "release", "skinlod"))


def model_files(models):
    """Every .glb/.gltf in the folder or one level below it (a model with its own folder),
    so a model added to ../shared/models is in the table without editing this script."""
    found = glob.glob(os.path.join(models, "*")) + glob.glob(os.path.join(models, "*", "*"))
    return sorted(os.path.relpath(p, models) for p in found if p.lower().endswith((".glb", ".gltf")))

METHODS = ["static", "mohr", "articulated"]

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from report import equal_count  # noqa: E402  (one budget: the rule of every bench script)

def run(path, target, method, out):
    r = subprocess.run([BIN, "simplify", path, "-o", out, *target, "--method", method,
                        "--json", "-q"], capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"skinlod failed on {path}: {r.stderr.strip()}")
    return json.loads(r.stdout)

def at_count(path, ratio, method, count, out):
    """`method` at `count` triangles: its run at the ratio if it lands there, else up to three
    `--triangles` runs, each corrected by how far the last one missed; the closest."""
    best = run(path, ["--ratio", str(ratio)], method, out)
    ask = count
    for _ in range(3):
        if equal_count(best["triangles_out"], count):
            break
        d = run(path, ["--triangles", str(max(1, ask))], method, out)
        ask += count - d["triangles_out"]
        if abs(d["triangles_out"] - count) < abs(best["triangles_out"] - count):
            best = d
    return best

def main():
    ratios = [float(x) for x in sys.argv[1:]] or [0.25, 0.1]
    if not os.path.isdir(MODELS):
        print(f"skipped: no shared models at {MODELS}")
        return
    print("| model | ratio | triangles in | " + " | ".join(f"{m} tris / held-out RMS %" for m in METHODS) + " |")
    print("|---|---:|---:|" + "---:|" * len(METHODS))
    with tempfile.TemporaryDirectory() as tmp:
        for f in model_files(MODELS):
            for ratio in ratios:
                path, out = os.path.join(MODELS, f), os.path.join(tmp, "out.glb")
                a = run(path, ["--ratio", str(ratio)], "articulated", out)
                n = a["triangles_out"]
                runs = {m: at_count(path, ratio, m, n, out) for m in METHODS if m != "articulated"}
                runs["articulated"] = a
                ranked = [m for m in METHODS if equal_count(runs[m]["triangles_out"], n)]
                best = min(ranked, key=lambda m: runs[m]["heldout"]["rms"])
                cells = []
                for m in METHODS:
                    d = runs[m]
                    note = " (synthetic poses)" if any(p.get("synthetic_poses") for p in d["parts"]) else ""
                    note += "" if m in ranked else " (not matched)"
                    rms = f"{100 * d['heldout']['rms']:.4f}"
                    # Bold only a strict best: rigidly skinned files tie every method.
                    unique = sum(runs[k]["heldout"]["rms"] == runs[best]["heldout"]["rms"] for k in ranked) == 1
                    rms = f"**{rms}**" if m == best and len(ranked) > 1 and unique else rms
                    cells.append(f"{d['triangles_out']} / {rms}{note}")
                print(f"| {os.path.basename(f)} | {ratio} | {a['triangles_in']} | " + " | ".join(cells) + " |")

if __name__ == "__main__":
    main()
