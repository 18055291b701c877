#!/usr/bin/env bash
# Idempotent installer for the peer LOD tools used by bench/peers/.
#
#   bench/peers/setup.sh            install whatever is missing
#   bench/peers/setup.sh --force    reinstall gltfpack (the shared Blender venv is rebuilt by
#                                   tests/external/setup.sh --force)
#
# Installs:
#   bench/.peers/node/      gltfpack, pinned by bench/peers/package.json + package-lock.json
#                           (npm ci; gltfpack ships a WASM build, so nothing is downloaded
#                           at install time beyond the npm tarball)
#   Blender (bpy 5.0.1 + numpy 1.26.4, Python 3.11), pinned by
#   tests/external/requirements-blender.txt, in the venv of tests/external
#   (tests/external/.venv-blender, ~1 GB): if it is missing or stale, tests/external/setup.sh
#   is run to (re)build it (that script also installs the validator that smoke.sh uses, and
#   Debian's chromium if /usr/bin/chromium is missing). One venv for both, built in one place.
#
# Prints what it does; exits non-zero with a "FAILED:" line on any problem.
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(cd "$HERE/../.." && pwd)"
PEERS_DIR="$ROOT/bench/.peers"
NODE_DIR="$PEERS_DIR/node"
EXT_DIR="$ROOT/tests/external"
REQ="$EXT_DIR/requirements-blender.txt"
FORCE=0
case "${1:-}" in
  --force) FORCE=1 ;;
  "") ;;
  -h|--help) sed -n '2,20p' "$0"; exit 0 ;;
  *) echo "usage: $0 [--force]" >&2; exit 2 ;;
esac

T0=$SECONDS
step() { printf '\n==> [peers-setup] %s\n' "$*"; }
info() { printf '    %s\n' "$*"; }
die()  { printf '\n!!! [peers-setup] FAILED: %s\n' "$*" >&2; exit 1; }
trap 'rc=$?; [[ $rc -ne 0 ]] && printf "!!! [peers-setup] aborted (exit %s) at line %s: %s\n" "$rc" "$LINENO" "$BASH_COMMAND" >&2' ERR
hash_of() { cat "$@" | sha256sum | cut -d' ' -f1; }

mkdir -p "$PEERS_DIR"

# ---------------------------------------------------------------- gltfpack (npm)
step "gltfpack (npm, pinned by bench/peers/package-lock.json) into $NODE_DIR"
T=$SECONDS
command -v node >/dev/null || die "node not found (Node >= 18 required by gltfpack)"
command -v npm  >/dev/null || die "npm not found"
NODE_MAJOR=$(node -p 'process.versions.node.split(".")[0]')
[[ $NODE_MAJOR -ge 18 ]] || die "Node >= 18 required, found $(node --version)"
WANT=$(hash_of "$HERE/package.json" "$HERE/package-lock.json")
if [[ $FORCE -eq 0 && -f "$NODE_DIR/.stamp" && "$(cat "$NODE_DIR/.stamp")" == "$WANT" \
      && -f "$NODE_DIR/node_modules/gltfpack/cli.js" ]]; then
  info "up to date (lockfile unchanged), skipping"
else
  rm -rf "$NODE_DIR"; mkdir -p "$NODE_DIR"
  cp "$HERE/package.json" "$HERE/package-lock.json" "$NODE_DIR/"
  info "running: npm ci --prefix $NODE_DIR"
  npm ci --prefix "$NODE_DIR" --no-audit --no-fund --loglevel=error \
    || die "npm ci failed (is the npm registry reachable? is package-lock.json in sync with package.json?)"
  [[ -f "$NODE_DIR/node_modules/gltfpack/cli.js" ]] || die "gltfpack/cli.js missing after npm ci"
  echo "$WANT" > "$NODE_DIR/.stamp"
fi
GP_VER=$(node "$NODE_DIR/node_modules/gltfpack/cli.js" -v 2>&1 | head -1 || true)
[[ "$GP_VER" == gltfpack* ]] || die "gltfpack does not run: node $NODE_DIR/node_modules/gltfpack/cli.js -v printed: $GP_VER"
info "$GP_VER (npm package $(node -p "require('$NODE_DIR/node_modules/gltfpack/package.json').version"))"
info "(gltfpack: $((SECONDS - T)) s)"

# ---------------------------------------------------------------- Blender venv
[[ -f "$REQ" ]] || die "$REQ not found (the Blender pins live in tests/external)"
REQ_HASH=$(hash_of "$REQ")
venv_ok() {  # venv_ok DIR: stamp matches the pins and bpy imports
  [[ -x "$1/bin/python" && -f "$1/.stamp" && "$(cat "$1/.stamp")" == "$REQ_HASH" ]] || return 1
  "$1/bin/python" -c 'import bpy, numpy' >/dev/null 2>&1
}

VENV="$EXT_DIR/.venv-blender"
step "Blender venv shared with tests/external: $VENV"
T=$SECONDS
if venv_ok "$VENV"; then   # --force does not rebuild the shared venv: use tests/external/setup.sh --force
  info "present and matches requirements-blender.txt, reusing"
else
  info "missing or stale: running tests/external/setup.sh (idempotent)"
  "$EXT_DIR/setup.sh" || die "tests/external/setup.sh failed (see above)"
  venv_ok "$VENV" || die "tests/external/setup.sh finished but $VENV still does not import bpy"
fi
info "(venv: $((SECONDS - T)) s)"
# Remember which venv the runners should use (blender_decimate.py / smoke.sh read this).
echo "$VENV" > "$PEERS_DIR/blender-venv"
info "$("$VENV/bin/python" -c 'import bpy, numpy; print("bpy", bpy.app.version_string, "| numpy", numpy.__version__)' 2>/dev/null | tail -1)"
info "python for blender_decimate.py: $VENV/bin/python (recorded in bench/.peers/blender-venv)"

step "done in $((SECONDS - T0)) s"
