//! File containers: the .glb binary layout, data URIs and external files, the one builder of
//! buffer views and accessors, and the one way output files are written.
//!
//! Every file this crate writes goes through [`write_atomic`]: a temporary file in the same
//! folder, then a rename, so that a crash or an error never leaves a truncated file. A .glb
//! goes through [`GlbOutput`] first, which refuses the names a .glb must not have (an input
//! of the run, a `.gltf` name) before any work, and the 4 GiB limit of the format after it.
//! [`Staged`] writes a set of files all or nothing.

use crate::doc::fmt_json_error;
use crate::error::{ErrorKind, GltfError, KResult};
use base64::Engine;
use gltf::json;
use json::accessor::{ComponentType, GenericComponentType, Type};
use json::buffer::Target;
use json::validation::{Checked, USize64};
use json::Index;
use serde_json::Value;
use std::path::{Path, PathBuf};

pub(crate) const GLB_MAGIC: &[u8; 4] = b"glTF";
pub(crate) const CHUNK_JSON: u32 = 0x4E4F_534A;
pub(crate) const CHUNK_BIN: u32 = 0x004E_4942;

/// The JSON text and, for a .glb, the BIN chunk.
pub(crate) struct Container {
    pub json: Vec<u8>,
    pub bin: Option<Vec<u8>>,
    pub is_glb: bool,
    /// What was repaired on the way (a header length that left out the BIN chunk).
    pub notes: Vec<String>,
}

fn read_u32(bytes: &[u8], at: usize) -> Option<u32> {
    let b = bytes.get(at..at.checked_add(4)?)?;
    Some(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
}

/// Splits a file into JSON and BIN, deciding between .glb and .gltf by content, not by the
/// file name, since misnamed files are common.
pub(crate) fn parse_container(bytes: &[u8]) -> KResult<Container> {
    if bytes.is_empty() {
        return Err(ErrorKind::Empty);
    }
    if bytes.starts_with(GLB_MAGIC) {
        return parse_glb(bytes);
    }
    let text = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
    let first = text.iter().find(|b| !b.is_ascii_whitespace());
    if first == Some(&b'{') {
        return Ok(Container {
            json: text.to_vec(),
            bin: None,
            is_glb: false,
            notes: Vec::new(),
        });
    }
    if bytes.len() < 4 && GLB_MAGIC.starts_with(bytes) {
        return Err(ErrorKind::Truncated(format!(
            "only {} bytes, shorter than the 12-byte header",
            bytes.len()
        )));
    }
    let head: Vec<String> = bytes.iter().take(8).map(|b| format!("{b:02X}")).collect();
    Err(ErrorKind::NotGltf(format!(
        "the file starts with bytes [{}], expected the magic 'glTF' of a .glb or a JSON object '{{' of a .gltf",
        head.join(" ")
    )))
}

fn parse_glb(bytes: &[u8]) -> KResult<Container> {
    if bytes.len() < 12 {
        return Err(ErrorKind::Truncated(format!(
            "only {} bytes, shorter than the 12-byte header",
            bytes.len()
        )));
    }
    let version = read_u32(bytes, 4).unwrap_or(0);
    if version != 2 {
        return Err(ErrorKind::Unsupported(format!(
            ".glb container version {version} (only version 2 is glTF 2.0)"
        )));
    }
    let length = read_u32(bytes, 8).unwrap_or(0) as usize;
    if length > bytes.len() {
        return Err(ErrorKind::Truncated(format!(
            "the header says {length} bytes but the file has {}",
            bytes.len()
        )));
    }
    if length < 20 {
        return Err(ErrorKind::Truncated(format!(
            "the header says {length} bytes, too short for a JSON chunk"
        )));
    }
    let data = &bytes[..length];
    let mut at = 12usize;
    let mut json: Option<Vec<u8>> = None;
    let mut bin: Option<Vec<u8>> = None;
    let mut index = 0usize;
    while at < data.len() {
        let (Some(len), Some(ty)) = (read_u32(data, at), read_u32(data, at + 4)) else {
            return Err(ErrorKind::Truncated(format!(
                "chunk {index} header at byte {at} is cut off (file length {length})"
            )));
        };
        let start = at + 8;
        let end = start.saturating_add(len as usize);
        if end > data.len() {
            return Err(chunk_overflow(bytes, length, index, at, len));
        }
        let body = &data[start..end];
        match (index, ty) {
            (0, CHUNK_JSON) => json = Some(body.to_vec()),
            (0, _) => {
                return Err(ErrorKind::Invalid(format!(
                    "the first .glb chunk has type 0x{ty:08X}, expected JSON"
                )))
            }
            (_, CHUNK_BIN) if bin.is_none() && index == 1 => bin = Some(body.to_vec()),
            // The spec tells readers to skip chunks they do not know.
            _ => {}
        }
        index += 1;
        // Chunk lengths are multiples of 4 by the spec, so the next chunk starts right here.
        at = end;
    }
    let Some(mut json) = json else {
        return Err(ErrorKind::Truncated("no JSON chunk".into()));
    };
    let mut notes = Vec::new();
    if bin.is_none() {
        if let Some(found) = bin_after_header_length(bytes, length) {
            notes.push(format!(
                "the .glb header says the file has {length} bytes but it has {}, and a BIN chunk of {} bytes follows at byte {length}: it is read (the header's length is wrong)",
                bytes.len(),
                found.len()
            ));
            bin = Some(found);
        }
    }
    // Some writers pad the JSON chunk with NUL bytes, which JSON parsers reject.
    while matches!(json.last(), Some(0) | Some(b' ')) {
        json.pop();
    }
    Ok(Container {
        json,
        bin,
        is_glb: true,
        notes,
    })
}

/// The error of chunk `index` at byte `at` whose length `len` runs past the data. When the
/// file is as long as its header says, it is not cut off: the chunk's length is wrong, and
/// a length that reads as text means the chunk header is missing altogether.
fn chunk_overflow(bytes: &[u8], length: usize, index: usize, at: usize, len: u32) -> ErrorKind {
    let remain = length.saturating_sub(at + 8);
    let what = if index == 0 {
        "chunk 0 (JSON)".to_string()
    } else {
        format!("chunk {index}")
    };
    if length < bytes.len() && at + 8 + len as usize <= bytes.len() {
        return ErrorKind::Invalid(format!(
            "{what} at byte {at} claims {len} bytes, which end past the {length} bytes the .glb header gives the whole file, though the file has {}: the header's total length is wrong",
            bytes.len()
        ));
    }
    let field = &bytes[at..at + 4];
    let as_text = if field.iter().all(|b| (0x20..0x7F).contains(b)) {
        format!(
            "; its length field reads as the text \"{}\", as if the chunk header were missing",
            String::from_utf8_lossy(field)
        )
    } else {
        String::new()
    };
    ErrorKind::Invalid(format!(
        "{what} at byte {at} claims {len} bytes but only {remain} follow, although the file is as long as its header says ({length} bytes): the chunk's length is wrong, the file is not cut off{as_text}"
    ))
}

/// A BIN chunk that starts exactly where the header's total `length` ends and fits in the
/// rest of the file: what a writer that forgot the BIN chunk in the total leaves.
fn bin_after_header_length(bytes: &[u8], length: usize) -> Option<Vec<u8>> {
    let len = read_u32(bytes, length)? as usize;
    let ty = read_u32(bytes, length + 4)?;
    let start = length + 8;
    (ty == CHUNK_BIN && start.checked_add(len)? <= bytes.len())
        .then(|| bytes[start..start + len].to_vec())
}

/// Writes a .glb from JSON text and a BIN payload, padding both chunks to 4 bytes.
pub(crate) fn glb_bytes(json: &[u8], bin: &[u8]) -> Vec<u8> {
    let pad = |n: usize| (4 - n % 4) % 4;
    let json_len = json.len() + pad(json.len());
    let bin_len = bin.len() + pad(bin.len());
    let total = 12 + 8 + json_len + if bin.is_empty() { 0 } else { 8 + bin_len };
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(GLB_MAGIC);
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(json_len as u32).to_le_bytes());
    out.extend_from_slice(&CHUNK_JSON.to_le_bytes());
    out.extend_from_slice(json);
    out.resize(out.len() + pad(json.len()), b' ');
    if !bin.is_empty() {
        out.extend_from_slice(&(bin_len as u32).to_le_bytes());
        out.extend_from_slice(&CHUNK_BIN.to_le_bytes());
        out.extend_from_slice(bin);
        out.resize(out.len() + pad(bin.len()), 0);
    }
    out
}

/// One accessor's data before it has a place in the BIN buffer: tightly packed elements, their
/// layout and, for positions and key times, their bounds.
pub(crate) struct Stream {
    pub bytes: Vec<u8>,
    pub count: usize,
    pub component_type: ComponentType,
    pub type_: Type,
    /// `ArrayBuffer` for vertex attributes (whose view gets a byte stride),
    /// `ElementArrayBuffer` for indices, none for skins and animations.
    pub target: Option<Target>,
    pub normalized: bool,
    pub min: Option<Value>,
    pub max: Option<Value>,
}

impl Stream {
    /// `count` elements of `type_` in `bytes`, not normalised, without bounds.
    pub fn new(
        bytes: Vec<u8>,
        count: usize,
        component_type: ComponentType,
        type_: Type,
        target: Option<Target>,
    ) -> Stream {
        Stream {
            bytes,
            count,
            component_type,
            type_,
            target,
            normalized: false,
            min: None,
            max: None,
        }
    }

    /// f32 values, `comps` per element (1 = SCALAR, 2..4 = VECn, 9 = MAT3, 16 = MAT4).
    pub fn floats(values: &[f32], comps: usize, target: Option<Target>) -> Stream {
        let type_ = match comps {
            1 => Type::Scalar,
            2 => Type::Vec2,
            3 => Type::Vec3,
            4 => Type::Vec4,
            9 => Type::Mat3,
            16 => Type::Mat4,
            _ => Type::Vec4,
        };
        let bytes = values.iter().flat_map(|x| x.to_le_bytes()).collect();
        Stream::new(
            bytes,
            values.len() / comps.max(1),
            ComponentType::F32,
            type_,
            target,
        )
    }

    /// Sets `min` and `max` (glTF requires them on positions and animation inputs).
    pub fn bounds(mut self, lo: Vec<f32>, hi: Vec<f32>) -> Stream {
        self.min = Some(Value::from(lo));
        self.max = Some(Value::from(hi));
        self
    }
}

/// The per-component minimum and maximum of `values`, `comps` per element (infinite when
/// there are none, which serialises as null).
pub(crate) fn float_bounds(values: &[f32], comps: usize) -> (Vec<f32>, Vec<f32>) {
    let mut lo = vec![f32::INFINITY; comps];
    let mut hi = vec![f32::NEG_INFINITY; comps];
    for row in values.chunks_exact(comps) {
        for c in 0..comps {
            lo[c] = lo[c].min(row[c]);
            hi[c] = hi[c].max(row[c]);
        }
    }
    (lo, hi)
}

/// The BIN buffer being written with its buffer views and accessors: the one place both
/// writers ([`crate::save`] and [`crate::write_skinned`]) lay data out.
#[derive(Default)]
pub(crate) struct BinBuilder {
    pub data: Vec<u8>,
    pub views: Vec<json::buffer::View>,
    pub accessors: Vec<json::Accessor>,
}

impl BinBuilder {
    /// Pads the buffer with zeros until its length is `residue` modulo 4.
    pub fn align(&mut self, residue: usize) {
        while self.data.len() % 4 != residue {
            self.data.push(0);
        }
    }

    /// Appends `bytes` as a new buffer view at the next 4-byte boundary; returns its index.
    pub fn view(&mut self, bytes: &[u8], stride: Option<usize>, target: Option<Target>) -> usize {
        self.align(0);
        self.views.push(json::buffer::View {
            buffer: Index::new(0),
            byte_length: USize64(bytes.len() as u64),
            byte_offset: Some(USize64(self.data.len() as u64)),
            byte_stride: stride.map(json::buffer::Stride),
            name: None,
            target: target.map(Checked::Valid),
            extensions: None,
            extras: Default::default(),
        });
        self.data.extend_from_slice(bytes);
        self.views.len() - 1
    }

    /// Appends an accessor over a buffer view of its own; returns the accessor index. Vertex
    /// attribute views are strided by the element size (as the spec asks of them).
    pub fn push(&mut self, s: Stream) -> usize {
        let elem = s.component_type.size() * s.type_.multiplicity();
        let stride = (s.target == Some(Target::ArrayBuffer)).then_some(elem);
        let view = self.view(&s.bytes, stride, s.target);
        self.accessors.push(json::Accessor {
            buffer_view: Some(Index::new(view as u32)),
            byte_offset: None,
            count: USize64(s.count as u64),
            component_type: Checked::Valid(GenericComponentType(s.component_type)),
            extensions: None,
            extras: Default::default(),
            type_: Checked::Valid(s.type_),
            min: s.min,
            max: s.max,
            name: None,
            normalized: s.normalized,
            sparse: None,
        });
        self.accessors.len() - 1
    }

    /// Pads the data to 4 bytes and describes it as the document's one buffer (none when
    /// there is no data).
    pub fn buffers(&mut self) -> Vec<json::Buffer> {
        self.align(0);
        if self.data.is_empty() {
            return Vec::new();
        }
        vec![json::Buffer {
            byte_length: USize64(self.data.len() as u64),
            name: None,
            uri: None,
            extensions: None,
            extras: Default::default(),
        }]
    }
}

/// The JSON text of `root`, keys in gltf-json's field order.
pub(crate) fn document_json(root: &json::Root) -> KResult<Vec<u8>> {
    serde_json::to_vec(root).map_err(|e| serialise_error(&e))
}

/// A serialisation failure (an invalid value kept from the input) as an output error.
pub(crate) fn serialise_error(e: &serde_json::Error) -> ErrorKind {
    match fmt_json_error(e) {
        ErrorKind::Json(m) | ErrorKind::Invalid(m) => {
            ErrorKind::Output(format!("cannot serialise the document: {m}"))
        }
        other => other,
    }
}

/// A .glb output path that passed the checks that need no work: writing it can only fail
/// for the size limit or the file system.
pub(crate) struct GlbOutput<'a> {
    path: &'a Path,
}

impl<'a> GlbOutput<'a> {
    /// Refuses `path` when it is one of `inputs` (the files the document was read from: the
    /// input and its external buffers and images) or has a `.gltf` name.
    pub fn new(path: &'a Path, inputs: &[PathBuf]) -> KResult<GlbOutput<'a>> {
        check_not_input(path, inputs)?;
        if path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("gltf"))
        {
            return Err(ErrorKind::Output(
                "the output is always a binary .glb; give it a .glb name".into(),
            ));
        }
        Ok(GlbOutput { path })
    }

    /// Writes `json` and `bin` (already padded to 4 bytes) as a .glb, atomically; returns
    /// the file's size.
    pub fn write_glb(&self, json: &[u8], bin: &[u8]) -> KResult<usize> {
        if json.len() as u64 + bin.len() as u64 + 64 > u32::MAX as u64 {
            return Err(ErrorKind::Output(format!(
                "the result ({} bytes) exceeds the 4 GiB limit of a .glb",
                json.len() + bin.len()
            )));
        }
        let glb = glb_bytes(json, bin);
        write_atomically(self.path, &glb)?;
        Ok(glb.len())
    }
}

/// Fails when `path` names the same file as one of `inputs`.
pub(crate) fn check_not_input(path: &Path, inputs: &[PathBuf]) -> KResult<()> {
    for src in inputs {
        if same_file(src, path) {
            return Err(ErrorKind::Output(format!(
                "the output is the input file {} (refusing to overwrite an input)",
                src.display()
            )));
        }
    }
    Ok(())
}

/// Fails, before any work, where writing `path` would fail at the end: it names an input, a
/// `.gltf`, a folder, or a file in a folder that does not exist or cannot be written (probed
/// by creating and removing a hidden file there). A long simplification then never ends in
/// an error about its output.
pub(crate) fn check_writable(path: &Path, inputs: &[PathBuf]) -> KResult<()> {
    GlbOutput::new(path, inputs)?;
    if path.is_dir() {
        return Err(ErrorKind::Output(
            "the output is a folder, not a file".into(),
        ));
    }
    let name = path
        .file_name()
        .ok_or_else(|| ErrorKind::Output("the output path has no file name".into()))?;
    let folder = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    if !folder.is_dir() {
        return Err(ErrorKind::Output(format!(
            "the output's folder {} does not exist",
            folder.display()
        )));
    }
    probe_writable(folder, &name.to_string_lossy())
        .map_err(|e| ErrorKind::Io(format!("cannot write in {}: {e}", folder.display())))
}

/// Whether a file can be made in `folder`: creates the hidden file `.<tag>.probe<pid>` there
/// and removes it.
pub(crate) fn probe_writable(folder: &Path, tag: &str) -> std::io::Result<()> {
    let probe = folder.join(format!(".{tag}.probe{}", std::process::id()));
    std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&probe)?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// Whether two paths name one file, also when the second does not exist yet.
fn same_file(a: &Path, b: &Path) -> bool {
    fn canon(p: &Path) -> Option<PathBuf> {
        if let Ok(c) = p.canonicalize() {
            return Some(c);
        }
        let parent = match p.parent() {
            Some(x) if !x.as_os_str().is_empty() => x.to_path_buf(),
            _ => PathBuf::from("."),
        };
        Some(parent.canonicalize().ok()?.join(p.file_name()?))
    }
    a == b || matches!((canon(a), canon(b)), (Some(x), Some(y)) if x == y)
}

/// Writes `bytes` to `path` through a temporary file in the same folder and a rename, so
/// that a crash or an error never leaves a truncated file behind (a file already at `path`
/// stays as it was until the rename replaces it). A `path` that is a folder is refused.
pub fn write_atomic(path: impl AsRef<Path>, bytes: &[u8]) -> Result<(), GltfError> {
    let path = path.as_ref();
    write_atomically(path, bytes).map_err(|k| GltfError::new(path, k))
}

pub(crate) fn write_atomically(path: &Path, bytes: &[u8]) -> KResult<()> {
    let name = path
        .file_name()
        .ok_or_else(|| ErrorKind::Output("the output path has no file name".into()))?;
    if path.is_dir() {
        return Err(ErrorKind::Output(
            "the output is a folder, not a file".into(),
        ));
    }
    let tmp = path.with_file_name(format!(
        ".{}.{}.tmp",
        name.to_string_lossy(),
        std::process::id()
    ));
    let result = (|| -> std::io::Result<()> {
        use std::io::Write;
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        drop(f);
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(ErrorKind::Io(format!("cannot write: {e}")));
    }
    Ok(())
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
fn sibling(path: &Path, tag: &str) -> Result<PathBuf, GltfError> {
    let name = path.file_name().ok_or_else(|| {
        GltfError::new(
            path,
            ErrorKind::Output("the output path has no file name".into()),
        )
    })?;
    Ok(path.with_file_name(format!(
        ".{}.{tag}{}",
        name.to_string_lossy(),
        std::process::id()
    )))
}

/// The error of a failed [`Staged::commit`], which has undone every rename.
fn commit_error(path: &Path, what: String, e: std::io::Error) -> GltfError {
    GltfError::new(
        path,
        ErrorKind::Io(format!(
            "{what}: {e}; no file of the set was written (they are written all or none)"
        )),
    )
}

impl Staged {
    /// The temporary file to write `path`'s content to; registers it for [`Staged::commit`].
    pub fn temp_for(&mut self, path: &Path) -> Result<PathBuf, GltfError> {
        let tmp = sibling(path, "staged")?;
        self.files.push((tmp.clone(), path.to_path_buf()));
        Ok(tmp)
    }

    /// Moves every temporary file to its final path, or, if one cannot be moved, none.
    pub fn commit(mut self) -> Result<(), GltfError> {
        let files = std::mem::take(&mut self.files);
        // (final path, where its previous file was moved, if it had one), for undoing.
        let mut done: Vec<(&Path, Option<PathBuf>)> = Vec::new();
        let mut failure = None;
        for (tmp, path) in &files {
            let backup = if std::fs::symlink_metadata(path).is_ok_and(|m| m.is_file()) {
                let b = sibling(path, "previous")?;
                if let Err(e) = std::fs::rename(path, &b) {
                    failure = Some(commit_error(
                        path,
                        "cannot move the existing file aside".into(),
                        e,
                    ));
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
                failure = Some(commit_error(
                    path,
                    format!("cannot move {} to {}", tmp.display(), path.display()),
                    e,
                ));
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
                Err(e)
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

/// Where a URI's bytes come from.
pub(crate) enum UriSource {
    /// `data:` URI, already decoded.
    Data(Vec<u8>),
    /// A file relative to the document.
    File(PathBuf),
}

/// Resolves a glTF URI: data URIs are decoded, relative references become paths next to the
/// document. Absolute URLs are refused since this tool never goes to the network.
pub(crate) fn resolve_uri(uri: &str, dir: &Path) -> KResult<UriSource> {
    if let Some(rest) = uri.strip_prefix("data:") {
        let Some((header, payload)) = rest.split_once(',') else {
            return Err(ErrorKind::Invalid(format!(
                "data URI without ',' separator ({} characters)",
                uri.len()
            )));
        };
        let is_b64 = header.ends_with(";base64");
        let bytes = if is_b64 {
            let cleaned: String = payload.chars().filter(|c| !c.is_whitespace()).collect();
            base64::engine::general_purpose::STANDARD
                .decode(cleaned.as_bytes())
                .or_else(|_| {
                    base64::engine::general_purpose::STANDARD_NO_PAD
                        .decode(cleaned.trim_end_matches('=').as_bytes())
                })
                .map_err(|e| ErrorKind::Invalid(format!("bad base64 in data URI: {e}")))?
        } else {
            percent_decode(payload)
        };
        return Ok(UriSource::Data(bytes));
    }
    if let Some(colon) = uri.find(':') {
        let scheme = &uri[..colon];
        // A Windows drive letter ("C:\...") is not a scheme.
        if scheme.len() > 1
            && scheme
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "+-.".contains(c))
        {
            return Err(ErrorKind::Unsupported(format!(
                "URI scheme '{scheme}:' in '{uri}' (only relative file paths and data: URIs are read)"
            )));
        }
    }
    let decoded = String::from_utf8_lossy(&percent_decode(uri)).into_owned();
    Ok(UriSource::File(dir.join(decoded)))
}

/// The file a relative URI names, checked before a byte of it is read: it must exist, be a
/// regular file (not a FIFO, a device or a folder: `/dev/zero` or a pipe would make the
/// import read forever), and, unless `allow_outside`, lie inside `dir` once `..`, percent
/// escapes and symbolic links are resolved, so that a model cannot make skinlod read (and
/// embed in its output) any other file of the machine: `../../etc/passwd`, `/etc/passwd`,
/// `%2e%2e/...` or a link out of the folder. Returns the canonical path.
pub(crate) fn contained_file(
    path: &Path,
    dir: &Path,
    allow_outside: bool,
) -> Result<PathBuf, String> {
    // Dot segments go first, lexically, as URI resolution removes them (RFC 3986 5.2.4):
    // `sub/../x` names `x` even where no `sub` exists.
    let mut lexical = PathBuf::new();
    for c in path.components() {
        match c {
            std::path::Component::CurDir => {}
            std::path::Component::ParentDir
                if matches!(
                    lexical.components().next_back(),
                    Some(std::path::Component::Normal(_))
                ) =>
            {
                lexical.pop();
            }
            other => lexical.push(other),
        }
    }
    let canonical = std::fs::canonicalize(&lexical)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    if !allow_outside {
        let base = if dir.as_os_str().is_empty() {
            Path::new(".")
        } else {
            dir
        };
        let base = std::fs::canonicalize(base)
            .map_err(|e| format!("cannot resolve the model's folder {}: {e}", base.display()))?;
        if !canonical.starts_with(&base) {
            return Err(format!(
                "{} is outside the model's folder {} (a model may only refer to files in its own folder or below; allow_outside_paths / --allow-outside-paths reads it anyway)",
                canonical.display(),
                base.display()
            ));
        }
    }
    let meta = std::fs::metadata(&canonical)
        .map_err(|e| format!("cannot read {}: {e}", canonical.display()))?;
    if !meta.is_file() {
        return Err(format!(
            "{} is not a regular file (a folder, a pipe or a device); it is not read",
            canonical.display()
        ));
    }
    Ok(canonical)
}

/// Reads at most `limit` bytes of `path` (a buffer's declared `byteLength`: bytes past it are
/// never used, and a huge file must not be read whole for a small buffer).
pub(crate) fn read_at_most(path: &Path, limit: u64) -> std::io::Result<Vec<u8>> {
    use std::io::Read;
    let mut bytes = Vec::new();
    std::fs::File::open(path)?
        .take(limit)
        .read_to_end(&mut bytes)?;
    Ok(bytes)
}

pub(crate) fn percent_decode(s: &str) -> Vec<u8> {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' && i + 2 < b.len() {
            let hex = std::str::from_utf8(&b[i + 1..i + 3]).ok();
            if let Some(v) = hex.and_then(|h| u8::from_str_radix(h, 16).ok()) {
                out.push(v);
                i += 3;
                continue;
            }
        }
        out.push(b[i]);
        i += 1;
    }
    out
}

/// Guesses an image MIME type from magic bytes, then from the file name.
pub(crate) fn guess_mime(bytes: &[u8], name: &str) -> Option<&'static str> {
    if bytes.starts_with(b"\x89PNG\r\n\x1a\n") {
        return Some("image/png");
    }
    if bytes.starts_with(&[0xFF, 0xD8, 0xFF]) {
        return Some("image/jpeg");
    }
    if bytes.len() >= 12 && &bytes[0..4] == b"RIFF" && &bytes[8..12] == b"WEBP" {
        return Some("image/webp");
    }
    if bytes.starts_with(b"\xABKTX 20\xBB") {
        return Some("image/ktx2");
    }
    if bytes.starts_with(b"DDS ") {
        return Some("image/vnd-ms.dds");
    }
    let lower = name.to_ascii_lowercase();
    [
        (".png", "image/png"),
        (".jpg", "image/jpeg"),
        (".jpeg", "image/jpeg"),
        (".webp", "image/webp"),
        (".ktx2", "image/ktx2"),
        (".dds", "image/vnd-ms.dds"),
    ]
    .iter()
    .find(|(ext, _)| lower.ends_with(ext))
    .map(|&(_, m)| m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn glb_round_trip() {
        let glb = glb_bytes(b"{\"asset\":{}}", &[1, 2, 3]);
        assert_eq!(glb.len() % 4, 0);
        let c = parse_container(&glb).unwrap();
        assert!(c.is_glb);
        assert_eq!(c.json, b"{\"asset\":{}}");
        assert_eq!(&c.bin.unwrap()[..3], &[1, 2, 3]);
    }

    #[test]
    fn truncated_glb_never_panics() {
        let glb = glb_bytes(b"{\"asset\":{\"version\":\"2.0\"}}", &[7; 40]);
        for n in 0..glb.len() {
            let _ = parse_container(&glb[..n]);
        }
        let mut broken = glb.clone();
        broken[12] = 0xFF;
        broken[13] = 0xFF;
        assert!(parse_container(&broken).is_err());
    }

    #[test]
    fn percent_and_data_uris() {
        assert_eq!(percent_decode("a%20b%2"), b"a b%2".to_vec());
        match resolve_uri("data:application/octet-stream;base64,AQID", Path::new(".")).unwrap() {
            UriSource::Data(bytes) => assert_eq!(bytes, vec![1, 2, 3]),
            UriSource::File(_) => panic!(),
        }
        assert!(resolve_uri("https://x/y.bin", Path::new(".")).is_err());
    }
}
