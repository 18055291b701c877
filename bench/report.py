#!/usr/bin/env python3
"""docs/results.md from docs/results.json (standard library only; also imported by plot.py).

    python3 bench/report.py [docs/results.json] [OUT.md]     re-render without re-running
"""
import json
import math
import os
import sys

LABEL = {"articulated": "skinlod articulated", "mohr": "skinlod mohr", "static": "skinlod static",
         "meshoptimizer": "meshoptimizer", "meshoptimizer-regularize": "meshoptimizer +Regularize",
         "meshoptimizer-rs-character": "meshoptimizer-rs character",
         "meshoptimizer-rs-best-of": "meshoptimizer-rs best_of",
         "gltfpack": "gltfpack", "blender": "Blender Decimate"}
# The peers as the running text names them.
SHORT_LABEL = {"meshoptimizer": "meshoptimizer", "meshoptimizer-regularize": "+Regularize",
               "meshoptimizer-rs-character": "meshoptimizer-rs character",
               "meshoptimizer-rs-best-of": "meshoptimizer-rs best_of", "gltfpack": "gltfpack",
               "blender": "Blender"}
PEER_METHODS = ["meshoptimizer", "meshoptimizer-regularize", "meshoptimizer-rs-character",
                "meshoptimizer-rs-best-of", "gltfpack", "blender"]
# Time summaries leave out models this small: meshoptimizer takes microseconds there.
TIME_MIN_TRIANGLES = 1000


# ------------------------------------------------------------------------------ accessors
def error_of(rec):
    """(mean RMS, worst max, frame set) of a method's LOD, fractions of the diagonal: the
    held-out frames when there are any, else every frame compared (rest pose only)."""
    c = (rec or {}).get("compare")
    if not c or c.get("status") != "ok":
        return None
    if c.get("heldout"):
        return c["heldout"]["mean_rms"], c["heldout"]["worst_max"], "heldout"
    return c["all"]["mean_rms"], c["all"]["worst_max"], c.get("frame_selection", "rest")


def texture_of(rec):
    """compare's texture error of a method's LOD (share moved, p95, median, unmatched), or
    None when the original has no textured triangles or the compare predates it."""
    c = (rec or {}).get("compare")
    if not c or c.get("status") != "ok":
        return None
    return c.get("texture")


def regions_of(rec):
    """compare's split of the error into where the original deforms and where it moves
    rigidly (over the held-out frames), or None before compare had it."""
    c = (rec or {}).get("compare")
    if not c or c.get("status") != "ok":
        return None
    return c.get("regions")


def fmt_texture(t):
    """`moved % / p95` of a texture record, `-` without one."""
    if not t:
        return "-"
    return f"{100 * t['moved']:.1f} / {t['p95']:.3f}"


def triangles_of(rec):
    c = (rec or {}).get("compare")
    if c and c.get("status") == "ok":
        return c["triangles"][1]
    return ((rec or {}).get("make") or {}).get("triangles_out")


def equal_count(a, b):
    """Whether triangle counts a and b are one budget: within two triangles (a collapse
    removes one or two) or 1.5% of b, whichever is larger, but never more than 5% of b, so
    that below 40 triangles the allowance shrinks and a 2-triangle LOD is not one of 1. The
    one definition of the bench scripts (run.py and shared_table.py import it); the Rust
    accuracy tests (crates/skinlod-cli/tests/accuracy.rs) use the same rule."""
    return abs(a - b) <= min(max(2, math.ceil(0.015 * b)), math.floor(0.05 * b))


def at_count(row, method, count):
    """The LOD of `method` at `count` triangles: the one made at the row's ratio if it landed
    there, else the one phase 3 of run.py made again at that count, if it got there; None
    when the method could not be brought to it (a floor)."""
    rec = row["methods"].get(method) or {}
    for r in (rec, rec.get("equal") or {}):
        t = triangles_of(r)
        if error_of(r) and t and equal_count(t, count):
            return r
    return None


def time_of(row, method):
    """(seconds, ratio to meshoptimizer, what was timed)."""
    timing = row.get("timing") or {}
    trows = timing.get("rows") or {}
    base = (trows.get("meshoptimizer") or {}).get("seconds")
    if base is None:
        base = (((row["methods"].get("meshoptimizer") or {}).get("make")) or {}).get("seconds")
    rec = row["methods"].get(method) or {}
    make = rec.get("make") or {}
    if method in trows:
        s = trows[method]["seconds"]
        what = "simplification only, in-process"
    elif method == "gltfpack":
        s = make.get("seconds")
        what = "one gltfpack CLI run (node start-up, I/O)"
    elif method == "blender":
        s = make.get("decimate_seconds")
        what = "Decimate modifier add + apply (no import/export)"
    elif method.startswith("meshoptimizer-rs"):
        # A peer-time that predates these rows, or where the crate failed: peer-meshopt's own
        # timing of the same call (one run, not the fastest of several).
        s = make.get("seconds")
        what = "the crate's call alone, one peer-meshopt run"
    else:
        s, what = None, ""
    if s is None:
        return None, None, what
    return s, (s / base if base else None), what


def original_triangles(model):
    for row in model["rows"]:
        for rec in row["methods"].values():
            c = rec.get("compare")
            if c and c.get("status") == "ok":
                return c["triangles"][0]
    return (model.get("stats") or {}).get("triangles")


def frame_info(model):
    """The compare record of any method (frames and notes are the same for all)."""
    for row in model["rows"]:
        for k in ["articulated", "static", "mohr"] + PEER_METHODS:
            c = (row["methods"].get(k) or {}).get("compare")
            if c and c.get("status") == "ok":
                return c
    return None


def animated(model):
    c = frame_info(model)
    return bool(c and c.get("heldout") and c["heldout"]["frames"] > 1)


def gmean(xs):
    xs = [x for x in xs if x and x > 0 and math.isfinite(x)]
    return math.exp(sum(map(math.log, xs)) / len(xs)) if xs else None


# ------------------------------------------------------------------------------ formatting
def pct(x, digits=3):
    if x is None:
        return "n/a"
    if not math.isfinite(x):
        return "inf"
    v = 100 * x
    if v == 0:
        return "0"
    if v >= 10:
        return f"{v:.1f}"
    return f"{v:.{digits}g}" if v < 0.001 else f"{v:.4f}" if v < 0.1 else f"{v:.3f}"


def secs(x):
    if x is None:
        return "n/a"
    return f"{x:.4f}" if x < 0.1 else f"{x:.3f}" if x < 10 else f"{x:.1f}"


def times(x):
    if x is None:
        return "n/a"
    return f"{x:.2f}x" if x < 10 else f"{x:.0f}x"


def fmt_int(n):
    return "n/a" if n is None else f"{n:,}"


# ------------------------------------------------------------------------------ cells
def cell_notes(model, row, method, target):
    rec = row["methods"].get(method) or {}
    make = rec.get("make") or {}
    notes = []
    tris = triangles_of(rec)
    if method in ("articulated", "mohr", "static"):
        if make.get("synthetic_poses"):
            notes.append("fit to generated poses (clips too short)")
        if tris and target and tris > 1.05 * target:
            notes.append(f"stopped at {tris / target:.2f}x target")
    elif method.startswith("meshoptimizer"):
        if tris and target and tris > 1.05 * target:
            notes.append(f"stopped at {tris / target:.2f}x target (seams/borders locked)")
    elif method == "gltfpack":
        if make.get("chosen_se"):
            notes.append(f"-se {make['chosen_se']}")
        if make.get("reached") == "no":
            notes.append("target not reached")
    elif method == "blender":
        if make.get("skipped_shape_key_meshes"):
            notes.append(f"{len(make['skipped_shape_key_meshes'])} mesh(es) with shape keys not decimated")
        if tris and target and tris > 1.05 * target:
            notes.append(f"stopped at {tris / target:.2f}x target")
    c = rec.get("compare") or {}
    if c.get("status") == "ok" and c.get("max_influences", [0, 0])[1] > max(4, c["max_influences"][0]):
        notes.append(f"{c['max_influences'][1]} influences")
    return "; ".join(notes)


def model_table(model, row, methods):
    lines = []
    tin = original_triangles(model)
    target = round(tin * row["ratio"]) if tin else None
    errs = {k: error_of(row["methods"].get(k)) for k in methods}
    kind = next((e[2] for e in errs.values() if e), "heldout")
    head_rms = "held-out mean RMS %" if kind == "heldout" else "rest-pose RMS % (no clips)"
    head_max = "worst-pose max %" if kind == "heldout" else "rest-pose max %"
    lines.append(f"**ratio {row['ratio']:g}** (target {fmt_int(target)} of {fmt_int(tin)} triangles)\n")
    ta = triangles_of(row["methods"].get("articulated"))
    lines.append(f"| method | triangles | {head_rms} | articulated / this, equal count | {head_max} | "
                 "rest RMS % | UV moved % / p95 | infl. | time s | x meshopt | notes |")
    lines.append("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|")
    ea = errs.get("articulated")
    entries = []
    for k in methods:
        rec = row["methods"].get(k) or {}
        entries.append((k, rec, LABEL[k]))
        eq = rec.get("equal")
        if eq:
            entries.append((k, eq, f"{LABEL[k]}, again at articulated's count"))
    # Bold: the lowest error among the LODs at articulated's triangle count (a ranking at
    # one budget; LODs of other sizes are shown, not ranked).
    at_ta = [error_of(rec)[0] for _, rec, _ in entries
             if error_of(rec) and error_of(rec)[0] is not None and ta and triangles_of(rec)
             and equal_count(triangles_of(rec), ta)]
    best = min(at_ta) if at_ta else None
    for k, rec, label in entries:
        status = rec.get("status")
        if status != "ok":
            why = rec.get("reason", status or "not run")
            lines.append(f"| {label} | - | - | - | - | - | - | - | - | - | **{status}**: {why} |")
            continue
        c = rec.get("compare") or {}
        if c.get("status") != "ok":
            lines.append(f"| {label} | {fmt_int(triangles_of(rec))} | - | - | - | - | - | - | - | - | "
                         f"**compare failed**: {c.get('reason', '?')} |")
            continue
        e = error_of(rec)
        rms = pct(e[0])
        if e[0] is None and c["triangles"][1] == 0:
            rms = "inf (empty LOD)"
        if best is not None and e[0] == best:
            rms = f"**{rms}**"
        t = c["triangles"][1]
        if k == "articulated":
            vs = "1"
        elif ea and ea[0] and e[0] and ta and equal_count(t, ta):
            vs = f"{ea[0] / e[0]:.2f}"
        else:
            vs = "not equal"
        again = rec is not row["methods"].get(k)
        s, ratio, _ = time_of(row, k) if not again else (None, None, "")
        rest = pct((c.get("rest") or {}).get("rms"))
        notes = (f"asked {rec.get('asked'):.4g}" + (" (ratio)" if k not in ("articulated", "mohr", "static")
                                                   else " triangles")) if again else cell_notes(model, row, k, target)
        lines.append(f"| {label} | {fmt_int(t)} | {rms} | {vs} | {pct(e[1])} | {rest} | "
                     f"{fmt_texture(c.get('texture'))} | {c['max_influences'][1]} | {secs(s)} | {times(ratio)} | {notes} |")
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------------------ summary
def comparisons(record, a, b):
    """Per (model, ratio) on animated models: RMS(a) / RMS(b) with b at a's triangle count,
    or `None` for r where b could not be brought there (its triangles then in tb)."""
    out = []
    for m in record["models"]:
        if not animated(m):
            continue
        for row in m["rows"]:
            ra = row["methods"].get(a)
            ea, ta = error_of(ra), triangles_of(ra)
            if not (ea and ea[0] and ta):
                continue
            rb = at_count(row, b, ta)
            eb = error_of(rb)
            if not (row["methods"].get(b) or {}).get("status") == "ok":
                continue
            out.append({"model": m["name"], "ratio": row["ratio"], "ta": ta,
                        "r": ea[0] / eb[0] if eb and eb[0] else None,
                        "tb": triangles_of(rb) if rb else triangles_of(row["methods"].get(b))})
    return out


def summary(record):
    lines = []
    methods = record["methods"]
    anim = [m["name"] for m in record["models"] if animated(m)]
    still = [m["name"] for m in record["models"] if not animated(m)]
    left_out = ""
    if still:
        one = len(still) == 1
        left_out = (f"{', '.join(still)} {'has' if one else 'have'} no usable clip (rest pose or "
                    f"a single frame) and {'is' if one else 'are'} left out here (see their tables). ")
    lines.append(f"Computed over the {len(anim)} models with animation ({', '.join(anim)}). "
                 + left_out
                 + "Ratios are of held-out mean RMS at **equal triangle counts**: every other "
                 "method's LOD is taken at articulated's count (within 2 triangles or 1.5%, "
                 "never more than 5%), made again at that count where its run at the ratio "
                 "missed it (phase 3 of `bench/run.py`); a method that could not be brought "
                 "there (it stops at a floor above it) is not ranked in that cell. Below 1 means "
                 "articulated is more accurate.\n")
    lines.append("| articulated vs | cells at equal count | geo. mean RMS ratio | articulated better "
                 "| best cell | worst cell | not matched |")
    lines.append("|---|---:|---:|---:|---|---|---:|")
    for b in [k for k in methods if k != "articulated"]:
        cs = comparisons(record, "articulated", b)
        eq = [c for c in cs if c["r"] is not None]
        if not eq:
            lines.append(f"| {LABEL[b]} | 0 | n/a | | | | {len(cs)} |")
            continue
        lo = min(eq, key=lambda c: c["r"])
        hi = max(eq, key=lambda c: c["r"])
        lines.append(
            f"| {LABEL[b]} | {len(eq)} | {gmean([c['r'] for c in eq]):.2f} | "
            f"{sum(c['r'] < 1 for c in eq)}/{len(eq)} | "
            f"{lo['model']} {lo['ratio']:g}: {lo['r']:.2f} | {hi['model']} {hi['ratio']:g}: {hi['r']:.2f} | "
            f"{len(cs) - len(eq)} |")
    lines.append("")
    # per model: articulated / best other, at articulated's count
    lines.append("Per model and ratio: articulated's error, and articulated's error divided by that "
                 "of skinlod static and of the best peer ("
                 + ", ".join(SHORT_LABEL[k] for k in PEER_METHODS if k in methods)
                 + "), each at articulated's triangle count; peers that could not be brought "
                 "to it are listed with the count they stopped at. Below 1: articulated is more "
                 "accurate.\n")
    lines.append("| model | ratio | articulated tris | RMS % | / static | / best peer | "
                 "not matched (stopped at) |")
    lines.append("|---|---:|---:|---:|---:|---|---|")
    for m in record["models"]:
        tag = "" if animated(m) else " (no clip)"
        for row in m["rows"]:
            ra = row["methods"].get("articulated")
            ea, ta = error_of(ra), triangles_of(ra)
            if not (ea and ea[0] and ta):
                lines.append(f"| {m['name']}{tag} | {row['ratio']:g} | n/a | | | | |")
                continue
            es = error_of(at_count(row, "static", ta))
            vs = f"{ea[0] / es[0]:.2f}" if es and es[0] else "n/a"
            peers, missed = [], []
            for k in PEER_METHODS:
                rec = row["methods"].get(k) or {}
                if rec.get("status") != "ok":
                    continue
                e = error_of(at_count(row, k, ta))
                if e and e[0]:
                    peers.append((e[0], k))
                else:
                    t = [triangles_of(r) for r in (rec, rec.get("equal") or {}) if triangles_of(r)]
                    near = min(t, key=lambda x: abs(x - ta)) if t else None
                    missed.append(f"{LABEL[k]} {fmt_int(near)}")
            best = "n/a"
            if peers:
                e, k = min(peers)
                r = ea[0] / e
                best = f"{r:.2f} ({LABEL[k]})"
                best = f"**{best}**" if r < 1 else best
            lines.append(f"| {m['name']}{tag} | {row['ratio']:g} | {ta:,} | {pct(ea[0])} | {vs} | "
                         f"{best} | {', '.join(missed)} |")
    lines.append("\nBold: articulated is more accurate than every peer ranked in that cell.\n")
    texture = texture_summary(record)
    if texture:
        lines.append(texture)
    regions = regions_summary(record)
    if regions:
        lines.append(regions)
    # time
    big = [m for m in record["models"] if (original_triangles(m) or 0) >= TIME_MIN_TRIANGLES]
    lines.append("Time as a multiple of meshoptimizer on the same mesh (geometric mean over the "
                 f"{len(big)} models with at least {TIME_MIN_TRIANGLES:,} triangles and every ratio; "
                 "engine and meshoptimizer timed in one process, simplification only):\n")
    lines.append("| method | geo. mean x meshopt | range |")
    lines.append("|---|---:|---|")
    for k in methods:
        rs = [time_of(row, k)[1] for m in big for row in m["rows"]]
        rs = [r for r in rs if r]
        if rs:
            lines.append(f"| {LABEL[k]} | {times(gmean(rs))} | {times(min(rs))} - {times(max(rs))} |")
    return "\n".join(lines) + "\n"


def articulated_cells(record, ratios=None):
    """(model, row, articulated's record, its triangle count) of every row (of `ratios`
    only, if given) where articulated made a LOD; the rows the per-cell tables list."""
    for m in record["models"]:
        for row in m["rows"]:
            if ratios is not None and row["ratio"] not in ratios:
                continue
            ra = row["methods"].get("articulated")
            ta = triangles_of(ra)
            if ta:
                yield m, row, ra, ta


def texture_summary(record):
    """Per textured model and ratio: the share of the original's surface whose texture
    coordinate moved by more than the threshold (rest pose), for articulated and each peer
    at articulated's triangle count."""
    # Only the methods the run had: an older results.json has no meshoptimizer-rs columns.
    methods = [k for k in ["articulated", "static"] + PEER_METHODS if k in record["methods"]]
    lines = ["Texture fidelity (`skinlod compare`'s `texture`, rest pose): the share of the "
             "original's surface whose texture coordinate moved by more than 0.05 UV units at "
             "the corresponding point of the LOD (closest point on the same material; each "
             "file's KHR_texture_transform applied), and the 95th percentile of that UV distance, "
             "for every method at articulated's triangle count (`n/a`: not brought to it). "
             "Lower is better; bold: the lowest share in the row.\n",
             "| model | ratio | articulated tris | " + " | ".join(LABEL[k] for k in methods) + " |",
             "|---|---:|---:|" + "---:|" * len(methods)]
    rows = 0
    for m, row, ra, ta in articulated_cells(record):
        if not texture_of(ra):
            continue
        ts = {k: texture_of(at_count(row, k, ta)) for k in methods}
        best = min((t["moved"] for t in ts.values() if t), default=None)
        cells = []
        for k in methods:
            t = ts[k]
            cell = fmt_texture(t) if t else "n/a"
            cells.append(f"**{cell}**" if t and t["moved"] == best else cell)
        lines.append(f"| {m['name']} | {row['ratio']:g} | {ta:,} | " + " | ".join(cells) + " |")
        rows += 1
    if not rows:
        return ""
    return "\n".join(lines) + "\n"


# Region tables list the ratios where game LODs live, and models with this much deforming
# area (files without animation, or rigidly skinned ones, have none to split).
REGION_RATIOS = (0.1, 0.05)
REGION_MIN_AREA = 0.01


def regions_summary(record):
    """Per animated model at REGION_RATIOS: the held-out RMS where the original deforms and
    where it moves rigidly, for articulated, static and the best peer of each region, all at
    articulated's triangle count."""
    methods = [k for k in ["articulated", "static"] + PEER_METHODS if k in record["methods"]]
    lines = ["Where the error sits (`skinlod compare`'s `regions`, held-out frames): the RMS, in % of the diagonal, "
             "where the original deforms (a triangle one of whose edges stretches or shrinks by "
             "more than 2% in some compared frame: the skin around joints) and where it moves "
             "rigidly, each over its own samples, for every method at articulated's triangle "
             "count; `share`: the deforming part's share of articulated's squared error. The "
             "best peer of each region is named.\n",
             "| model | ratio | articulated tris | deforming area | articulated deforming / rigid "
             "| share | static deforming / rigid | best peer deforming | best peer rigid "
             "| articulated / best peer (deforming, rigid) |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    rows = 0
    for m, row, ra, ta in articulated_cells(record, REGION_RATIOS):
        ga = regions_of(ra)
        if not ga or ga["over"] != "heldout" or ga["deforming"]["area"] < REGION_MIN_AREA:
            continue
        gs = {k: regions_of(at_count(row, k, ta)) for k in methods}

        def both(g):
            if not g:
                return "n/a"
            return f"{pct(g['deforming']['mean_rms'])} / {pct(g['rigid']['mean_rms'])}"

        def best(region):
            peers = [(g[region]["mean_rms"], k) for k, g in gs.items()
                     if k in PEER_METHODS and g and g[region]["mean_rms"] is not None]
            return min(peers) if peers else None

        def fmt_best(b):
            return f"{pct(b[0])} ({SHORT_LABEL[b[1]]})" if b else "n/a"

        def against(region, b):
            a = ga[region]["mean_rms"]
            return f"{a / b[0]:.2f}x" if b and a is not None and b[0] > 0 else "n/a"

        bd, br = best("deforming"), best("rigid")
        lines.append(f"| {m['name']} | {row['ratio']:g} | {ta:,} | "
                     f"{100 * ga['deforming']['area']:.0f}% | {both(ga)} | "
                     f"{100 * ga['deforming']['error_share']:.0f}% | {both(gs.get('static'))} | "
                     f"{fmt_best(bd)} | {fmt_best(br)} | "
                     f"{against('deforming', bd)}, {against('rigid', br)} |")
        rows += 1
    if not rows:
        return ""
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------------------ document
def render(record, out_dir):
    v, mach, sec = record["versions"], record["machine"], record["seconds"]
    methods = record["methods"]
    L = []
    L.append("# skinlod against the peers\n")
    L.append("*Generated by `bench/run.sh`; do not edit by hand: re-run it (or "
             "`python3 bench/report.py` to re-render from `results.json`).*\n")
    L.append("## How this was produced\n")
    L.append(f"- Command: `{record['command'].strip()}`, started {record['generated']}, "
             f"total **{sec['total'] / 60:.1f} min** (setup {sec['setup']:.0f} s, timed phase "
             f"{sec['timed_phase']:.0f} s, LODs + compare {sec['lods_and_compare']:.0f} s at "
             f"{record['options']['jobs']} jobs).")
    L.append(f"- Machine: `nproc` = {mach['nproc']}, {mach['cpu']}, {mach['memory']}, {mach['os']}.")
    L.append(f"- skinlod: {v.get('skinlod')} at git {v.get('git')}, {v.get('rustc')}.")
    L.append(f"- meshoptimizer {v.get('meshoptimizer')} (Rust crate meshopt {v.get('meshopt_crate')}), "
             f"through `skinlod peer-meshopt`"
             + (f"; meshoptimizer-rs {v['meshoptimizer_rs_crate']} (a Rust port of meshoptimizer "
                "1.3) through `skinlod peer-meshopt --character`." if v.get("meshoptimizer_rs_crate")
                else "."))
    L.append(f"- gltfpack: {v.get('gltfpack') or 'not available'}, node {v.get('node')}; "
             f"Blender: {v.get('blender') or 'not available'}; python {v.get('python')}; "
             f"plots: {(record.get('plots') or {}).get('matplotlib') or 'not drawn'}.")
    L.append(f"- Ratios {', '.join(f'{r:g}' for r in record['options']['ratios'])}; built-in models at "
             f"resolution {record['options']['resolution']:g}; shared models from "
             f"`{record['options']['models_dir']}`. Raw numbers: [`results.json`](results.json).")
    L.append("")
    L.append("Per model and ratio every method makes one LOD file:\n")
    L.append("| method | how |")
    L.append("|---|---|")
    L.append("| skinlod articulated / mohr / static | `skinlod simplify IN -o OUT --ratio R --method M` "
             "(30 frames per clip, 8 fit poses, at most 4 influences) |")
    L.append("| meshoptimizer | `skinlod peer-meshopt IN -o OUT --ratio R`: `meshopt_simplify` on each "
             "mesh's wedge-level index buffer with the rest positions (meshoptimizer's own position "
             "remap finds the attribute seams), target = ratio x triangles, no error limit, no "
             "options; old weights and attributes kept (index-only) |")
    L.append("| meshoptimizer +Regularize | the same with `meshopt_SimplifyRegularize`, the option "
             "gltfpack adds for skinned (and morphed) meshes: more even triangles, which deform "
             "better |")
    if "meshoptimizer-rs-character" in methods:
        L.append("| meshoptimizer-rs character | `skinlod peer-meshopt IN -o OUT --ratio R --character`: "
                 "the crate's `build_character_lod_chain` on the same wedge-level buffer: bone "
                 "weights as attribute channels (one per bone, importance 1) of meshoptimizer's "
                 "attribute-aware simplifier (`simplify_with_attributes`), so collapses that change "
                 "a vertex's weights cost more; rest pose only, no example poses; target = ratio x "
                 "triangles, no error limit; index-only (old weights and attributes kept) |")
    if "meshoptimizer-rs-best-of" in methods:
        L.append("| meshoptimizer-rs best_of | the same with `--best-of` (`CharacterOptions::best_of`): "
                 "per level the crate also builds the plain candidate (no attributes) and keeps the "
                 "one with the lower worst sampled two-sided deviation from the source, sampled in "
                 "the bind pose only (no other poses are given to it) |")
    L.append("| gltfpack | `bench/peers/gltfpack.sh IN OUT R`: `-si R -noq -kn -km -ke -kv -af 0 -ac`, "
             "with the `-se` error limit searched (see caveats) |")
    L.append("| Blender Decimate | `bench/peers/blender_decimate.py IN OUT R`: import, Decimate "
             "(collapse) before the Armature modifier, apply, export GLB |")
    L.append("")
    L.append("Every LOD is then measured with `skinlod compare ORIG LOD --json`: both files posed with "
             "their own skins and clips at the frames `skinlod simplify` holds out (30 frames per "
             "clip, 8 fit poses, at most 32 held-out frames), two-sided sampled surface distance "
             "divided by the posed original's bounding-box diagonal. **held-out mean RMS** is the "
             "mean over held-out frames of the per-frame RMS distance; **worst-pose max** the "
             "largest distance in any held-out frame; **rest RMS** the RMS distance in the rest "
             "pose (no clip), where a rest-pose simplifier is at home. Models without a clip are "
             "compared in the "
             "rest pose only (said in their tables). *triangles* are as drawn (`compare`), *infl.* "
             "the largest number of influences on a vertex in the LOD.\n")
    L.append("**Time** columns: skinlod's three methods and meshoptimizer are timed in one process "
             "by `skinlod peer-time` (simplification only: no loading, pose sampling, measuring or "
             "saving; meshoptimizer fastest of 5 runs, single-threaded; skinlod on "
             "all cores), so their ratio is a like-for-like cost. "
             + ("meshoptimizer-rs is timed there too (fastest of 5, single-threaded), its call "
                "including the quality sampling the crate always does (best_of scores its two "
                "candidates with it). " if any(k.startswith("meshoptimizer-rs") for k in methods)
                else "")
             + "gltfpack's time is one CLI run "
             "(including ~0.1 s of node start-up and file I/O; the `-se` search runs are not "
             "counted), Blender's is the Decimate modifier alone (import and export not counted: "
             "export alone takes up to seconds on long clips); both are divided by the same "
             "meshoptimizer time for reference. The timed runs ran one at a time, with nothing "
             "else running.\n")
    # unavailable peers
    un = record.get("peers_unavailable") or {}
    fails = []
    for m in record["models"]:
        for row in m["rows"]:
            for k, rec in row["methods"].items():
                if rec.get("status") == "failed":
                    fails.append(f"{LABEL[k]} on {m['name']} at {row['ratio']:g}: {rec.get('reason')}")
                elif (rec.get("compare") or {}).get("status") == "failed":
                    fails.append(f"compare of {LABEL[k]} on {m['name']} at {row['ratio']:g}: "
                                 f"{rec['compare'].get('reason')}")
    L.append("## Peers that could not run\n")
    if not un and not fails and not record.get("skipped"):
        L.append("None: every method ran on every model and ratio.\n")
    for k, why in un.items():
        L.append(f"- **{LABEL[k]}**: {why}")
    for f in fails:
        L.append(f"- {f}")
    for s in record.get("skipped") or []:
        L.append(f"- skipped: {s}")
    plots = record.get("plots") or {}
    if not plots.get("ok"):
        L.append(f"- plots not drawn: {plots.get('reason')}")
    L.append("")
    # summary
    L.append("## Summary\n")
    L.append(summary(record))
    # plots
    if plots.get("ok"):
        L.append("## Plots\n")
        L.append("![headline](img/headline.png)\n")
        L.append("Held-out error against triangle count, one curve per method (log-log), all models:\n")
        L.append("![error vs triangles, all models](img/error_all.png)\n")
        L.append("![time relative to meshoptimizer](img/time.png)\n")
        L.append("One plot per model: " + ", ".join(
            f"[{m['name']}](img/error_{m['name']}.png)" for m in record["models"]) + ".\n")
    # per model
    L.append("## Per model\n")
    for m in record["models"]:
        st = m.get("stats") or {}
        c = frame_info(m)
        src = (f"built-in, resolution {m['resolution']:g}" if m["source"] == "built-in"
               else f"`{m['file']}`")
        L.append(f"### {m['name']}\n")
        desc = [src, f"{fmt_int(original_triangles(m))} triangles"]
        if st:
            desc.append(f"{st.get('primitives')} primitive(s) in {st.get('meshes')} mesh(es), "
                        f"{st.get('animations')} clip(s)")
        if c:
            if c.get("heldout"):
                desc.append(f"{c['heldout']['frames']} held-out frame(s)"
                            + (f" and {c['fit']['frames']} fit frame(s)" if c.get("fit") else "")
                            + f" from {len(c['clips'])} clip(s)")
            else:
                desc.append("**no animation: errors are in the rest pose only**")
        L.append("; ".join(desc) + ".")
        if c and c.get("notes"):
            for n in c["notes"]:
                L.append(f"- compare: {n}")
        if c and c.get("heldout") and c["heldout"]["frames"] <= 1:
            L.append("- a single held-out frame: this clip is effectively a still pose, so the "
                     "error is close to a rest-pose error")
        L.append("")
        for row in m["rows"]:
            L.append(model_table(m, row, methods))
    # caveats
    rs = any(k.startswith("meshoptimizer-rs") for k in methods)
    L.append(CAVEATS.replace("@MESHOPTIMIZER_RS@\n\n", MESHOPTIMIZER_RS_CAVEAT + "\n" if rs else ""))
    L.append(floors(record))
    return "\n".join(L) + "\n"


README_BEGIN = "<!-- results table: written by bench/report.py from docs/results.json; do not edit -->"
README_END = "<!-- end of results table -->"


def readme_table(record):
    """The README's results table: articulated against every other method at equal triangle
    counts over the animated models (the summary of docs/results.md, shortened)."""
    anim = [m["name"] for m in record["models"] if animated(m)]
    lines = [f"Held-out RMS of skinlod's articulated LODs divided by each other method's, at "
             f"equal triangle counts (geometric mean over the cells of the {len(anim)} animated "
             f"models x ratios {', '.join(f'{r:g}' for r in record['options']['ratios'])} where "
             f"the other method could be brought to articulated's count; below 1: articulated "
             f"is more accurate). From [`docs/results.md`](docs/results.md), "
             f"`{record['command'].strip()}` at git {record['versions'].get('git')}.\n",
             "| articulated vs | cells | geo. mean RMS ratio | articulated better | worst cell |",
             "|---|---:|---:|---:|---|"]
    for b in [k for k in record["methods"] if k != "articulated"]:
        eq = [c for c in comparisons(record, "articulated", b) if c["r"] is not None]
        if not eq:
            continue
        hi = max(eq, key=lambda c: c["r"])
        lines.append(f"| {LABEL[b]} | {len(eq)} | {gmean([c['r'] for c in eq]):.2f} | "
                     f"{sum(c['r'] < 1 for c in eq)}/{len(eq)} | {hi['model']} {hi['ratio']:g}: "
                     f"{hi['r']:.2f} |")
    return "\n".join(lines) + "\n"


def update_readme(record, readme):
    """Rewrites the block between README_BEGIN and README_END of `readme` with
    readme_table(record); returns whether the README has the markers."""
    if not os.path.isfile(readme):
        return False
    text = open(readme).read()
    i, j = text.find(README_BEGIN), text.find(README_END)
    if i < 0 or j < i:
        return False
    new = text[:i] + README_BEGIN + "\n" + readme_table(record) + text[j:]
    if new != text:
        with open(readme, "w") as f:
            f.write(new)
    return True


def floors(record):
    rows = []
    for m in record["models"]:
        tin = original_triangles(m)
        for row in m["rows"]:
            target = round(tin * row["ratio"]) if tin else None
            for k in record["methods"]:
                t = triangles_of(row["methods"].get(k))
                if t and target and t > 1.05 * target:
                    rows.append(f"| {m['name']} | {row['ratio']:g} | {LABEL[k]} | {fmt_int(target)} | "
                                f"{fmt_int(t)} | {t / target:.2f} |")
    if not rows:
        return "Every method reached every target within 5%.\n"
    return ("### Where a method stopped above the target (> 5%)\n\n"
            "Compare such a LOD with the others at the triangle count it reached (the curves in the "
            "plots), not at the nominal ratio.\n\n"
            "| model | ratio | method | target | reached | x target |\n|---|---:|---|---:|---:|---:|\n"
            + "\n".join(rows) + "\n")


# Said only when the run had meshoptimizer-rs (an older results.json does not).
MESHOPTIMIZER_RS_CAVEAT = """**meshoptimizer-rs's character mode** is meshoptimizer 1.3's attribute-aware simplifier (a newer
release than the meshopt crate's) with the skin weights as its attributes: one channel per bone,
so a collapse that moves a vertex's weights costs more. It never sees a pose; it is still
index-only (the LOD's vertices keep their original weights), and rigid meshes (one bone) are
simplified plainly. best_of guards the metric with a measurement, but one made in the bind pose
only, where the plain candidate is at home: it guarantees a bind-pose deviation no worse than
the plain candidate's, not a lower error in motion.
"""

CAVEATS = """## Caveats

**gltfpack stops at its error limit, not at the ratio.** With its default `-se 0.01` it leaves
many files far above the target; with `-se 1` it prunes whole disconnected components (whole
meshes, morph-target heads). `gltfpack.sh` therefore tries `-se` 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1
and keeps the first value that reaches 1.05 x target without losing a primitive or a mesh node
and keeping at least half of the (skinned) target; if none does it keeps the smallest acceptable
result ("target not reached" in the tables; the chosen `-se` is in the notes). gltfpack also
quantizes skin weights to 1/255 (UNORM8) and rotation keys to SNORM16 even with `-noq`, welds
identical vertices, merges primitives that share material, skin and attributes, and turns
constant tracks into single keys (Ely's 2-frame clip gets duration 0). Its time is a whole CLI run.

**Blender changes the bind pose.** The exported joints' rest TRS is the armature rest, which is
the *bind* pose: where the file's node rest pose differs from its bind pose, the rest pose moves
(BrainStem: a global 90 degree turn, 85% of the diagonal; RobotExpressive: per-joint changes), and
joints that a clip does not key deform differently during that clip (RobotExpressive's fingers:
60-110% of the hands' diagonal). Everywhere else the clips match to 0.0005%. That is part of what
`compare` measures for Blender's LODs: on RobotExpressive its error is not only simplification
error. Blender also cannot decimate meshes with shape keys (RobotExpressive's 3 heads stay at
full resolution), drops degenerate triangles on import, merges skins, can leave more than 4
influences after the collapse (the exporter keeps the top 4 and renormalizes), and counts its
ratio per object in Blender faces (almost exact). Its time here is the modifier alone.

**meshoptimizer (index-only)** keeps a subset of the original vertices with their original
weights, on the rest pose. It runs here in-process (the Rust crate's bundled meshoptimizer, an
older release than gltfpack's), once as the plain simplifier (no option: the in-run speed
baseline) and once with `Regularize`, which gltfpack turns on for every skinned or morphed mesh:
it keeps triangles evenly sized, and evenly sized triangles deform much better (compare the two
rows: the rest-pose error is similar, the held-out error is not). Vertices on attribute seams
and borders are locked, so on meshes cut into many pieces (RobotExpressive's small rigid parts,
KayKit's 8 body parts) it stops above the target (see the table below).

@MESHOPTIMIZER_RS@

**skinlod's own floors.** skinlod never merges triangle groups (glTF primitives / materials),
moves border vertices only along their border, lets collapses cross UV and normal seams only at
the price of the texture that slides (`--seams price`, the default; `--seams keep` moves seam
vertices only along their seam), and refuses collapses that tear a UV island open, flip a
triangle in any fit pose or break the mesh's manifoldness. Where those rules hold vertices (a
closed surface of a few dozen vertices, like Fox at 0.05) it can stop above the target too; it
also keeps every influence it optimises within the limit of 4, while meshoptimizer and gltfpack
carry the original influences unchanged. Articulated's LODs get its final refit of the rest
positions to the original surface in the fit poses (`--refit on`, the default; a rigid mesh's in
the bind pose).

**The frames.** The built-in models are written as .glb with two clips (`fit`, `heldout`, the
models' own pose sets), and `simplify` samples 30 frames per clip from both, so the held-out
frames here are interpolated between the models' poses and are not the demo's held-out poses
(the README's table uses those). For files whose clips give too few distinct poses (Ely, and
KayKit without clips) `simplify` fits poses generated from the skeleton, which `compare` does not
measure: their numbers are rest-pose (or single-frame) numbers, where pose-aware fitting has
little to gain. Morph targets are not applied by `compare`.
"""


if __name__ == "__main__":
    src = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(os.path.dirname(
        os.path.abspath(__file__))), "docs", "results.json")
    dst = sys.argv[2] if len(sys.argv) > 2 else os.path.join(os.path.dirname(src), "results.md")
    with open(src) as f:
        rec = json.load(f)
    with open(dst, "w") as f:
        f.write(render(rec, os.path.dirname(dst)))
    print(dst)
    # The README's table comes from the docs' own results, not from a copy of a --out elsewhere.
    readme = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "README.md")
    docs = os.path.join(os.path.dirname(readme), "docs")
    if os.path.abspath(os.path.dirname(dst)) == docs and update_readme(rec, readme):
        print(readme)
