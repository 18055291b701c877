#!/usr/bin/env bash
# Run the three external consumers on skinlod outputs and print a summary table.
#
#   tests/external/check_outputs.sh ORIG OUT [ORIG OUT ...]
#   tests/external/check_outputs.sh --self FILE...      (each FILE is its own ORIG: checks originals)
#
# Per pair:
#   1. validate.mjs --compare ORIG OUT   Khronos glTF-Validator: OUT has no error and no warning
#                                        code that ORIG lacks
#   2. three_load.mjs OUT                three.js GLTFLoader in headless Chromium: loads, >=1
#                                        SkinnedMesh, first clip plays + renders without throwing,
#                                        draws some pixel, no console warning or error
#   3. blender_load.py OUT               Blender's importer: imports, >=1 armature, deforms finitely
#   4. (summary.mjs, when OUT is not ORIG) OUT has fewer triangles than ORIG, every node that
#                                        draws a skinned mesh in ORIG still does, same number
#                                        of animations
# Exit 0 if every check passed, 1 if any failed, 2 on usage / setup problems.
# Keep the raw outputs with KEEP_WORK=DIR (otherwise a temp dir is removed at exit).
set -uo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
PY="$HERE/.venv-blender/bin/python"

usage() {
  [[ -n "${1:-}" ]] && echo "error: $1" >&2
  sed -n '2,6p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//' >&2
  exit 2
}

ORIGS=(); OUTS=()
if [[ "${1:-}" == "--self" ]]; then
  shift
  [[ $# -ge 1 ]] || usage "--self needs at least one file"
  for f in "$@"; do ORIGS+=("$f"); OUTS+=("$f"); done
else
  [[ $# -ge 2 ]] || usage "need ORIG OUT pairs"
  (( $# % 2 == 0 )) || usage "odd number of arguments: need ORIG OUT pairs (or --self FILE...)"
  while [[ $# -gt 0 ]]; do ORIGS+=("$1"); OUTS+=("$2"); shift 2; done
fi
for f in "${ORIGS[@]}" "${OUTS[@]}"; do
  [[ -f "$f" ]] || usage "no such file: $f"
done

missing=()
command -v node >/dev/null || missing+=("node")
[[ -d "$HERE/.node/node_modules/gltf-validator" ]] || missing+=("gltf-validator in $HERE/.node")
VIEWER_MODULES="$(cd "$HERE/../../viewer" && pwd)/node_modules"
[[ -d "$VIEWER_MODULES/three" && -d "$VIEWER_MODULES/playwright-core" ]] || missing+=("three/playwright-core in $VIEWER_MODULES")
[[ -x "${CHROMIUM:-/usr/bin/chromium}" ]] || missing+=("${CHROMIUM:-/usr/bin/chromium}")
[[ -x "$PY" ]] || missing+=("$PY")
if [[ ${#missing[@]} -gt 0 ]]; then
  printf 'error: missing: %s\n       run tests/external/setup.sh first\n' "$(IFS=', '; echo "${missing[*]}")" >&2
  exit 2
fi

if [[ -n "${KEEP_WORK:-}" ]]; then
  WORK="$KEEP_WORK"; mkdir -p "$WORK"
else
  WORK="$(mktemp -d "${TMPDIR:-/tmp}/skinlod-external.XXXXXX")"
  trap 'rm -rf "$WORK"' EXIT
fi
N=${#OUTS[@]}
T0=$(date +%s.%N)
echo "== check_outputs: $N pair(s), work dir $WORK"

# Blender (CPU, single process) runs in the background while the validator and
# three.js/Chromium run in the foreground: the machine has 2 cores.
(
  s=$(date +%s.%N)
  "$PY" "$HERE/blender_load.py" "${OUTS[@]}" >"$WORK/blender.jsonl" 2>"$WORK/blender.err"
  echo $? >"$WORK/blender.rc"
  echo "$s $(date +%s.%N)" >"$WORK/blender.time"
) &
BL_PID=$!

PAIRS=()
for ((i = 0; i < N; i++)); do PAIRS+=("${ORIGS[$i]}" "${OUTS[$i]}"); done

# validate.mjs --pairs == one --compare ORIG OUT per pair, in one process (one JSON line each).
s=$(date +%s.%N)
node "$HERE/validate.mjs" --pairs "${PAIRS[@]}" --json >"$WORK/validate.jsonl" 2>"$WORK/validate.err"
echo $? >"$WORK/validate.rc"
echo "$s $(date +%s.%N)" >"$WORK/validate.time"

s=$(date +%s.%N)
node "$HERE/three_load.mjs" "${OUTS[@]}" >"$WORK/three.jsonl" 2>"$WORK/three.err"
echo $? >"$WORK/three.rc"
echo "$s $(date +%s.%N)" >"$WORK/three.time"

wait "$BL_PID"
T1=$(date +%s.%N)

node "$HERE/summary.mjs" "$WORK" "$(awk -v a="$T0" -v b="$T1" 'BEGIN{printf "%.1f", b-a}')" "${PAIRS[@]}"
