#!/usr/bin/env bash
# Idempotent installer for the external glTF consumers used by tests/external/.
#
#   tests/external/setup.sh            install whatever is missing
#   tests/external/setup.sh --force    reinstall the npm and Python parts
#
# Installs, all into git-ignored folders beside this script:
#   .node/            gltf-validator, pinned by package.json + package-lock.json (npm ci)
#   .venv-blender/    Python 3.11 venv with bpy + numpy<2 (requirements-blender.txt)
# three.js and playwright-core, pinned by viewer/package-lock.json, into viewer/node_modules
# (viewer/install.sh), and, system-wide (apt_install.sh), Debian's `chromium` and the
# libraries bpy loads.
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
NODE_DIR="$HERE/.node"
VIEWER_DIR="$(cd "$HERE/../../viewer" && pwd)"
VENV_DIR="$HERE/.venv-blender"
FORCE=0
[[ "${1:-}" == "--force" ]] && FORCE=1

STEP_T=$SECONDS
step() {
  [[ -n "${STEP_NAME:-}" ]] && printf '    (%s: %d s)\n' "$STEP_NAME" $((SECONDS - STEP_T))
  STEP_NAME="${*%% (*}"; STEP_NAME="${STEP_NAME%% into *}"; STEP_T=$SECONDS
  printf '\n==> [setup] %s\n' "$*"
}
info() { printf '    %s\n' "$*"; }
die()  { printf '\n!!! [setup] FAILED: %s\n' "$*" >&2; exit 1; }
trap 'rc=$?; [[ $rc -ne 0 ]] && printf "!!! [setup] aborted (exit %s) at line %s: %s\n" "$rc" "$LINENO" "$BASH_COMMAND" >&2' ERR

hash_of() { cat "$@" | sha256sum | cut -d' ' -f1; }
T0=$SECONDS

# ---------------------------------------------------------------- chromium
step "Chromium (Debian package) for three_load.mjs"
"$HERE/apt_install.sh" chromium || die "could not install Debian's chromium"
[[ -x /usr/bin/chromium ]] || die "chromium package installed but /usr/bin/chromium is missing"
info "/usr/bin/chromium: $(/usr/bin/chromium --version 2>/dev/null || echo '?')"

# ---------------------------------------------------------------- npm
step "npm package gltf-validator into $NODE_DIR"
command -v node >/dev/null || die "node not found (Node >= 20 required)"
command -v npm  >/dev/null || die "npm not found"
NODE_MAJOR=$(node -p 'process.versions.node.split(".")[0]')
[[ $NODE_MAJOR -ge 20 ]] || die "Node >= 20 required, found $(node --version)"
WANT=$(hash_of "$HERE/package.json" "$HERE/package-lock.json")
if [[ $FORCE -eq 0 && -f "$NODE_DIR/.stamp" && "$(cat "$NODE_DIR/.stamp")" == "$WANT" && -d "$NODE_DIR/node_modules" ]]; then
  info "up to date (lockfile unchanged), skipping"
else
  rm -rf "$NODE_DIR"; mkdir -p "$NODE_DIR"
  cp "$HERE/package.json" "$HERE/package-lock.json" "$NODE_DIR/"
  info "running: npm ci --prefix $NODE_DIR"
  npm ci --prefix "$NODE_DIR" --no-audit --no-fund --loglevel=error \
    || die "npm ci failed (is the npm registry reachable? is package-lock.json in sync with package.json?)"
  [[ -f "$NODE_DIR/node_modules/gltf-validator/package.json" ]] || die "npm package gltf-validator missing after install"
  info "gltf-validator $(node -p "require('$NODE_DIR/node_modules/gltf-validator/package.json').version")"
  echo "$WANT" > "$NODE_DIR/.stamp"
fi

# The viewer's install, not a second copy: three_load.mjs then checks the very three.js the
# viewer shows models with (viewer/local_web.mjs resolves both from there).
step "npm packages three, playwright-core into $VIEWER_DIR/node_modules"
FORCE_ARG=(); [[ $FORCE -eq 1 ]] && FORCE_ARG=(--force)
"$VIEWER_DIR/install.sh" "${FORCE_ARG[@]}" \
  || die "viewer/install.sh failed (is the npm registry reachable? is viewer/package-lock.json in sync with viewer/package.json?)"
for p in three playwright-core; do
  [[ -f "$VIEWER_DIR/node_modules/$p/package.json" ]] || die "npm package $p missing in $VIEWER_DIR/node_modules"
  info "$p $(node -p "require('$VIEWER_DIR/node_modules/$p/package.json').version")"
done

# ---------------------------------------------------------------- bpy venv
step "Python venv with bpy (Blender as a module) into $VENV_DIR"
PY=""
for c in "${PYTHON311:-}" python3.11 python3; do
  [[ -z "$c" ]] && continue
  if command -v "$c" >/dev/null && [[ "$("$c" -c 'import sys;print("%d.%d"%sys.version_info[:2])' 2>/dev/null)" == "3.11" ]]; then
    PY="$(command -v "$c")"; break
  fi
done
[[ -n "$PY" ]] || die "Python 3.11 is required for bpy (no python3.11 / python3 3.11 found; set PYTHON311=/path/to/python3.11)"
info "using $PY ($("$PY" --version))"
WANT=$(hash_of "$HERE/requirements-blender.txt")
if [[ $FORCE -eq 0 && -f "$VENV_DIR/.stamp" && "$(cat "$VENV_DIR/.stamp")" == "$WANT" && -x "$VENV_DIR/bin/python" ]]; then
  info "up to date (requirements unchanged), skipping"
else
  rm -rf "$VENV_DIR"
  info "running: $PY -m venv $VENV_DIR"
  "$PY" -m venv "$VENV_DIR" || die "could not create venv (Debian: apt-get install python3-venv)"
  info "running: pip install -r requirements-blender.txt (bpy wheel is several hundred MB)"
  "$VENV_DIR/bin/python" -m pip install --quiet --disable-pip-version-check -r "$HERE/requirements-blender.txt" \
    || die "pip install of bpy failed (PyPI reachable? Python 3.11 x86_64 Linux needed for the bpy wheel)"
  echo "$WANT" > "$VENV_DIR/.stamp"
fi
# bpy loads X11/GL client libraries even without a display; chromium usually brings them,
# but not on every machine.
"$HERE/apt_install.sh" libxrender1 libxi6 libxkbcommon0 libsm6 libgl1 \
  || die "could not install the system libraries bpy needs"
info "checking: import bpy"
"$VENV_DIR/bin/python" -c 'import bpy, numpy; print("    bpy", bpy.app.version_string, "| numpy", numpy.__version__)' 2>&1 | grep -v '^$' \
  || die "import bpy failed in $VENV_DIR (missing system libraries? try: apt-get install libxrender1 libxi6 libxkbcommon0 libsm6 libgl1)"
"$VENV_DIR/bin/python" -c 'import bpy' >/dev/null 2>&1 || die "import bpy failed in $VENV_DIR"

step "done in $((SECONDS - T0)) s"
