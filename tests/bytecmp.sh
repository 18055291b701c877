#!/usr/bin/env bash
# Byte-identity check for refactors: runs the same commands with two skinlod binaries and
# compares every file they write byte for byte, and every --json with its timing fields
# (`seconds`, `timings`) removed.
#
#   tests/bytecmp.sh OLD_BIN [NEW_BIN] [--quick]
#
#   OLD_BIN   the binary before the change (e.g. built at the base commit and copied away)
#   NEW_BIN   the binary after it (default: target/release/skinlod)
#   --quick   four shared models (Fox, CesiumMan, RobotExpressive, KayKit), static and
#             articulated at 0.1, lods and compare on two; the full run takes every shared
#             model x {static, mohr, articulated} x {0.25, 0.1}, lods 0.5,0.25,0.1 and
#             compare on each, and the demo at reduced size.
#
# Models come from $SKINLOD_MODELS or ../shared/models. Exit 0 when every output matches,
# 1 when one differs (each difference is listed), 2 on usage errors.
set -uo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
REPO="$(cd "$HERE/.." && pwd)"
QUICK=0
ARGS=()
for a in "$@"; do
  if [[ "$a" == --quick ]]; then QUICK=1; else ARGS+=("$a"); fi
done
[[ ${#ARGS[@]} -ge 1 ]] || { sed -n '2,15p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//' >&2; exit 2; }
OLD="$(realpath "${ARGS[0]}")"
NEW="$(realpath "${ARGS[1]:-$REPO/target/release/skinlod}")"
for b in "$OLD" "$NEW"; do [[ -x "$b" ]] || { echo "bytecmp: $b is not an executable" >&2; exit 2; }; done
MODELS="${SKINLOD_MODELS:-$REPO/../shared/models}"
[[ -d "$MODELS" ]] || { echo "bytecmp: no shared models at $MODELS" >&2; exit 2; }
WORK="$(mktemp -d "${TMPDIR:-/tmp}/skinlod-bytecmp.XXXXXX")"
trap 'rm -rf "$WORK"' EXIT

mapfile -t FILES < <(cd "$MODELS" && find . -maxdepth 2 -type f \( -iname '*.glb' -o -iname '*.gltf' \) \
  | sed 's|^\./||' | LC_ALL=C sort)
METHODS=(static mohr articulated)
RATIOS=(0.25 0.1)
if [[ $QUICK == 1 ]]; then
  FILES=(Fox.glb CesiumMan.glb RobotExpressive.glb KayKitMannequin/manny_med_mod.gltf)
  METHODS=(static articulated)
  RATIOS=(0.1)
fi

# Every command, as "name|args"; outputs are written relative to the run's own folder so that
# the JSON (which names them) is the same for both binaries.
CMDS=()
for f in "${FILES[@]}"; do
  n="$(basename "${f%.*}")"
  for m in "${METHODS[@]}"; do
    for r in "${RATIOS[@]}"; do
      CMDS+=("$n-$m-$r|simplify $MODELS/$f -o $n-$m-$r.glb --ratio $r --method $m --json -q")
    done
  done
done
LODS=("${FILES[@]}")
[[ $QUICK == 1 ]] && LODS=(Fox.glb RobotExpressive.glb)
for f in "${LODS[@]}"; do
  n="$(basename "${f%.*}")"
  CMDS+=("$n-lods|lods $MODELS/$f -o $n-lods --ratios 0.5,0.25,0.1 --json -q")
  CMDS+=("$n-compare|compare $MODELS/$f $n-lods/${n}_lod2.glb --json -q")
done
[[ $QUICK == 1 ]] || CMDS+=("demo|demo --resolution 0.25 --targets 2000,1000 --heldout 3 --samples 5000 --quiet -o demo")

run_all() { # BIN DIR
  mkdir -p "$2"
  for c in "${CMDS[@]}"; do
    local name="${c%%|*}" args="${c#*|}"
    # shellcheck disable=SC2086
    (cd "$2" && "$1" $args >"$name.stdout" 2>"$name.stderr"; echo $? >"$name.rc")
  done
}

echo "== bytecmp: ${#CMDS[@]} commands, old $OLD, new $NEW"
run_all "$OLD" "$WORK/old"
run_all "$NEW" "$WORK/new"

# JSON without timings, so that only what a run computes is compared.
strip() {
  python3 - "$1" <<'EOF'
import json, sys
def clean(v):
    if isinstance(v, dict):
        return {k: clean(x) for k, x in v.items() if k not in ("seconds", "timings")}
    if isinstance(v, list):
        return [clean(x) for x in v]
    return v
text = open(sys.argv[1]).read().strip()
try:
    print(json.dumps(clean(json.loads(text)), sort_keys=True, indent=1))
except ValueError:
    print(text)
EOF
}

diffs=0
while IFS= read -r rel; do
  a="$WORK/old/$rel" b="$WORK/new/$rel"
  if [[ ! -f "$b" ]]; then echo "DIFF $rel: only the old binary wrote it"; diffs=$((diffs + 1)); continue; fi
  case "$rel" in
    *.stderr|*.md|demo.stdout) ;; # progress and tables carry times (demo.json has the figures)
    *.stdout|*.json)
      if ! cmp -s <(strip "$a") <(strip "$b"); then
        echo "DIFF $rel (JSON/stdout without timings)"; diffs=$((diffs + 1))
      fi ;;
    *)
      if ! cmp -s "$a" "$b"; then echo "DIFF $rel"; diffs=$((diffs + 1)); fi ;;
  esac
done < <(cd "$WORK/old" && find . -type f | sed 's|^\./||' | LC_ALL=C sort)
while IFS= read -r rel; do
  [[ -f "$WORK/old/$rel" ]] || { echo "DIFF $rel: only the new binary wrote it"; diffs=$((diffs + 1)); }
done < <(cd "$WORK/new" && find . -type f | sed 's|^\./||' | LC_ALL=C sort)
files=$(cd "$WORK/old" && find . -type f | wc -l)
if [[ $diffs -eq 0 ]]; then
  echo "bytecmp: identical: $files files from ${#CMDS[@]} commands"
  exit 0
fi
echo "bytecmp: $diffs difference(s) in $files files"
exit 1
