#!/usr/bin/env bash
# Installs Debian packages that are missing (as root, or through sudo):
#   tests/external/apt_install.sh PACKAGE...
# Used for Chromium (three.js checks, the viewer) and the system libraries bpy loads, so a
# fresh machine gets them from the project's own files. Exits non-zero with a reason.
set -euo pipefail
missing=()
for p in "$@"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
[[ ${#missing[@]} -eq 0 ]] && exit 0
command -v apt-get >/dev/null || { echo "apt_install: apt-get not available; install by hand: ${missing[*]}" >&2; exit 1; }
SUDO=""; [[ $(id -u) -ne 0 ]] && SUDO="sudo"
echo "    running: apt-get install -y --no-install-recommends ${missing[*]}"
$SUDO apt-get update -qq || { echo "apt_install: apt-get update failed" >&2; exit 1; }
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null \
  || { echo "apt_install: apt-get install ${missing[*]} failed" >&2; exit 1; }
