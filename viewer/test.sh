#!/usr/bin/env bash
# The viewer end to end: a built-in model and its LOD load side by side in headless
# Chromium, both skinned and both drawn, at the same clip time; bad input gives an error.
# Installs Debian's chromium when missing (unless $CHROMIUM names another browser).
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(cd "$HERE/.." && pwd)"
if [[ -z "${CHROMIUM:-}" ]]; then
  "$ROOT/tests/external/apt_install.sh" chromium
fi
"$HERE/install.sh"
WORK="$ROOT/target/viewer-test"
rm -rf "$WORK"; mkdir -p "$WORK"
cargo build --release -q -p skinlod-cli --manifest-path "$ROOT/Cargo.toml"
cargo run --release -q -p skinlod-gltf --example builtin --manifest-path "$ROOT/Cargo.toml" -- "$WORK" 0.25 3 >/dev/null
"$ROOT/target/release/skinlod" simplify "$WORK/creature.glb" -o "$WORK/creature_lod.glb" --ratio 0.05 -q >/dev/null

echo "== viewer: creature.glb beside its 5% LOD, at t = 0.5 s"
node "$HERE/serve.mjs" "$WORK/creature.glb" "$WORK/creature_lod.glb" --screenshot "$WORK/shot.png" --time 0.5 \
  > "$WORK/state.json"
node - "$WORK/state.json" <<'JS'
const fs = require('node:fs');
const s = JSON.parse(fs.readFileSync(process.argv[2], 'utf8'));
const fail = (m) => { console.error(`viewer test FAILED: ${m}\n${JSON.stringify(s)}`); process.exit(1); };
if (!s.ready || s.error) fail('not ready');
if (!(s.triangles[1] > 0 && s.triangles[1] * 10 < s.triangles[0])) fail('triangle counts');
if (s.skinnedMeshes.join() !== '1,1') fail('both sides must be skinned');
if (s.clips.join() !== 'fit,heldout' || s.clip !== 'fit' || s.time !== 0.5) fail('clip and time');
if (!(s.coverage[0] > 0.01 && s.coverage[1] > 0.01)) fail('a side drew nothing');
// The creature is long and thin: each side covers about 3.5% of its half. Were the background
// reference wrong, every pixel would count as drawn (coverage 1); 0.25 is 7 times what it is
// and far from 1.
if (!(s.coverage[0] < 0.25 && s.coverage[1] < 0.25)) fail('coverage implausibly high: is the background reference wrong?');
if (Math.abs(s.coverage[0] - s.coverage[1]) > 0.5 * s.coverage[0]) fail('the LOD covers a very different area');
if (!(fs.statSync(s.screenshot).size > 10000)) fail('screenshot');
console.log(`viewer ok: ${s.triangles[0]} vs ${s.triangles[1]} triangles, coverage ${s.coverage.join(' / ')}, ${s.screenshot}`);
JS

echo "== viewer: bad input"
if node "$HERE/serve.mjs" "$WORK/nothere.glb" "$WORK/creature_lod.glb" --screenshot "$WORK/x.png" 2>"$WORK/err.txt"; then
  echo "viewer test FAILED: a missing file was accepted"; exit 1
fi
grep -q "no such file: .*nothere.glb" "$WORK/err.txt" || { echo "viewer test FAILED: $(cat "$WORK/err.txt")"; exit 1; }
# No trailing newline: GLTFLoader quotes the text in its error, and grep reads line by line.
printf 'not a glTF file' > "$WORK/junk.glb"
if node "$HERE/serve.mjs" "$WORK/junk.glb" "$WORK/creature_lod.glb" --screenshot "$WORK/x.png" 2>"$WORK/err.txt"; then
  echo "viewer test FAILED: a non-glTF file was accepted"; exit 1
fi
# The viewer's own message (which side, which file), then why: without the GLB magic,
# GLTFLoader hands the bytes to JSON.parse, whose error (Chromium's wording) ends so. Any other
# error (a server, browser or page failure) is a bug, not the rejection this checks.
grep -qE "^serve\.mjs: viewer: original junk\.glb: .*is not valid JSON" "$WORK/err.txt" \
  || { echo "viewer test FAILED: not the expected error for a non-glTF file: $(cat "$WORK/err.txt")"; exit 1; }
[[ ! -e "$WORK/x.png" ]] || { echo "viewer test FAILED: a screenshot was written for bad input"; exit 1; }
echo "viewer bad input ok: $(head -c 200 "$WORK/err.txt")"
