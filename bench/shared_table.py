#!/usr/bin/env python3
"""Runs `skinlod simplify --json` on every shared model with each method at the given ratios and
prints a Markdown table of held-out error (skinlod's own metric). Used for the README's
shared-model table:  python3 bench/shared_table.py [RATIO ...]"""
import glob, json, os, subprocess, sys, tempfile

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MODELS = os.environ.get("SKINLOD_MODELS", os.path.join(REPO, "..", "shared", "models"))
BIN = os.path.join(REPO, "target", "release", "skinlod")


def model_files(models):
    """Every .glb/.gltf in the folder or one level below it (a model with its own folder),
    so a model added to ../shared/models is in the table without editing this script."""
    found = glob.glob(os.path.join(models, "*")) + glob.glob(os.path.join(models, "*", "*"))
    return sorted(os.path.relpath(p, models) for p in found if p.lower().endswith((".glb", ".gltf")))

METHODS = ["static", "mohr", "articulated"]

def run(path, ratio, method, out):
    r = subprocess.run([BIN, "simplify", path, "-o", out, "--ratio", str(ratio), "--method", method,
                        "--json", "-q"], capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"skinlod failed on {path}: {r.stderr.strip()}")
    return json.loads(r.stdout)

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
                cells, tin = [], 0
                for m in METHODS:
                    d = run(os.path.join(MODELS, f), ratio, m, os.path.join(tmp, "out.glb"))
                    tin = d["triangles_in"]
                    note = " (synthetic poses)" if any(p.get("synthetic_poses") for p in d["parts"]) else ""
                    cells.append(f"{d['triangles_out']} / {100 * d['heldout']['rms']:.4f}{note}")
                print(f"| {os.path.basename(f)} | {ratio} | {tin} | " + " | ".join(cells) + " |")

if __name__ == "__main__":
    main()
