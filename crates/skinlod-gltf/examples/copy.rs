//! Re-exports a glTF file through the importer without simplification, to check the round
//! trip with external tools: `cargo run --example copy -- IN.glb OUT.glb`.

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [input, output] = &args[..] else {
        eprintln!("usage: copy IN OUT.glb");
        std::process::exit(2);
    };
    let run = || -> Result<(), skinlod_gltf::GltfError> {
        let asset = skinlod_gltf::load(input)?;
        let reps: Vec<(usize, &skinlod::SkinnedMesh)> = asset
            .parts
            .iter()
            .enumerate()
            .map(|(i, p)| (i, &p.mesh))
            .collect();
        let report = skinlod_gltf::save(&asset, &reps, output)?;
        println!("{output}: {} bytes, {:?}", report.bytes, report.warnings);
        Ok(())
    };
    if let Err(e) = run() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}
