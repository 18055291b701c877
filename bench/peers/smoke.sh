#!/usr/bin/env bash
# Smoke test of the peer runners: every shared model through gltfpack and Blender Decimate,
# each output checked by the Khronos glTF-Validator and measured.
#
#   bench/peers/smoke.sh [RATIO] [MODEL...]
#
#   RATIO    default 0.25
#   MODEL    default: every .glb/.gltf in $MODELS_DIR or one folder below it, as the other
#            checks find them (MODELS_DIR default /work/shared/models)
#   PEERS="gltfpack blender"   which peers to run (default both)
#
# Needs bench/peers/setup.sh (peers) and tests/external/setup.sh (validator; run here if
# the validator is missing). Outputs go to bench/.peers/smoke/ (git-ignored): one .glb and
# one .log per model and peer, results.jsonl and results.md (the table printed at the end).
#
# Columns: triangles in / out as drawn (gltf_stats.py: nodes x primitives), out/in, the
# runner's seconds= line, validator errors and the warning codes the original does not
# have (validate.mjs --compare), nodes and clips in -> out, and skin_diff.py's largest
# deviation of the skinning matrices (rest pose / worst clip, % of the skinned bbox
# diagonal; this is skeleton + bind pose + animation fidelity, NOT the LOD's geometric
# error: decimation does not enter it).
# Exit: 0 if every run produced a file with 0 validator errors, 1 otherwise, 2 setup problem.
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(cd "$HERE/../.." && pwd)"
MODELS_DIR="${MODELS_DIR:-/work/shared/models}"
PEERS="${PEERS:-gltfpack blender}"
OUTDIR="$ROOT/bench/.peers/smoke"
RATIO="0.25"
if [[ $# -gt 0 && "$1" =~ ^[0-9]*\.?[0-9]+$ ]]; then RATIO="$1"; shift; fi
die() { printf 'smoke.sh: error: %s\n' "$*" >&2; exit 2; }

if [[ $# -gt 0 ]]; then
  MODELS=("$@")
else
  [[ -d "$MODELS_DIR" ]] || die "models directory not found: $MODELS_DIR (set MODELS_DIR)"
  MODELS=()
  while IFS= read -r f; do MODELS+=("$f"); done < <(
    find "$MODELS_DIR" -mindepth 1 -maxdepth 2 -type f \( -iname '*.glb' -o -iname '*.gltf' \) | LC_ALL=C sort)
  [[ ${#MODELS[@]} -gt 0 ]] || die "no models found in $MODELS_DIR"
fi
for m in "${MODELS[@]}"; do [[ -f "$m" ]] || die "model not found: $m"; done

# ---- setup checks
[[ -f "$ROOT/bench/.peers/node/node_modules/gltfpack/cli.js" && -f "$ROOT/bench/.peers/blender-venv" ]] \
  || { echo "==> peers not installed: running bench/peers/setup.sh"; "$HERE/setup.sh" || die "bench/peers/setup.sh failed"; }
BLENDER_PY="$(cat "$ROOT/bench/.peers/blender-venv")/bin/python"
[[ -x "$BLENDER_PY" ]] || die "$BLENDER_PY missing; run bench/peers/setup.sh"
VALIDATE="$ROOT/tests/external/validate.mjs"
if [[ ! -f "$ROOT/tests/external/.node/node_modules/gltf-validator/package.json" ]]; then
  echo "==> glTF-Validator not installed: running tests/external/setup.sh"
  "$ROOT/tests/external/setup.sh" || die "tests/external/setup.sh failed"
fi

export SMOKE_STATS="$HERE/gltf_stats.py"
mkdir -p "$OUTDIR"
RES="$OUTDIR/results.jsonl"
: > "$RES"
T0=$SECONDS
echo "==> smoke: ratio $RATIO, ${#MODELS[@]} model(s), peers: $PEERS, outputs in $OUTDIR"

for m in "${MODELS[@]}"; do
  base="$(basename "$m")"; name="${base%.*}"
  for peer in $PEERS; do
    out="$OUTDIR/$name.$peer.glb"
    log="$OUTDIR/$name.$peer.log"
    rm -f "$out"
    printf '    %-18s %-9s ... ' "$name" "$peer"
    rc=0
    case "$peer" in
      gltfpack) "$HERE/gltfpack.sh" "$m" "$out" "$RATIO" >"$log" 2>&1 || rc=$? ;;
      blender)  "$BLENDER_PY" "$HERE/blender_decimate.py" "$m" "$out" "$RATIO" >"$log" 2>&1 || rc=$? ;;
      *) die "unknown peer '$peer' (known: gltfpack blender)" ;;
    esac
    secs=$(grep -E '^seconds=' "$log" | tail -1 | cut -d= -f2 || true)
    val='null'; diff='null'; reason=""
    if [[ $rc -ne 0 || ! -s "$out" ]]; then
      reason="exit $rc: $(grep -E 'error|Error|FAILED' "$log" | tail -1 | cut -c1-200)"
      echo "FAILED ($reason)"
    else
      val=$(node "$VALIDATE" --compare "$m" "$out" --json 2>/dev/null | tail -1 || true)
      [[ -n "$val" ]] || val='null'
      diff=$(python3 "$HERE/skin_diff.py" "$m" "$out" --json 2>/dev/null || echo null)
      echo "ok (${secs:-?} s)"
    fi
    python3 - "$m" "$out" "$peer" "$rc" "${secs:-}" "$reason" "$log" "$val" "$diff" >>"$RES" <<'EOF'
import json, subprocess, sys, os
m, out, peer, rc, secs, reason, log, val, diff = sys.argv[1:]
def st(f):
    p = subprocess.run([sys.executable, os.environ["SMOKE_STATS"], f, "--json"], capture_output=True, text=True)
    return json.loads(p.stdout) if p.returncode == 0 else None
rec = {"model": os.path.basename(m), "peer": peer, "rc": int(rc), "seconds": float(secs) if secs else None,
       "reason": reason, "log": log, "in": st(m), "out": st(out) if os.path.isfile(out) else None,
       "validator": json.loads(val), "skin_diff": json.loads(diff)}
notes = []
with open(log) as f:
    for ln in f:
        ln = ln.rstrip()
        if ln.startswith(("skipped", "shape keys removed", "warning:", "chosen_se=", "triangles_in=")):
            notes.append(ln)
rec["runner_notes"] = notes
print(json.dumps(rec))
EOF
  done
done

echo "==> smoke done in $((SECONDS - T0)) s"
python3 - "$RES" "$RATIO" >"$OUTDIR/results.md" <<'EOF'
import json, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
ratio = float(sys.argv[2])
print(f"| model | peer | tris in | tris out | out/in | s | val. errors | new warnings | nodes | clips | skin dev. rest / worst clip % | notes |")
print("|---|---|---:|---:|---:|---:|---:|---|---|---|---|---|")
bad = 0
for r in rows:
    i, o, v, d = r["in"] or {}, r["out"] or {}, r["validator"], r["skin_diff"]
    if r["rc"] != 0 or not o:
        bad += 1
        print(f"| {r['model']} | {r['peer']} | {i.get('triangles','?')} | - | - | - | - | - | - | - | - | **FAILED**: {r['reason']} |")
        continue
    ti, to = i["triangles"], o["triangles"]
    errs = v["errors"] if v else "?"
    if not v or v["errors"]:
        bad += 1
    neww = " ".join(v.get("newCodes", {}).get("warning", [])) if v else "?"
    notes = []
    if i.get("skinnedTriangles") != ti:
        notes.append(f"skinned {i['skinnedTriangles']}->{o['skinnedTriangles']}")
    if to > 1.05 * int(ti * ratio):
        notes.append("target not reached")
    if i["primitives"] != o["primitives"] or i["meshes"] != o["meshes"]:
        notes.append(f"meshes/prims {i['meshes']}/{i['primitives']}->{o['meshes']}/{o['primitives']}")
    if i["skins"] != o["skins"]:
        notes.append(f"skins {i['skins']}->{o['skins']}")
    if i["morphPrimitives"] != o["morphPrimitives"]:
        notes.append(f"morph prims {i['morphPrimitives']}->{o['morphPrimitives']}")
    for n in r["runner_notes"]:
        if n.startswith("chosen_se="):
            notes.append(n.split(" ")[0].replace("chosen_", ""))
        elif n.startswith("skipped"):
            notes.append("skipped " + n.split(": ", 1)[1].split(" (")[0])
        elif n.startswith("warning:"):
            notes.append(n)
    dev = "-"
    if d and "clips" in d:
        rest = next((c for c in d["clips"] if c["clip"] == "rest"), None)
        clips = [c for c in d["clips"] if c["clip"] != "rest" and "maxPct" in c]
        worst = max(clips, key=lambda c: c["maxPct"]) if clips else None
        dev = f"{rest['maxPct']:.3g}" if rest else "?"
        dev += f" / {worst['maxPct']:.3g}" if worst else " / -"
        short = [c for c in clips if abs(c.get("durationOrig", 0) - c.get("durationOut", 0)) > 1e-3]
        if short:
            notes.append("clip duration " + ", ".join(f"{c['durationOrig']}->{c['durationOut']}" for c in short))
        missing = [c["clip"] for c in d["clips"] if "error" in c]
        if missing:
            notes.append(f"clips missing: {missing}")
    elif d and "error" in d:
        dev = "n/a: " + d["error"]
    print(f"| {r['model']} | {r['peer']} | {ti} | {to} | {to / ti:.3f} | {r['seconds']} | {errs} | {neww or '-'} "
          f"| {i['nodes']}->{o['nodes']} | {i['animations']}->{o['animations']} | {dev} | {'; '.join(notes) or '-'} |")
print(f"\n{len(rows)} runs, {bad} with a failure or validator errors.")
sys.exit(0)
EOF
cat "$OUTDIR/results.md"
echo
echo "(table: $OUTDIR/results.md, raw: $RES)"
if grep -q ', 0 with a failure' "$OUTDIR/results.md"; then exit 0; else exit 1; fi
