#!/usr/bin/env bash
# Run check_outputs.sh on the shared test models with each original as both ORIG and OUT:
# proves the harness (validator, three.js, Blender) passes on known-good inputs.
#
#   tests/external/check_originals.sh [MODELS_DIR]
#
# MODELS_DIR defaults to $SKINLOD_MODELS, else ../shared/models beside the repository
# (where the session and CI find shared/). The models are read in place, never copied.
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
REPO="$(cd "$HERE/../.." && pwd)"
MODELS="${1:-${SKINLOD_MODELS:-$REPO/../shared/models}}"
[[ -d "$MODELS" ]] || { echo "error: models folder not found: $MODELS (pass it, or set SKINLOD_MODELS)" >&2; exit 2; }
FILES=(
  SimpleSkin/SimpleSkin.gltf
  RiggedFigure.glb
  Fox.glb
  RobotExpressive.glb
  CesiumMan.glb
  KayKitMannequin/manny_med_mod.gltf
  Ely.glb
  Michelle.glb
  BrainStem.glb
)
ARGS=()
for f in "${FILES[@]}"; do
  [[ -f "$MODELS/$f" ]] || { echo "error: missing model $MODELS/$f" >&2; exit 2; }
  ARGS+=("$MODELS/$f" "$MODELS/$f")
done
exec "$HERE/check_outputs.sh" "${ARGS[@]}"
