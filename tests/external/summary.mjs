#!/usr/bin/env node
// Summary table for check_outputs.sh (reads the raw outputs it left in WORK).
//   node summary.mjs WORK TOTAL_SECONDS ORIG OUT [ORIG OUT ...]
import { readFileSync, existsSync } from 'node:fs';
import path from 'node:path';

const [work, totalS, ...rest] = process.argv.slice(2);
const pairs = [];
for (let i = 0; i < rest.length; i += 2) pairs.push([rest[i], rest[i + 1]]);

const read = (f) => (existsSync(path.join(work, f)) ? readFileSync(path.join(work, f), 'utf8') : '');
const rc = (f) => { const t = read(f).trim(); return t === '' ? null : Number(t); };
const jsonLines = (f) => read(f).split('\n').filter((l) => l.startsWith('{')).map((l) => { try { return JSON.parse(l); } catch { return null; } });
const tail = (f, n = 6) => read(f).trim().split('\n').slice(-n).join('\n      ');
const secs = (f) => { const [a, b] = read(f).trim().split(/\s+/).map(Number); return Number.isFinite(a) && Number.isFinite(b) ? (b - a).toFixed(1) : '?'; };

const validate = jsonLines('validate.jsonl');
const three = jsonLines('three.jsonl');
const blender = jsonLines('blender.jsonl');
const threeRc = rc('three.rc'), blenderRc = rc('blender.rc');

const short = (p) => { const parts = path.resolve(p).split(path.sep); return parts.slice(-2).join('/'); };
const rows = [];
const details = [];
let failed = false;

pairs.forEach(([orig, out], i) => {
  // --- validator
  const v = validate[i] && validate[i].file === out && validate[i].baseline === orig ? validate[i] : null;
  const vrc = rc('validate.rc');
  let vcol, vok;
  if (!v) {
    vok = false; vcol = `CRASH(rc=${vrc})`;
    details.push(`[${i}] validator produced no result for ${out}:\n      ${tail('validate.err')}`);
  } else {
    vok = !!v.pass;
    const nw = v.newCodes?.warning ?? [];
    vcol = `E${v.errors} W${v.warnings} I${v.infos}` + (nw.length ? ` +W:${nw.join(',')}` : '');
    if (!vok) details.push(`[${i}] validator: ${(v.reasons ?? []).join('; ') || v.fatal || `rc=${vrc}`}`);
    for (const n of v.notes ?? []) details.push(`[${i}] validator note: ${n}`);
  }
  // --- three.js (one JSON line per OUT, in order)
  const t = three[i];
  let tcol, tok;
  if (!t || t.file !== out) {
    tok = false; tcol = `CRASH(rc=${threeRc})`;
    details.push(`[${i}] three.js produced no result for ${out}:\n      ${tail('three.err')}`);
  } else {
    tok = !!t.ok;
    tcol = tok ? `skin=${t.skinnedMeshes} tri=${t.skinnedTriangles} bones=${t.bones} anim=${t.animations} cov=${t.coverage}` : 'FAIL';
    if (!tok) details.push(`[${i}] three.js: ${t.error}`);
  }
  // --- blender
  const b = blender[i];
  let bcol, bok;
  if (!b || b.file !== out) {
    bok = false; bcol = `CRASH(rc=${blenderRc})`;
    details.push(`[${i}] blender produced no result for ${out}:\n      ${tail('blender.err')}`);
  } else {
    bok = !!b.ok;
    bcol = bok ? `arm=${b.armatures} skin=${b.skinnedMeshes} tri=${b.skinnedTriangles} act=${b.actions}` : 'FAIL';
    if (!bok) details.push(`[${i}] blender: ${b.error}`);
  }
  // --- cross-checks between ORIG and OUT, from the validator's reading of both files: the
  // output is a simplification (fewer triangles), keeps every skinned mesh skinned and keeps
  // every animation. Skipped for an original checked against itself (--self).
  let xok = true, xcol = '-';
  if (orig !== out) {
    const a = v?.baselineStats, o = v?.stats;
    const bad = [];
    if (!a || !o) bad.push('no validator statistics to compare');
    else {
      const ta = a.totalTriangleCount, to = o.totalTriangleCount;
      if (!(ta > 0) || to == null) bad.push(`triangle counts unknown (${ta} -> ${to})`);
      else if (!(to < ta)) bad.push(`not simplified: triangles ${ta} -> ${to}`);
      if (a.hasSkins && !o.hasSkins) bad.push('the original has skins, the output none');
      if (a.skinnedNodes == null || o.skinnedNodes == null) bad.push('skinned nodes unknown');
      else {
        const kept = new Set(o.skinnedNodes.map(([n]) => n));
        const lost = a.skinnedNodes.filter(([n]) => !kept.has(n));
        if (lost.length) bad.push(`skin lost on node(s) ${lost.map(([n, name]) => `${n} ${JSON.stringify(name)}`).join(', ')}`);
      }
      if (a.animationCount !== o.animationCount) bad.push(`animation count ${a.animationCount} -> ${o.animationCount}`);
      xcol = ta > 0 && to != null ? `tri ${ta}->${to} (${(100 * to / ta).toFixed(1)}%)` : '?';
    }
    xok = bad.length === 0;
    if (!xok) { xcol = 'FAIL'; details.push(`[${i}] vs original: ${bad.join('; ')}`); }
  }
  const ok = vok && tok && bok && xok;
  if (!ok) failed = true;
  rows.push([String(i), short(out), (vok ? 'ok ' : 'BAD ') + vcol, (tok ? 'ok ' : 'BAD ') + tcol, (bok ? 'ok ' : 'BAD ') + bcol,
    (xok ? 'ok ' : 'BAD ') + xcol, ok ? 'PASS' : 'FAIL']);
});
if (three.length > pairs.length || blender.length > pairs.length) details.push('warning: more result lines than inputs');
if (rc('validate.rc') === 2) { failed = true; details.push(`validate.mjs setup/usage error:\n      ${tail('validate.err')}`); }
if (threeRc === 2) { failed = true; details.push(`three_load.mjs setup/usage error:\n      ${tail('three.err')}`); }
if (blenderRc === 2) { failed = true; details.push(`blender_load.py setup/usage error:\n      ${tail('blender.err')}`); }
const blockedMsg = read('three.err').split('\n').find((l) => l.includes('blocked'));
if (blockedMsg) { failed = true; details.push(blockedMsg); }

const head = ['#', 'output', 'gltf-validator (vs orig)', 'three.js (skinned)', 'blender (skinned)', 'vs orig', 'result'];
const w = head.map((h, c) => Math.max(h.length, ...rows.map((r) => r[c].length)));
const line = (r) => r.map((x, c) => x.padEnd(w[c])).join(' | ');
console.log(line(head));
console.log(w.map((n) => '-'.repeat(n)).join('-|-'));
for (const r of rows) console.log(line(r));
if (details.length) { console.log(''); for (const d of details) console.log(d); }
const nFail = rows.filter((r) => r[6] === 'FAIL').length;
console.log(`\ntimes: validator ${secs('validate.time')}s, three.js ${secs('three.time')}s, blender ${secs('blender.time')}s (parallel), total ${totalS}s`);
console.log(`external-checks: ${rows.length - nFail} passed, ${nFail} failed`);
process.exit(failed ? 1 : 0);
