#!/usr/bin/env bash
# Measure skinlod against the peers: ONE command that regenerates docs/results.md,
# docs/results.json and docs/img/*.png from scratch.
#
#   bench/run.sh                      full run: built-in models at resolution 1.0 + every
#                                     model in ../shared/models, ratios 0.5,0.25,0.1
#   bench/run.sh --quick              small subset (built-ins at 0.25, 3 shared models,
#                                     ratios 0.5,0.1); writes bench/.peers/quick/ unless --out
#   bench/run.sh --models column,Fox --ratios 0.25
#   bench/run.sh --help               every option (bench/run.py --help)
#
# What it does (details in bench/run.py's docstring):
#   1. builds the skinlod CLI (cargo build --release -p skinlod-cli) and writes the built-in
#      models as .glb (crates/skinlod-gltf/examples/builtin.rs);
#   2. installs the peers into git-ignored folders: bench/peers/setup.sh (gltfpack via npm,
#      the Blender bpy venv shared with tests/external) and matplotlib into the venv
#      bench/.peers/venv-plot (pinned by bench/requirements-plot.txt). A peer that cannot be
#      installed or run is reported as such in docs/results.md; the run goes on;
#   3. per model and ratio: LODs with skinlod (articulated, mohr, static), meshoptimizer
#      and meshoptimizer-rs's character mode (skinlod peer-meshopt), gltfpack and Blender
#      Decimate; times (skinlod peer-time for
#      the engine and meshoptimizer in one process); every LOD measured with skinlod compare;
#   4. writes docs/results.json (raw), docs/results.md (tables, notes) and the plots.
# Work files (LODs, logs) go to bench/.peers/run/ (git-ignored).
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
command -v python3 >/dev/null || { echo "bench/run.sh: python3 not found" >&2; exit 2; }
exec python3 "$HERE/run.py" "$@"
