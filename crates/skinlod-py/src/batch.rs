//! The private half of `skinlod.batch` (python/skinlod/batch.py): thin wrappers of
//! [`skinlod_gltf::batch`], so that the Python driver, its local worker processes and its
//! Ray tasks plan, run, write and word everything exactly as `skinlod batch` does (same
//! manifest lines, same bytes, same messages).
//!
//! Structured values cross as the library's serde JSON (an [`Input`], a [`BatchOptions`],
//! a [`ManifestLine`]): the driver never builds or edits them itself, it only reads a
//! line's `status` and `error`. Files cross as `(relative path, bytes)` pairs, so that a
//! worker needs neither the source nor the output folder (a Ray node without shared disk).

use super::{gltf_error, value_error};
use pyo3::exceptions::PyOSError;
use pyo3::prelude::*;
use pyo3::types::PyBytes;
use skinlod_gltf::batch::{self, BatchOptions, Input, ManifestLine, Planned};
use std::path::PathBuf;

/// The allocator of the module's Rust heap: the system's, counted, so that
/// `_set_heap_limit` (a batch's `max_memory`) can stop a worker that outgrows its limit
/// with exit code 86, as the CLI's workers do. Python's own objects are not counted.
#[global_allocator]
static ALLOCATOR: batch::heap::Counting = batch::heap::Counting;

fn os_error(e: impl std::fmt::Display) -> PyErr {
    PyOSError::new_err(e.to_string())
}

fn input_of(json: &str) -> PyResult<Input> {
    serde_json::from_str(json).map_err(|e| value_error(format!("batch input: {e}")))
}

fn options_of(json: &str) -> PyResult<BatchOptions> {
    serde_json::from_str(json).map_err(|e| value_error(format!("batch options: {e}")))
}

fn line_of(json: &str) -> PyResult<ManifestLine> {
    serde_json::from_str(json).map_err(|e| value_error(format!("manifest line: {e}")))
}

fn to_json(value: &impl serde::Serialize) -> PyResult<String> {
    serde_json::to_string(value).map_err(value_error)
}

/// Files as they cross to Python: `[(relative path, bytes)]`.
type PyFiles = Vec<(String, Py<PyBytes>)>;

fn owned_files(files: &[(String, Bound<'_, PyBytes>)]) -> Vec<(String, Vec<u8>)> {
    files
        .iter()
        .map(|(rel, b)| (rel.clone(), b.as_bytes().to_vec()))
        .collect()
}

fn py_files(py: Python<'_>, files: Vec<(String, Vec<u8>)>) -> PyFiles {
    files
        .into_iter()
        .map(|(rel, b)| (rel, PyBytes::new(py, &b).unbind()))
        .collect()
}

/// `BatchOptions` from a JSON object of flag names (the missing ones at their defaults),
/// checked, back as the library's complete JSON: a bad name or value raises `ValueError`
/// before any file is read.
#[pyfunction]
fn _batch_options(json: &str) -> PyResult<String> {
    let options = options_of(json)?;
    options.check().map_err(value_error)?;
    to_json(&options)
}

/// Plans a batch of `src` into `out` (created if missing) under `options_json`: per input
/// in path order, `("run", input_json)`, `("skip", line_json)` (an earlier run's line still
/// holds) or `("clash", line_json)` (a failed line: its outputs are another input's).
/// Bad options raise `ValueError`; a source that is no folder, an output folder that
/// cannot be made or is the source, an unreadable input raise `OSError`.
#[pyfunction]
fn _plan(
    py: Python<'_>,
    src: PathBuf,
    out: PathBuf,
    options_json: &str,
) -> PyResult<Vec<(&'static str, String)>> {
    let options = options_of(options_json)?;
    options.check().map_err(value_error)?;
    let planned = py
        .detach(|| batch::prepare(&src, &out, &options))
        .map_err(os_error)?;
    planned
        .iter()
        .map(|p| match p {
            Planned::Run(input) => Ok(("run", to_json(input)?)),
            Planned::Skip(line) => Ok(("skip", to_json(line)?)),
            Planned::Clash(line) => Ok(("clash", to_json(line)?)),
        })
        .collect()
}

/// The input `input_json` (under `src`) and its external files as `[(rel, bytes)]`: what
/// a worker without the source folder needs. `OSError` when one cannot be read.
#[pyfunction]
fn _files_of(py: Python<'_>, src: PathBuf, input_json: &str) -> PyResult<PyFiles> {
    let input = input_of(input_json)?;
    let files = py
        .detach(|| batch::files_of(&src, &input))
        .map_err(os_error)?;
    Ok(py_files(py, files))
}

/// Runs one input in a private temporary folder from `files` (`_files_of`), without the
/// GIL: `(line_json, [(rel, bytes)])`, the manifest line (status ok, or failed with the
/// message `skinlod simplify` prints, paths shown under `src_display`) and the outputs,
/// paths relative to the output folder. Raises only when the temporary folder fails.
#[pyfunction]
fn _run_detached(
    py: Python<'_>,
    files: Vec<(String, Bound<'_, PyBytes>)>,
    input_json: &str,
    options_json: &str,
    src_display: PathBuf,
) -> PyResult<(String, PyFiles)> {
    let input = input_of(input_json)?;
    let options = options_of(options_json)?;
    let files = owned_files(&files);
    let (line, outputs) = py
        .detach(|| batch::run_detached(&files, &input, &options, &src_display))
        .map_err(os_error)?;
    drop(files);
    Ok((to_json(&line)?, py_files(py, outputs)))
}

/// Writes `files` (`[(rel, bytes)]`, paths relative to `out`) all or nothing, each
/// through a temporary file: the driver's half of a worker's outputs.
#[pyfunction]
fn _write_outputs(
    py: Python<'_>,
    out: PathBuf,
    files: Vec<(String, Bound<'_, PyBytes>)>,
) -> PyResult<()> {
    let files = owned_files(&files);
    py.detach(|| batch::write_outputs(&out, &files))
        .map_err(gltf_error)
}

/// Appends `line_json` to `out`'s manifest and flushes it (a killed run resumes from it).
#[pyfunction]
fn _append_line(out: PathBuf, line_json: &str) -> PyResult<()> {
    let line = line_of(line_json)?;
    batch::append_line(&out, &line).map_err(|e| {
        os_error(format!(
            "cannot write {}: {e}",
            out.join(batch::MANIFEST).display()
        ))
    })
}

/// Ends a batch: `out`'s manifest replaced by exactly `lines_json` (one per input, in
/// input order), then report.md and report.svg.
#[pyfunction]
fn _finish(out: PathBuf, lines_json: Vec<String>) -> PyResult<()> {
    let lines = lines_json
        .iter()
        .map(|l| line_of(l))
        .collect::<PyResult<Vec<_>>>()?;
    batch::write_manifest(&out, &lines).map_err(gltf_error)?;
    batch::write_report(&out, &lines).map_err(gltf_error)
}

/// The failed manifest line of `input_json` under `options_json`, with `message`: what the
/// driver records when a worker gave no line (a limit, a crash, an unwritable output).
#[pyfunction]
fn _failed_line(
    input_json: &str,
    options_json: &str,
    message: String,
    seconds: f64,
) -> PyResult<String> {
    let line = ManifestLine::failed(
        &input_of(input_json)?,
        &options_of(options_json)?,
        message,
        seconds,
    );
    to_json(&line)
}

/// The message of a file stopped after `seconds`, the batch's time limit (the CLI's words).
#[pyfunction]
fn _timeout_message(src: PathBuf, input_json: &str, seconds: f64) -> PyResult<String> {
    Ok(batch::timeout_message(
        &src,
        &input_of(input_json)?,
        seconds,
    ))
}

/// The message of a file whose worker went over the heap limit of `bytes` (the CLI's words).
#[pyfunction]
fn _memory_message(src: PathBuf, input_json: &str, bytes: u64) -> PyResult<String> {
    Ok(batch::memory_message(&src, &input_of(input_json)?, bytes))
}

/// The message of a file whose worker died without a result, `how` (the CLI's words).
#[pyfunction]
fn _crash_message(src: PathBuf, input_json: &str, how: &str) -> PyResult<String> {
    Ok(batch::crash_message(&src, &input_of(input_json)?, how))
}

/// Caps this process's Rust heap at `bytes`: past it the process ends at once with exit
/// code `_OVER_MEMORY_EXIT` (86). For a batch worker process only.
#[pyfunction]
fn _set_heap_limit(bytes: usize) {
    batch::heap::set_heap_limit(bytes);
}

/// Adds the private batch functions and `_OVER_MEMORY_EXIT` to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(_batch_options, m)?)?;
    m.add_function(wrap_pyfunction!(_plan, m)?)?;
    m.add_function(wrap_pyfunction!(_files_of, m)?)?;
    m.add_function(wrap_pyfunction!(_run_detached, m)?)?;
    m.add_function(wrap_pyfunction!(_write_outputs, m)?)?;
    m.add_function(wrap_pyfunction!(_append_line, m)?)?;
    m.add_function(wrap_pyfunction!(_finish, m)?)?;
    m.add_function(wrap_pyfunction!(_failed_line, m)?)?;
    m.add_function(wrap_pyfunction!(_timeout_message, m)?)?;
    m.add_function(wrap_pyfunction!(_memory_message, m)?)?;
    m.add_function(wrap_pyfunction!(_crash_message, m)?)?;
    m.add_function(wrap_pyfunction!(_set_heap_limit, m)?)?;
    m.add("_OVER_MEMORY_EXIT", batch::heap::OVER_MEMORY_EXIT)?;
    Ok(())
}
