#!/usr/bin/env python3
"""Plots of docs/results.json (matplotlib; run by bench/run.py with bench/.peers/venv-plot).

    bench/.peers/venv-plot/bin/python bench/plot.py docs/results.json docs/img

Writes into the image folder:
  error_<model>.png  held-out mean RMS (% of the diagonal) against triangles, one curve per method
  error_all.png      the same for every model, one panel each
  time.png           time per method as a multiple of meshoptimizer, per model
  headline.png       (a) error relative to skinlod static, geometric mean over the animated
                     models, per ratio; (b) per model, best peer's error / articulated's error
Prints the matplotlib version on its last line.
"""
import json
import math
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib import ticker  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import report  # noqa: E402

STYLE = {
    "articulated": dict(color="#d62728", marker="o", lw=2.4, ls="-"),
    "mohr": dict(color="#ff7f0e", marker="s", lw=1.6, ls="-"),
    "static": dict(color="#8c564b", marker="^", lw=1.6, ls="--"),
    "meshoptimizer": dict(color="#1f77b4", marker="D", lw=1.6, ls=":"),
    "meshoptimizer-regularize": dict(color="#9467bd", marker="d", lw=1.6, ls=":"),
    "meshoptimizer-rs-character": dict(color="#e377c2", marker="X", lw=1.6, ls=":"),
    "meshoptimizer-rs-best-of": dict(color="#bcbd22", marker="x", lw=1.6, ls=":"),
    "gltfpack": dict(color="#17becf", marker="v", lw=1.6, ls="-."),
    "blender": dict(color="#2ca02c", marker="P", lw=1.6, ls=(0, (5, 2, 1, 2))),
}


def plain_log(ax, which="both"):
    """Log axes labelled 0.01, 0.02, 0.05, ... instead of 10^-2, 2x10^-2."""
    axes = {"x": [ax.xaxis], "y": [ax.yaxis], "both": [ax.xaxis, ax.yaxis]}[which]
    for a in axes:
        a.set_major_locator(ticker.LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
        a.set_major_formatter(ticker.FuncFormatter(lambda v, _: f"{v:g}"))
        a.set_minor_locator(ticker.LogLocator(base=10, subs=tuple(range(1, 10))))
        a.set_minor_formatter(ticker.NullFormatter())


def curve(model, method):
    pts = []
    for row in model["rows"]:
        rec = row["methods"].get(method)
        e, t = report.error_of(rec), report.triangles_of(rec)
        if e and e[0] and t and math.isfinite(e[0]):
            pts.append((t, 100 * e[0]))
    return sorted(pts)


def error_axes(ax, model, methods, legend=True, small=False):
    kind = "held-out"
    c = report.frame_info(model)
    if c and not c.get("heldout"):
        kind = "rest pose"
    for k in methods:
        pts = curve(model, k)
        if not pts:
            continue
        st = dict(STYLE[k])
        if small:
            st["lw"] = st["lw"] * 0.7
        ax.plot([p[0] for p in pts], [p[1] for p in pts], label=report.LABEL[k],
                markersize=4 if small else 6, **st)
    ax.set_xscale("log")
    ax.set_yscale("log")
    plain_log(ax)
    ax.tick_params(labelsize=7 if small else 9)
    ax.grid(True, which="both", alpha=0.25)
    tin = report.original_triangles(model)
    title = f"{model['name']} ({tin:,} tris)" if tin else model["name"]
    if kind != "held-out":
        title += ", rest pose only"
    elif c and c["heldout"]["frames"] <= 1:
        title += ", 1 frame"
    ax.set_title(title, fontsize=9 if small else 11)
    if not small:
        ax.set_xlabel("triangles in the LOD")
        ax.set_ylabel(f"{kind} mean RMS distance, % of diagonal")
    if legend:
        ax.legend(fontsize=8)


def main():
    src, img = sys.argv[1], sys.argv[2]
    with open(src) as f:
        rec = json.load(f)
    os.makedirs(img, exist_ok=True)
    methods = rec["methods"]
    models = rec["models"]

    for m in models:
        fig, ax = plt.subplots(figsize=(6.4, 4.6))
        error_axes(ax, m, methods)
        fig.tight_layout()
        fig.savefig(os.path.join(img, f"error_{m['name']}.png"), dpi=110)
        plt.close(fig)

    n = len(models)
    cols = min(4, n)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.6 * cols, 3.0 * rows), squeeze=False)
    for i, m in enumerate(models):
        error_axes(axes[i // cols][i % cols], m, methods, legend=False, small=True)
    for j in range(n, rows * cols):
        axes[j // cols][j % cols].axis("off")
    handles, labels = axes[0][0].get_legend_handles_labels()
    # As many legend columns as the width takes (about 2.3 inches a label), and room below
    # the panels for its rows and the axis label, in inches: the figure's height varies.
    fig_w, fig_h = fig.get_size_inches()
    ncol = max(1, min(len(labels), int(fig_w // 2.3)))
    legend_h = 0.2 * math.ceil(len(labels) / ncol) + 0.12
    fig.legend(handles, labels, loc="lower center", ncol=ncol, fontsize=9)
    fig.supxlabel("triangles in the LOD (log)", y=legend_h / fig_h, fontsize=10)
    fig.supylabel("held-out mean RMS, % of diagonal (log)", fontsize=10)
    fig.tight_layout(rect=(0, legend_h / fig_h, 1, 1))
    fig.savefig(os.path.join(img, "error_all.png"), dpi=100)
    plt.close(fig)

    # time: geometric mean over ratios of the ratio to meshoptimizer
    timed = [k for k in methods if k != "meshoptimizer"]
    tmodels = [m for m in models if (report.original_triangles(m) or 0) >= report.TIME_MIN_TRIANGLES]
    nt = len(tmodels)
    fig, ax = plt.subplots(figsize=(max(8, 0.9 * nt + 3.5), 4.6))
    width = 0.8 / len(timed)
    for j, k in enumerate(timed):
        xs, ys = [], []
        for i, m in enumerate(tmodels):
            g = report.gmean([report.time_of(row, k)[1] for row in m["rows"]])
            if g:
                xs.append(i + (j - (len(timed) - 1) / 2) * width)
                ys.append(g)
        ax.bar(xs, ys, width, label=report.LABEL[k], color=STYLE[k]["color"])
    ax.axhline(1.0, color=STYLE["meshoptimizer"]["color"], lw=1, ls=":", label="meshoptimizer = 1")
    ax.set_yscale("log")
    plain_log(ax, "y")
    ax.set_xticks(range(nt))
    ax.set_xticklabels([m["name"] for m in tmodels], rotation=30, ha="right", fontsize=9)
    ax.set_ylabel("time / meshoptimizer's (log)")
    ax.set_title("Time per method relative to meshoptimizer on the same mesh\n"
                 f"(geometric mean over ratios; models of {report.TIME_MIN_TRIANGLES:,}+ triangles; "
                 "gltfpack: whole CLI run; Blender: modifier only)",
                 fontsize=10)
    ax.grid(True, axis="y", which="both", alpha=0.25)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    fig.savefig(os.path.join(img, "time.png"), dpi=110)
    plt.close(fig)

    # headline
    ratios = rec["options"]["ratios"]
    anim = [m for m in models if report.animated(m)]
    fig, (a, b) = plt.subplots(1, 2, figsize=(13, 5.4), gridspec_kw={"width_ratios": [1, 1.6]})
    for k in methods:
        ys = []
        for r in ratios:
            vals = []
            for m in anim:
                row = next(x for x in m["rows"] if x["ratio"] == r)
                # equal counts only: every method at articulated's triangle count
                ta = report.triangles_of(row["methods"].get("articulated"))
                if not ta:
                    continue
                e = report.error_of(report.at_count(row, k, ta))
                s = report.error_of(report.at_count(row, "static", ta))
                if e and s and e[0] and s[0]:
                    vals.append(e[0] / s[0])
            ys.append(report.gmean(vals))
        pts = [(r, y) for r, y in zip(ratios, ys) if y]
        if pts:
            a.plot([p[0] for p in pts], [p[1] for p in pts], label=report.LABEL[k], **STYLE[k])
    a.set_xscale("log")
    a.set_yscale("log")
    plain_log(a, "y")
    a.set_xticks(ratios)
    a.set_xticklabels([f"{r:g}" for r in ratios])
    a.xaxis.set_minor_formatter(ticker.NullFormatter())
    a.invert_xaxis()
    a.set_xlabel("ratio of triangles kept")
    a.set_ylabel("held-out mean RMS / skinlod static's (geo. mean)")
    a.set_title(f"(a) error relative to skinlod static, over the {len(anim)} animated models\n"
                "(every method at articulated's triangle count)", fontsize=10)
    a.grid(True, which="both", alpha=0.25)
    a.legend(fontsize=7.5, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=3)
    peers = [k for k in methods if k in report.PEER_METHODS]
    width = 0.8 / max(1, len(ratios))
    cmap = plt.get_cmap("viridis")
    for j, r in enumerate(ratios):
        xs, ys = [], []
        for i, m in enumerate(anim):
            row = next(x for x in m["rows"] if x["ratio"] == r)
            ea = report.error_of(row["methods"].get("articulated"))
            ta = report.triangles_of(row["methods"].get("articulated"))
            ep = []
            for k in peers:  # equal counts only: peers at articulated's triangle count
                e = report.error_of(report.at_count(row, k, ta)) if ta else None
                if e and e[0]:
                    ep.append(e[0])
            if ea and ea[0] and ep:
                xs.append(i + (j - (len(ratios) - 1) / 2) * width)
                ys.append(min(ep) / ea[0])
        b.bar(xs, ys, width, label=f"ratio {r:g}", color=cmap(0.15 + 0.7 * j / max(1, len(ratios) - 1)))
    b.axhline(1.0, color="k", lw=1)
    b.set_yscale("log")
    plain_log(b, "y")
    b.set_xticks(range(len(anim)))
    b.set_xticklabels([m["name"] for m in anim], rotation=30, ha="right", fontsize=9)
    b.set_ylabel("best peer's error / articulated's (log)")
    b.text(0.01, 0.98, "no bar: no peer could be brought to articulated's triangle count",
           transform=b.transAxes, fontsize=7.5, color="0.35", va="top")
    b.set_title("(b) how many times more accurate articulated is than the best rest-pose tool\n"
                "(meshoptimizer(-rs) variants, gltfpack, Blender at its triangle count; > 1: articulated wins)",
                fontsize=10)
    b.grid(True, axis="y", which="both", alpha=0.25)
    b.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(img, "headline.png"), dpi=110)
    plt.close(fig)
    print(f"matplotlib {matplotlib.__version__}")


if __name__ == "__main__":
    main()
