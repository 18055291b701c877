#!/usr/bin/env bash
# Installs the pinned three.js and playwright-core (viewer/package-lock.json) into
# viewer/node_modules when they are missing or the lockfile changed:
#   viewer/install.sh [--force]
# It is the one install of them: viewer/test.sh and tests/external/setup.sh both call it, so the
# viewer and the three.js conformance check always run the same versions.
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
STAMP="$HERE/node_modules/.skinlod-lock"
# The stamp is a copy of the lockfile that was installed: npm ci refuses a package.json that
# disagrees with the lockfile, so a changed pin always shows up as a changed lockfile.
if [[ "${1:-}" == "--force" ]] || ! cmp -s "$HERE/package-lock.json" "$STAMP" 2>/dev/null; then
  echo "== npm ci --prefix viewer"
  # playwright-core fetches no browser (Debian's chromium is used); the variable keeps it so.
  PLAYWRIGHT_SKIP_BROWSER_DOWNLOAD=1 npm ci --prefix "$HERE" --no-audit --no-fund --loglevel=error
  cp "$HERE/package-lock.json" "$STAMP"
fi
