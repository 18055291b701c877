#!/usr/bin/env bash
# Builds the Python module into a venv and runs its tests:  crates/skinlod-py/test.sh
# The venv (target/pyvenv, git-ignored) gets the pinned tools of requirements-dev.txt on
# first use; `maturin develop --release` then installs the module from this checkout (the
# package python/skinlod/, editable, with the extension built into it as _skinlod*.so).
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(cd "$HERE/../.." && pwd)"
VENV="$ROOT/target/pyvenv"
REQ="$HERE/requirements-dev.txt"
STAMP="$VENV/.requirements"
if [[ ! -x "$VENV/bin/python" || ! -f "$STAMP" ]] || ! cmp -s "$REQ" "$STAMP"; then
  echo "== python venv: $VENV (maturin, numpy, pytest from requirements-dev.txt)"
  rm -rf "$VENV"
  # A Debian system Python keeps venv's ensurepip in a separate package.
  python3 -c 'import ensurepip' 2>/dev/null || "$ROOT/tests/external/apt_install.sh" python3-venv
  python3 -m venv "$VENV"
  "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check -r "$REQ"
  cp "$REQ" "$STAMP"
fi
echo "== maturin develop --release"
VIRTUAL_ENV="$VENV" PATH="$VENV/bin:$PATH" maturin develop --release --quiet -m "$HERE/Cargo.toml"
echo "== cargo build --release -p skinlod-cli (tests/test_asset_lods.py compares with its bytes)"
cargo build --release --quiet -p skinlod-cli --manifest-path "$ROOT/Cargo.toml"
# tests/test_batch.py runs a real two-node Ray cluster; without Ray it skips, except where a
# run must check everything (CI, or SKINLOD_REQUIRE_SHARED=1): there a missing Ray fails.
# An explicit SKINLOD_REQUIRE_RAY (e.g. 0) is kept.
if [[ "${CI:-}" == "true" || "${SKINLOD_REQUIRE_SHARED:-}" == "1" ]]; then
  export SKINLOD_REQUIRE_RAY="${SKINLOD_REQUIRE_RAY:-1}"
fi
echo "== pytest crates/skinlod-py/tests"
# -rs lists each skipped test with its reason under the "N skipped" count.
"$VENV/bin/python" -m pytest -q -rs "$HERE/tests"
