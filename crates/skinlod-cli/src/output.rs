//! Writing output files safely: never a partial file, never over the input.

use anyhow::{bail, Context, Result};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Writes `bytes` to `path` through a temporary file in the same folder and a rename, so a
/// crash or an error never leaves a truncated file behind.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path
        .file_name()
        .with_context(|| format!("{} is not a file path", path.display()))?;
    if path.is_dir() {
        bail!("{} is a folder, not a file", path.display());
    }
    let tmp = dir.join(format!(
        ".{}.tmp{}",
        name.to_string_lossy(),
        std::process::id()
    ));
    let result = (|| -> Result<()> {
        let mut f = std::fs::File::create(&tmp)
            .with_context(|| format!("cannot create {}", tmp.display()))?;
        f.write_all(bytes)
            .with_context(|| format!("cannot write {}", tmp.display()))?;
        f.sync_all().ok();
        std::fs::rename(&tmp, path)
            .with_context(|| format!("cannot move {} to {}", tmp.display(), path.display()))
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Files written under temporary names in their final folders and then moved to their final
/// names all together, so that a set of outputs (a LOD chain) is written all or nothing.
///
/// [`Staged::temp_for`] names the temporary file of an output; once every file is written,
/// [`Staged::commit`] renames them. If a rename fails, the outputs already renamed are undone:
/// a file that was there before is put back byte for byte, a new one is removed. Temporary
/// files not committed are removed when the `Staged` is dropped, so an error while writing
/// any of them leaves nothing behind.
#[derive(Default)]
pub struct Staged {
    /// (temporary file, final path), in the order written.
    files: Vec<(PathBuf, PathBuf)>,
}

/// `<folder>/.<name>.<tag><pid>`: a hidden file next to `path`.
fn sibling(path: &Path, tag: &str) -> Result<PathBuf> {
    let name = path
        .file_name()
        .with_context(|| format!("{} is not a file path", path.display()))?;
    Ok(path.with_file_name(format!(
        ".{}.{tag}{}",
        name.to_string_lossy(),
        std::process::id()
    )))
}

impl Staged {
    /// The temporary file to write `path`'s content to; registers it for [`Staged::commit`].
    pub fn temp_for(&mut self, path: &Path) -> Result<PathBuf> {
        let tmp = sibling(path, "staged")?;
        self.files.push((tmp.clone(), path.to_path_buf()));
        Ok(tmp)
    }

    /// Moves every temporary file to its final path, or, if one cannot be moved, none.
    pub fn commit(mut self) -> Result<()> {
        let files = std::mem::take(&mut self.files);
        // (final path, where its previous file was moved, if it had one), for undoing.
        let mut done: Vec<(&Path, Option<PathBuf>)> = Vec::new();
        let mut failure = None;
        for (tmp, path) in &files {
            let backup = if std::fs::symlink_metadata(path).is_ok_and(|m| m.is_file()) {
                let b = sibling(path, "previous")?;
                if let Err(e) = std::fs::rename(path, &b) {
                    failure = Some(
                        anyhow::Error::new(e)
                            .context(format!("cannot move the existing {} aside", path.display())),
                    );
                    break;
                }
                Some(b)
            } else {
                None
            };
            if let Err(e) = std::fs::rename(tmp, path) {
                if let Some(b) = &backup {
                    let _ = std::fs::rename(b, path);
                }
                failure = Some(anyhow::Error::new(e).context(format!(
                    "cannot move {} to {}",
                    tmp.display(),
                    path.display()
                )));
                break;
            }
            done.push((path, backup));
        }
        match failure {
            None => {
                for (_, backup) in done {
                    if let Some(b) = backup {
                        let _ = std::fs::remove_file(b);
                    }
                }
                Ok(())
            }
            Some(e) => {
                for (path, backup) in done.into_iter().rev() {
                    match backup {
                        Some(b) => {
                            let _ = std::fs::rename(b, path);
                        }
                        None => {
                            let _ = std::fs::remove_file(path);
                        }
                    }
                }
                for (tmp, _) in &files {
                    let _ = std::fs::remove_file(tmp);
                }
                Err(e.context("no file of the set was written (they are written all or none)"))
            }
        }
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        for (tmp, _) in &self.files {
            let _ = std::fs::remove_file(tmp);
        }
    }
}
