//! The files of a batch: every .glb and .gltf under a folder, with what identifies them.

use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};

/// One input of a batch, found by [`find_inputs`].
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Input {
    /// Path relative to the batch's source folder, with `/` between components: the
    /// `input` of its manifest line and the place of its outputs under the output folder.
    pub rel: String,
    /// Size of the file itself.
    pub bytes: u64,
    /// sha256 of the file itself, in hex (what `sha256sum` prints).
    pub sha256: String,
    /// For a .gltf, the external buffers and images it names that exist inside its folder
    /// (paths relative to the source folder): what a remote worker needs beside it.
    pub resources: Vec<String>,
    /// For a .gltf with external files, sha256 over their names and contents, so that a
    /// changed .bin or texture makes a re-run redo the file; `None` for a self-contained one.
    pub resources_sha256: Option<String>,
}

/// sha256 of `bytes` in lower-case hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

fn is_model(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("glb") || e.eq_ignore_ascii_case("gltf"))
}

/// Every .glb and .gltf under `src` (recursively, in path order, hidden files and folders
/// skipped, symbolic links to folders not followed so that a loop cannot trap the walk),
/// except under `exclude` (the output folder when it lies inside the source). Reads each
/// to hash it; `allow_outside` is the batch's `allow_outside_paths`, for the resources of
/// a .gltf.
pub fn find_inputs(
    src: &Path,
    exclude: Option<&Path>,
    allow_outside: bool,
) -> Result<Vec<Input>, String> {
    if !src.is_dir() {
        return Err(format!("{}: not a folder", src.display()));
    }
    let exclude = exclude.and_then(|p| std::fs::canonicalize(p).ok());
    let mut files = Vec::new();
    walk(src, Path::new(""), exclude.as_deref(), &mut files)?;
    files.sort();
    files
        .into_iter()
        .map(|rel| identify(src, &rel, allow_outside))
        .collect()
}

fn walk(
    root: &Path,
    rel: &Path,
    exclude: Option<&Path>,
    out: &mut Vec<PathBuf>,
) -> Result<(), String> {
    let dir = root.join(rel);
    if let (Some(ex), Ok(canonical)) = (exclude, std::fs::canonicalize(&dir)) {
        if canonical == ex {
            return Ok(());
        }
    }
    let entries =
        std::fs::read_dir(&dir).map_err(|e| format!("cannot list {}: {e}", dir.display()))?;
    for entry in entries {
        let entry = entry.map_err(|e| format!("cannot list {}: {e}", dir.display()))?;
        let name = entry.file_name();
        if name.to_string_lossy().starts_with('.') {
            continue;
        }
        let child = rel.join(&name);
        let kind = entry
            .file_type()
            .map_err(|e| format!("cannot read {}: {e}", dir.join(&name).display()))?;
        if kind.is_dir() {
            walk(root, &child, exclude, out)?;
        } else if is_model(&child) && root.join(&child).is_file() {
            out.push(child);
        }
    }
    Ok(())
}

fn identify(src: &Path, rel: &Path, allow_outside: bool) -> Result<Input, String> {
    let path = src.join(rel);
    let bytes = std::fs::read(&path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let resources = resources_of(src, rel, &bytes, allow_outside);
    let resources_sha256 = (!resources.is_empty()).then(|| {
        let mut h = Sha256::new();
        for r in &resources {
            let content = std::fs::read(src.join(r)).unwrap_or_default();
            h.update(r.as_bytes());
            h.update([0]);
            h.update(sha256_hex(&content).as_bytes());
            h.update(b"\n");
        }
        h.finalize().iter().map(|b| format!("{b:02x}")).collect()
    });
    Ok(Input {
        rel: slashed(rel),
        bytes: bytes.len() as u64,
        sha256: sha256_hex(&bytes),
        resources,
        resources_sha256,
    })
}

/// `rel` with `/` separators, as manifests and remote workers name files.
pub(crate) fn slashed(rel: &Path) -> String {
    rel.components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect::<Vec<_>>()
        .join("/")
}

/// The external buffers and images a .gltf names that exist inside the source folder, in
/// document order without repeats. A URI that cannot be resolved or leaves the folder is
/// left out: loading the file reports it, with the file's name, as `simplify` would.
fn resources_of(src: &Path, rel: &Path, bytes: &[u8], allow_outside: bool) -> Vec<String> {
    let is_gltf = rel
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("gltf"));
    let Some(json) = is_gltf
        .then(|| serde_json::from_slice::<serde_json::Value>(bytes).ok())
        .flatten()
    else {
        return Vec::new();
    };
    let Ok(root) = std::fs::canonicalize(src) else {
        return Vec::new();
    };
    let dir = src.join(rel.parent().unwrap_or(Path::new("")));
    let mut out: Vec<String> = Vec::new();
    for list in ["buffers", "images"] {
        let entries = json.get(list).and_then(|v| v.as_array());
        for uri in entries
            .into_iter()
            .flatten()
            .filter_map(|e| e.get("uri")?.as_str())
        {
            if uri.starts_with("data:") || uri.contains("://") {
                continue;
            }
            let decoded =
                String::from_utf8_lossy(&crate::container::percent_decode(uri)).into_owned();
            let Ok(file) =
                crate::container::contained_file(&dir.join(&decoded), &dir, allow_outside)
            else {
                continue;
            };
            if let Ok(inside) = file.strip_prefix(&root) {
                let r = slashed(inside);
                if !out.contains(&r) {
                    out.push(r);
                }
            }
        }
    }
    out
}
