#!/usr/bin/env bash
# The glTF conformance suite CI runs: every shared model simplified at ratios 0.25 and 0.1,
# each output checked by the Khronos validator (no error, no warning the input lacks), three.js
# (loads as skinned meshes and plays) and Blender (imports with its armature and animations).
# Without ../shared/models (or $SKINLOD_MODELS) it fails under SKINLOD_REQUIRE_SHARED=1, as
# .ci/run sets it, and elsewhere skips with a message, so a user's clone still passes.
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
REPO="$(cd "$HERE/../.." && pwd)"
MODELS="${SKINLOD_MODELS:-$REPO/../shared/models}"
if [[ ! -d "$MODELS" ]]; then
  if [[ "${SKINLOD_REQUIRE_SHARED:-}" == 1 ]]; then
    echo "SKINLOD_REQUIRE_SHARED is set but there are no shared models at $MODELS" >&2
    exit 1
  fi
  echo "external checks skipped: no shared models at $MODELS"
  exit 0
fi
"$HERE/setup.sh"
cargo build --release -q -p skinlod-cli --manifest-path "$REPO/Cargo.toml"
BIN="$REPO/target/release/skinlod"
WORK="$REPO/target/external"
rm -rf "$WORK"; mkdir -p "$WORK"
PAIRS=()
# Every .glb/.gltf in the folder or one level below (a model with its own folder), so a model
# added to ../shared/models is checked without editing this script.
mapfile -t FILES < <(cd "$MODELS" && find . -maxdepth 2 -type f \( -iname '*.glb' -o -iname '*.gltf' \) \
  | sed 's|^\./||' | LC_ALL=C sort)
if [[ ${#FILES[@]} -eq 0 ]]; then
  echo "no .glb/.gltf files in $MODELS" >&2
  exit 1
fi
echo "external checks on ${#FILES[@]} models: ${FILES[*]}"
for f in "${FILES[@]}"; do
  name="$(basename "${f%.*}")"
  for r in 0.25 0.1; do
    out="$WORK/${name}_${r}.glb"
    "$BIN" simplify "$MODELS/$f" -o "$out" --ratio "$r" --quiet
    PAIRS+=("$MODELS/$f" "$out")
  done
done
"$HERE/check_outputs.sh" "${PAIRS[@]}"
