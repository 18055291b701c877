//! The bad-input corpus: over a hundred broken files generated here, from one valid
//! skinned, animated quad, by family (every reference in the document pointed nowhere or at
//! the wrong kind of thing, every number of its accessors, views and buffers made
//! impossible, required fields removed). Each is run through `skinlod simplify` and must
//! fail the way every failure must: exit code 1 (no panic, no signal), one message that
//! names the file and the element at fault, no output or temporary file, the input
//! untouched.

use serde_json::{json, Value};
use std::path::Path;

#[path = "../../skinlod-gltf/tests/common/mod.rs"]
mod common;
use common::{glb_bytes, skinned_quad, AnimSpec, Scratch};

mod cli;
use cli::{p, skinlod};

/// The valid file every case starts from: the two-joint quad with a clip bending joint 1.
fn base() -> (Value, Vec<u8>) {
    let (s, c) = (30f32.to_radians() / 2.0).sin_cos();
    skinned_quad(Some(AnimSpec {
        interpolation: "LINEAR",
        path: "rotation",
        times: vec![0.0, 1.0],
        values: vec![0.0, 0.0, 0.0, 1.0, 0.0, 0.0, s, c],
    }))
}

/// A case: a name, the change (a JSON pointer and the value to put there, or `None` to
/// remove it), and what the message must say besides the file's name (one of these).
struct Case {
    name: String,
    pointer: String,
    value: Option<Value>,
    expect: Vec<&'static str>,
}

fn case(
    name: impl Into<String>,
    pointer: &str,
    value: Option<Value>,
    expect: &[&'static str],
) -> Case {
    Case {
        name: name.into(),
        pointer: pointer.into(),
        value,
        expect: expect.to_vec(),
    }
}

/// Sets (or removes) the value at `pointer` in `doc`.
fn apply(doc: &mut Value, pointer: &str, value: Option<Value>) {
    let (parent, key) = pointer.rsplit_once('/').unwrap();
    let target = doc
        .pointer_mut(parent)
        .unwrap_or_else(|| panic!("{parent} is not in the file"));
    match (target, value) {
        (Value::Object(o), Some(v)) => {
            o.insert(key.into(), v);
        }
        (Value::Object(o), None) => {
            o.remove(key);
        }
        (Value::Array(a), Some(v)) => a[key.parse::<usize>().unwrap()] = v,
        (Value::Array(a), None) => {
            a.remove(key.parse::<usize>().unwrap());
        }
        (other, _) => panic!("{pointer}: {other} holds no fields"),
    }
}

fn cases() -> Vec<Case> {
    let mut v = Vec::new();
    // Every reference to another element: to one that does not exist, negative, not a
    // number, not a whole number.
    let references = [
        "/meshes/0/primitives/0/attributes/POSITION",
        "/meshes/0/primitives/0/attributes/NORMAL",
        "/meshes/0/primitives/0/attributes/JOINTS_0",
        "/meshes/0/primitives/0/attributes/WEIGHTS_0",
        "/meshes/0/primitives/0/indices",
        "/skins/0/inverseBindMatrices",
        "/skins/0/joints/1",
        "/nodes/2/mesh",
        "/nodes/2/skin",
        "/nodes/0/children/0",
        "/animations/0/samplers/0/input",
        "/animations/0/samplers/0/output",
        "/animations/0/channels/0/target/node",
        "/animations/0/channels/0/sampler",
        "/accessors/0/bufferView",
        "/bufferViews/0/buffer",
        "/scenes/0/nodes/0",
        "/scene",
    ];
    for r in references {
        for (what, value, says) in [
            ("missing", json!(99), &["99", "out of bounds"][..]),
            ("negative", json!(-1), &["`-1`"]),
            ("text", json!("x"), &["\"x\""]),
            ("fraction", json!(1.5), &["`1.5`"]),
        ] {
            v.push(case(format!("{r} {what}"), r, Some(value), says));
        }
    }
    // Impossible numbers in the accessors of positions (0) and indices (4), a view and the
    // buffer.
    for a in [0, 4] {
        for (field, value) in [
            ("count", json!(0)),
            ("count", json!(1_000_000_000u64)),
            ("count", json!(-1)),
            ("byteOffset", json!(1_000_000_000u64)),
            ("byteOffset", json!(3)),
            ("componentType", json!(5121)),
            ("componentType", json!(9999)),
            ("type", json!("VEC2")),
            ("type", json!("MAT4")),
            ("type", json!("BAD")),
        ] {
            let pointer = format!("/accessors/{a}/{field}");
            let says = &["accessor", "POSITION", "indices", "no triangles", "`-1`"];
            v.push(case(
                format!("{pointer} = {value}"),
                &pointer,
                Some(value),
                says,
            ));
        }
    }
    for (field, value) in [
        ("byteOffset", json!(1_000_000_000u64)),
        ("byteLength", json!(1_000_000_000u64)),
        ("byteLength", json!(0)),
        ("byteStride", json!(2)),
    ] {
        let pointer = format!("/bufferViews/0/{field}");
        let says = &["buffer view 0", "bufferViews[0]"];
        v.push(case(
            format!("{pointer} = {value}"),
            &pointer,
            Some(value),
            says,
        ));
    }
    let says = &["buffer 0 declares byteLength 1000000"];
    v.push(case(
        "buffer too short",
        "/buffers/0/byteLength",
        Some(json!(1_000_000)),
        says,
    ));
    let says = &["missing.bin"];
    v.push(case(
        "buffer of a missing file",
        "/buffers/0/uri",
        Some(json!("missing.bin")),
        says,
    ));
    // Required fields removed, and wrong kinds of values.
    for (name, pointer, value, says) in [
        ("no count", "/accessors/0/count", None, "`count`"),
        (
            "no componentType",
            "/accessors/0/componentType",
            None,
            "`componentType`",
        ),
        ("no type", "/accessors/0/type", None, "`type`"),
        (
            "no POSITION",
            "/meshes/0/primitives/0/attributes/POSITION",
            None,
            "POSITION",
        ),
        ("no joints", "/skins/0/joints", None, "`joints`"),
        ("no asset", "/asset", None, "`asset`"),
        ("no version", "/asset/version", None, "`version`"),
        (
            "version 1.0",
            "/asset/version",
            Some(json!("1.0")),
            "\"1.0\"",
        ),
        (
            "unknown interpolation",
            "/animations/0/samplers/0/interpolation",
            Some(json!("CUBIC")),
            "interpolation",
        ),
        (
            "unknown channel path",
            "/animations/0/channels/0/target/path",
            Some(json!("size")),
            "target path",
        ),
        (
            "primitive mode 9",
            "/meshes/0/primitives/0/mode",
            Some(json!(9)),
            "mode",
        ),
        (
            "attributes not an object",
            "/meshes/0/primitives/0/attributes",
            Some(json!([0])),
            "expected a map",
        ),
        (
            "an unknown extension required",
            "/extensionsRequired",
            Some(json!(["EXT_unknown"])),
            "EXT_unknown",
        ),
        (
            "byte positions without quantization",
            "/accessors/0/componentType",
            Some(json!(5120)),
            "KHR_mesh_quantization",
        ),
    ] {
        v.push(case(name, pointer, value, &[says]));
    }
    v
}

/// Files of the folder, sorted.
fn listing(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn every_case_of_the_corpus_fails_cleanly() {
    let cases = cases();
    assert!(cases.len() >= 100, "{} cases", cases.len());
    let dir = Scratch::new("corpus");
    let (doc, bin) = base();
    // The base file is valid: every failure below is the change's.
    let good = dir.path("good.glb");
    std::fs::write(&good, glb_bytes(&doc, &bin)).unwrap();
    let r = skinlod(&[
        "simplify",
        p(&good),
        "-o",
        p(&dir.path("good-lod.glb")),
        "-q",
    ]);
    assert!(r.ok, "the base file: {}", r.stderr);
    let mut report = Vec::new();
    let mut wrong = Vec::new();
    for (k, c) in cases.iter().enumerate() {
        let mut d = doc.clone();
        apply(&mut d, &c.pointer, c.value.clone());
        let case_dir = dir.path(&format!("case{k}"));
        std::fs::create_dir_all(&case_dir).unwrap();
        let input = case_dir.join("in.glb");
        let bytes = glb_bytes(&d, &bin);
        std::fs::write(&input, &bytes).unwrap();
        let out = case_dir.join("out.glb");
        let r = skinlod(&["simplify", p(&input), "-o", p(&out), "-q"]);
        let message = r.stderr.trim().to_string();
        report.push(format!("{:48} -> {message}", c.name));
        let mut fail = |why: String| wrong.push(format!("{}: {why}", c.name));
        if r.ok {
            fail("simplified without error".into());
            continue;
        }
        if !message.starts_with(&format!("error: {}", input.display())) {
            fail(format!(
                "the message does not start with the file: {message}"
            ));
        }
        if message.lines().count() != 1 {
            fail(format!("not one line: {message}"));
        }
        if !c.expect.iter().any(|want| message.contains(want)) {
            fail(format!("'{message}' says none of {:?}", c.expect));
        }
        if listing(&case_dir) != ["in.glb"] {
            fail(format!("left {:?}", listing(&case_dir)));
        }
        if std::fs::read(&input).unwrap() != bytes {
            fail("the input changed".into());
        }
    }
    println!("{}", report.join("\n"));
    assert!(
        wrong.is_empty(),
        "{} of {} cases:\n{}",
        wrong.len(),
        cases.len(),
        wrong.join("\n")
    );
}
