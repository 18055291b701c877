//! File containers: the .glb binary layout, data URIs and external files.

use crate::error::{ErrorKind, KResult};
use base64::Engine;
use std::path::{Path, PathBuf};

pub(crate) const GLB_MAGIC: &[u8; 4] = b"glTF";
pub(crate) const CHUNK_JSON: u32 = 0x4E4F_534A;
pub(crate) const CHUNK_BIN: u32 = 0x004E_4942;

/// The JSON text and, for a .glb, the BIN chunk.
pub(crate) struct Container {
    pub json: Vec<u8>,
    pub bin: Option<Vec<u8>>,
    pub is_glb: bool,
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
            return Err(ErrorKind::Truncated(format!(
                "chunk {index} at byte {at} claims {len} bytes but only {} remain",
                data.len() - start.min(data.len())
            )));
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
    // Some writers pad the JSON chunk with NUL bytes, which JSON parsers reject.
    while matches!(json.last(), Some(0) | Some(b' ')) {
        json.pop();
    }
    Ok(Container {
        json,
        bin,
        is_glb: true,
    })
}

/// Writes a .glb from JSON text and a BIN payload, padding both chunks to 4 bytes.
pub(crate) fn write_glb(json: &[u8], bin: &[u8]) -> Vec<u8> {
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

fn percent_decode(s: &str) -> Vec<u8> {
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
        let glb = write_glb(b"{\"asset\":{}}", &[1, 2, 3]);
        assert_eq!(glb.len() % 4, 0);
        let c = parse_container(&glb).unwrap();
        assert!(c.is_glb);
        assert_eq!(c.json, b"{\"asset\":{}}");
        assert_eq!(&c.bin.unwrap()[..3], &[1, 2, 3]);
    }

    #[test]
    fn truncated_glb_never_panics() {
        let glb = write_glb(b"{\"asset\":{\"version\":\"2.0\"}}", &[7; 40]);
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
