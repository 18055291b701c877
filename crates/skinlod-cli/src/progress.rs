//! Progress bars for long steps (hidden with `--quiet` or when stderr is not a terminal).

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// Positions of a bar run from 0 to this.
pub const SCALE: u64 = 1000;

/// A bar of `len` positions drawn with `template`, hidden when `quiet`.
fn styled(quiet: bool, len: u64, template: &str) -> ProgressBar {
    let bar = ProgressBar::new(len);
    if quiet {
        bar.set_draw_target(ProgressDrawTarget::hidden());
    }
    bar.set_style(
        ProgressStyle::with_template(template)
            .expect("valid template")
            .progress_chars("=> "),
    );
    bar
}

/// A bar labelled `label`, hidden when `quiet`.
pub fn bar(quiet: bool, label: &str) -> ProgressBar {
    let bar = styled(
        quiet,
        SCALE,
        "{msg:>32} [{bar:40}] {percent:>3}% {elapsed_precise}",
    );
    bar.set_message(label.to_string());
    bar
}

/// Bar position for a simplification from `first` to `last` triangles now at `live`.
pub fn fraction(first: usize, last: usize, live: usize) -> u64 {
    let span = first.saturating_sub(last).max(1) as f64;
    let done = first.saturating_sub(live) as f64;
    ((done / span).clamp(0.0, 1.0) * SCALE as f64) as u64
}

/// A bar over the `files` of a batch (`3/12 files`), hidden when `quiet`.
pub fn files_bar(quiet: bool, files: u64) -> ProgressBar {
    styled(
        quiet,
        files,
        "batch [{bar:40}] {pos}/{len} files {elapsed_precise}",
    )
}
