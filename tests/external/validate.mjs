#!/usr/bin/env node
// Khronos glTF-Validator on .glb / .gltf files (external .bin/.png resolved next to the file).
//
//   node validate.mjs FILE... [--json]
//       per file: counts of errors/warnings/infos/hints and the issue codes.
//       exit 1 if any file has an error (or cannot be read / parsed at all).
//
//   node validate.mjs --compare ORIG OUT [--json]
//   node validate.mjs --baseline ORIG OUT... [--json]
//   node validate.mjs --pairs ORIG OUT [ORIG OUT...] [--json]   (many comparisons, one process)
//       exit 1 if OUT has any error, or any WARNING code that ORIG does not have
//       (the new codes are printed). New info/hint codes are printed but do not fail.
//
// Exit codes: 0 ok, 1 check failed, 2 usage / setup problem.
import { readFile } from 'node:fs/promises';
import path from 'node:path';
import { requireInstalled } from './lib.mjs';

const SEVERITY = ['error', 'warning', 'info', 'hint'];
const EXAMPLES_PER_CODE = 3;

function usage(msg) {
  if (msg) console.error(`error: ${msg}`);
  console.error([
    'usage: validate.mjs FILE... [--json]',
    '       validate.mjs --compare ORIG OUT [--json]',
    '       validate.mjs --baseline ORIG OUT... [--json]',
    '       validate.mjs --pairs ORIG OUT [ORIG OUT...] [--json]   (several comparisons, one process)',
  ].join('\n'));
  process.exit(2);
}

const args = process.argv.slice(2);
let json = false;
let baseline = null;
let mode = 'plain'; // plain | baseline | compare | pairs
const files = [];
for (let i = 0; i < args.length; i++) {
  const a = args[i];
  if (a === '--json') json = true;
  else if (a === '--baseline' || a === '--compare') {
    if (mode !== 'plain') usage('only one of --baseline/--compare/--pairs');
    baseline = args[++i];
    if (!baseline) usage(`${a} needs a file`);
    mode = a.slice(2);
  } else if (a === '--pairs') {
    if (mode !== 'plain') usage('only one of --baseline/--compare/--pairs');
    mode = 'pairs';
  } else if (a === '-h' || a === '--help') usage();
  else if (a.startsWith('--')) usage(`unknown option ${a}`);
  else files.push(a);
}
if (files.length === 0) usage('no input file');
if (mode === 'compare' && files.length !== 1) usage('--compare takes exactly ORIG OUT (use --baseline ORIG OUT... or --pairs for several)');
if (mode === 'pairs' && files.length % 2) usage('--pairs needs ORIG OUT pairs (even number of files)');

const validator = requireInstalled('gltf-validator');

async function validate(file) {
  const abs = path.resolve(file);
  const dir = path.dirname(abs);
  const res = {
    file, ok: false, fatal: null,
    errors: 0, warnings: 0, infos: 0, hints: 0, truncated: false,
    codes: { error: {}, warning: {}, info: {}, hint: {} },
    examples: {}, stats: null,
  };
  let bytes;
  try {
    bytes = new Uint8Array(await readFile(abs));
  } catch (e) {
    res.fatal = `cannot read: ${e.message}`;
    res.errors = 1;
    return res;
  }
  const ext = path.extname(abs).toLowerCase();
  let report;
  try {
    report = await validator.validateBytes(bytes, {
      uri: path.basename(abs),
      format: ext === '.glb' ? 'glb' : ext === '.gltf' ? 'gltf' : undefined,
      maxIssues: 0, // unlimited
      writeTimestamp: false,
      externalResourceFunction: async (uri) => {
        // data: URIs are decoded by the validator itself; everything else is relative to the file.
        const p = path.resolve(dir, decodeURIComponent(uri));
        try {
          return new Uint8Array(await readFile(p));
        } catch (e) {
          throw `cannot load external resource ${uri}: ${e.message}`;
        }
      },
    });
  } catch (e) {
    res.fatal = `validator rejected the input: ${e}`;
    res.errors = 1;
    return res;
  }
  const iss = report.issues;
  res.errors = iss.numErrors;
  res.warnings = iss.numWarnings;
  res.infos = iss.numInfos;
  res.hints = iss.numHints;
  res.truncated = !!iss.truncated;
  for (const m of iss.messages) {
    const sev = SEVERITY[m.severity] ?? `severity${m.severity}`;
    (res.codes[sev] ??= {});
    res.codes[sev][m.code] = (res.codes[sev][m.code] ?? 0) + 1;
    if (m.severity <= 1) {
      const ex = (res.examples[m.code] ??= []);
      if (ex.length < EXAMPLES_PER_CODE) ex.push(`${m.pointer ?? ''} ${m.message}`.trim());
    }
  }
  const info = report.info ?? {};
  res.stats = {
    generator: info.generator ?? null,
    hasSkins: !!info.hasSkins,
    animationCount: info.animationCount ?? 0,
    totalTriangleCount: info.totalTriangleCount ?? null,
    totalVertexCount: info.totalVertexCount ?? null,
    drawCallCount: info.drawCallCount ?? null,
    maxInfluences: info.maxInfluences ?? null,
    extensionsUsed: info.extensionsUsed ?? [],
  };
  res.stats.skinnedNodes = skinnedNodes(bytes, ext);
  res.validatorVersion = report.validatorVersion;
  res.ok = res.errors === 0;
  return res;
}

// The nodes that draw a skinned mesh: a skin, and a mesh whose every primitive has JOINTS_0
// and WEIGHTS_0 ([index, name] each). The validator's report only says whether the document
// has a skin anywhere, which cannot tell that one of several skinned meshes lost its skin.
// null when the JSON cannot be read (the validator reports that as an error).
function skinnedNodes(bytes, ext) {
  let doc;
  try {
    let text;
    if (ext === '.glb') {
      const dv = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
      const len = dv.getUint32(12, true); // first chunk: JSON, right after the 12-byte header
      text = new TextDecoder().decode(bytes.subarray(20, 20 + len));
    } else {
      text = new TextDecoder().decode(bytes);
    }
    doc = JSON.parse(text);
  } catch {
    return null;
  }
  const meshes = doc.meshes ?? [];
  const skinned = (m) => m?.primitives?.length
    && m.primitives.every((p) => p.attributes?.JOINTS_0 !== undefined && p.attributes?.WEIGHTS_0 !== undefined);
  return (doc.nodes ?? []).flatMap((n, i) => (
    n.skin !== undefined && n.mesh !== undefined && skinned(meshes[n.mesh]) ? [[i, n.name ?? '']] : []));
}

function fmtCodes(codes) {
  const e = Object.entries(codes);
  return e.length ? e.map(([c, n]) => (n > 1 ? `${c}x${n}` : c)).join(' ') : '-';
}

function printHuman(r, label = '') {
  const status = r.ok ? 'OK  ' : 'FAIL';
  console.log(`${status} ${label}${r.file}: errors=${r.errors} warnings=${r.warnings} infos=${r.infos} hints=${r.hints}${r.truncated ? ' (truncated)' : ''}`);
  if (r.fatal) console.log(`     fatal: ${r.fatal}`);
  for (const sev of SEVERITY) {
    if (Object.keys(r.codes[sev] ?? {}).length) console.log(`     ${sev.padEnd(7)} ${fmtCodes(r.codes[sev])}`);
  }
  for (const [code, ex] of Object.entries(r.examples)) {
    for (const m of ex) console.log(`       ${code}: ${m}`);
  }
}

// Each file is validated once, even if it is the baseline of several outputs or its own baseline.
const cache = new Map();
const validateCached = (f) => {
  const k = path.resolve(f);
  if (!cache.has(k)) cache.set(k, validate(f));
  return cache.get(k);
};

let failed = false;
if (mode === 'plain') {
  for (const f of files) {
    const r = await validateCached(f);
    if (!r.ok) failed = true;
    if (json) console.log(JSON.stringify(r));
    else printHuman(r);
  }
} else {
  const jobs = mode === 'pairs'
    ? files.flatMap((f, i) => (i % 2 ? [] : [[f, files[i + 1]]]))
    : files.map((f) => [baseline, f]);
  for (const [orig, f] of jobs) {
    const base = await validateCached(orig);
    if (!json) printHuman(base, '[baseline] ');
    const r = await validateCached(f);
    const reasons = [];
    if (base.fatal) reasons.push(`baseline ${orig} could not be validated: ${base.fatal}`);
    const baseCodes = (sev) => new Set(Object.keys(base.codes[sev] ?? {}));
    const newCodes = {};
    for (const sev of SEVERITY) {
      const have = baseCodes(sev);
      newCodes[sev] = Object.keys(r.codes[sev] ?? {}).filter((c) => !have.has(c));
    }
    if (r.fatal) reasons.push(r.fatal);
    if (r.errors > 0) reasons.push(`${r.errors} error(s): ${fmtCodes(r.codes.error)}`);
    if (newCodes.warning.length) reasons.push(`new warning code(s) not in baseline: ${newCodes.warning.join(' ')}`);
    const pass = reasons.length === 0;
    if (!pass) failed = true;
    const notes = [];
    if (newCodes.info.length) notes.push(`new info code(s): ${newCodes.info.join(' ')}`);
    if (newCodes.hint.length) notes.push(`new hint code(s): ${newCodes.hint.join(' ')}`);
    if (base.stats && r.stats) {
      if (base.stats.hasSkins && !r.stats.hasSkins) notes.push('baseline has skins, output has none');
      if (base.stats.animationCount !== r.stats.animationCount)
        notes.push(`animation count ${base.stats.animationCount} -> ${r.stats.animationCount}`);
    }
    if (json) {
      console.log(JSON.stringify({ ...r, baseline: orig, pass, reasons, newCodes, notes,
        baselineCounts: { errors: base.errors, warnings: base.warnings, infos: base.infos, hints: base.hints },
        baselineStats: base.stats }));
    } else {
      printHuman({ ...r, ok: pass });
      for (const x of reasons) console.log(`     FAIL: ${x}`);
      for (const x of notes) console.log(`     note: ${x}`);
      if (pass) console.log('     compare: no errors and no warning codes beyond the baseline');
    }
  }
}
process.exit(failed ? 1 : 0);
