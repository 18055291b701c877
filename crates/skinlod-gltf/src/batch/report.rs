//! `report.md` and `report.svg`: a batch's results for a person, beside the manifest.

use super::{ManifestLine, Status};
use std::fmt::Write;
use std::path::Path;

/// The report's file name inside the output folder.
pub const REPORT: &str = "report.md";
/// The plot's file name inside the output folder (error against triangles, every level of
/// every file).
pub const REPORT_PLOT: &str = "report.svg";

/// One level's `(triangles, held-out RMS %)`, or the fit RMS when nothing was held out.
fn points(lines: &[ManifestLine]) -> Vec<(usize, f64, f64)> {
    let mut p = Vec::new();
    for l in lines {
        for (level, o) in l.outputs.iter().enumerate() {
            if let Some(e) = o.heldout.or(o.fit) {
                p.push((level, o.triangles as f64, e.rms * 100.0));
            }
        }
    }
    p
}

fn pct(e: Option<crate::ErrorPair>) -> String {
    e.map_or("-".into(), |e| format!("{:.3}", e.rms * 100.0))
}

/// Writes `report.md` (counts, a table of every file's levels with triangles and held-out
/// RMS, the failures with their messages) and `report.svg` into `out`, atomically.
pub fn write_report(out: &Path, lines: &[ManifestLine]) -> Result<(), crate::GltfError> {
    let count = |s: Status| lines.iter().filter(|l| l.status == s).count();
    let levels = lines.iter().map(|l| l.outputs.len()).max().unwrap_or(0);
    let mut md = String::new();
    let _ = writeln!(md, "# skinlod batch report\n");
    let _ = writeln!(
        md,
        "{} files: {} simplified, {} skipped, {} failed (skipped: unchanged since a finished run, outputs intact). skinlod {}.\n",
        lines.len(),
        count(Status::Ok),
        count(Status::Skipped),
        count(Status::Failed),
        crate::VERSION
    );
    if let Some(first) = lines.first() {
        let _ = writeln!(
            md,
            "Options: `{}`\n",
            serde_json::to_string(&first.options).unwrap_or_default()
        );
    }
    let _ = writeln!(
        md,
        "Errors are RMS surface distances in % of the posed original's bounding-box diagonal, at held-out poses (frames of the file's clips the simplifier never saw; the fit poses where none were held out).\n"
    );
    if levels > 0 {
        let _ = writeln!(md, "![held-out error against triangles]({REPORT_PLOT})\n");
    }
    let mut header = "| input | status | triangles |".to_string();
    let mut rule = "|---|---|---:|".to_string();
    for i in 1..=levels {
        let _ = write!(header, " LOD{i} triangles | LOD{i} RMS % |");
        rule.push_str("---:|---:|");
    }
    header.push_str(" seconds |");
    rule.push_str("---:|");
    let _ = writeln!(md, "{header}\n{rule}");
    for l in lines {
        let mut row = format!(
            "| {} | {} | {} |",
            l.input.replace('|', "\\|"),
            match l.status {
                Status::Ok => "ok",
                Status::Failed => "**failed**",
                Status::Skipped => "skipped",
            },
            l.triangles_in.map_or("-".into(), |t| t.to_string())
        );
        for i in 0..levels {
            match l.outputs.get(i) {
                Some(o) => {
                    let _ = write!(row, " {} | {} |", o.triangles, pct(o.heldout.or(o.fit)));
                }
                None => row.push_str(" - | - |"),
            }
        }
        let _ = write!(row, " {:.1} |", l.seconds);
        let _ = writeln!(md, "{row}");
    }
    let failed: Vec<_> = lines
        .iter()
        .filter(|l| l.status == Status::Failed)
        .collect();
    if !failed.is_empty() {
        let _ = writeln!(md, "\n## Failures\n");
        for l in failed {
            let _ = writeln!(
                md,
                "- `{}`: {}",
                l.input,
                l.error.as_deref().unwrap_or("").replace('\n', " ")
            );
        }
    }
    crate::write_atomic(out.join(REPORT_PLOT), plot(lines).as_bytes())?;
    crate::write_atomic(out.join(REPORT), md.as_bytes())
}

const COLOURS: [&str; 6] = [
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b",
];

/// A log-log scatter of held-out RMS (%) against triangles, one colour per level.
fn plot(lines: &[ManifestLine]) -> String {
    let pts = points(lines);
    let (w, h, left, right, top, bottom) = (640.0, 420.0, 70.0, 20.0, 30.0, 50.0);
    let range = |v: &mut dyn Iterator<Item = f64>| {
        let (lo, hi) = v.fold((f64::MAX, f64::MIN), |(a, b), x| (a.min(x), b.max(x)));
        if lo > hi {
            (0.0, 1.0)
        } else {
            (
                lo.log10().floor(),
                hi.log10().ceil().max(lo.log10().floor() + 1.0),
            )
        }
    };
    let (x0, x1) = range(&mut pts.iter().map(|p| p.1.max(1.0)));
    let (y0, y1) = range(&mut pts.iter().map(|p| p.2.max(1e-6)));
    let sx = |x: f64| left + (x.max(1.0).log10() - x0) / (x1 - x0) * (w - left - right);
    let sy = |y: f64| h - bottom - (y.max(1e-6).log10() - y0) / (y1 - y0) * (h - top - bottom);
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(s, r#"<rect width="{w}" height="{h}" fill="white"/>"#);
    let _ = writeln!(
        s,
        r#"<text x="{}" y="18" text-anchor="middle">held-out RMS error against triangles, every file and level</text>"#,
        w / 2.0
    );
    for e in x0 as i32..=x1 as i32 {
        let x = sx(10f64.powi(e));
        let _ = writeln!(
            s,
            r##"<line x1="{x:.1}" y1="{top}" x2="{x:.1}" y2="{}" stroke="#ddd"/><text x="{x:.1}" y="{}" text-anchor="middle">1e{e}</text>"##,
            h - bottom,
            h - bottom + 16.0
        );
    }
    for e in y0 as i32..=y1 as i32 {
        let y = sy(10f64.powi(e));
        let _ = writeln!(
            s,
            r##"<line x1="{left}" y1="{y:.1}" x2="{}" y2="{y:.1}" stroke="#ddd"/><text x="{}" y="{:.1}" text-anchor="end">1e{e}</text>"##,
            w - right,
            left - 6.0,
            y + 4.0
        );
    }
    let _ = writeln!(
        s,
        r#"<text x="{}" y="{}" text-anchor="middle">triangles</text><text transform="translate(16 {}) rotate(-90)" text-anchor="middle">RMS, % of diagonal</text>"#,
        (left + w - right) / 2.0,
        h - 10.0,
        (top + h - bottom) / 2.0
    );
    for (level, t, e) in &pts {
        let _ = writeln!(
            s,
            r#"<circle cx="{:.1}" cy="{:.1}" r="3.5" fill="{}" fill-opacity="0.8"/>"#,
            sx(*t),
            sy(*e),
            COLOURS[level % COLOURS.len()]
        );
    }
    let levels = pts.iter().map(|p| p.0 + 1).max().unwrap_or(0);
    for l in 0..levels {
        let y = top + 10.0 + 16.0 * l as f64;
        let _ = writeln!(
            s,
            r#"<circle cx="{:.1}" cy="{y:.1}" r="4" fill="{}"/><text x="{:.1}" y="{:.1}">LOD{}</text>"#,
            w - right - 60.0,
            COLOURS[l % COLOURS.len()],
            w - right - 50.0,
            y + 4.0,
            l + 1
        );
    }
    s.push_str("</svg>\n");
    s
}
